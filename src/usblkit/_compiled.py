r"""Numba implementations behind :mod:`usblkit._kernels` (imported lazily, never at start-up).

Everything here is compiled with ``nogil=True`` (threads run the kernels in parallel) and
``cache=True`` (the machine code is written next to this file on the first call and loaded in
milliseconds afterwards). These loops are the Monte Carlo's only implementation of its
estimators. Floating-point semantics are NumPy's: no ``fastmath``, so no FMA contraction and no
reassociation, and sums over samples use :func:`pairwise_rows`, a transcription of NumPy's own
pairwise summation; so the whole-array NumPy oracles of the tests
(``tests/oracles/montecarlo_numpy.py``, written in the same order of operations) give the same
bits (``tests/test_kernels.py``).

Ctrl-C while Numba compiles (the first call after an install): a SIGINT whose Python handler
runs inside one of llvmlite's ctypes callbacks (the execution engine's object-cache notify,
called from inside an LLVM call) raises KeyboardInterrupt where ctypes can only print and drop
it, leaving LLVM without the compiled object ("RuntimeError: no compiled object yet"): exit 2
and a traceback instead of one line and 130. Raised anywhere else inside Numba's locks it can
leave a lock held. :class:`_HoldSigintWhileCompiling` therefore holds SIGINT back while the main
thread holds Numba's compiler lock and delivers it at the next safe point: the start of a nested
compiler-lock acquisition (before the lock is taken) or the release of the outermost one, never
inside an LLVM call. Those points come every < 0.7 s of a cold compile, so Ctrl-C still acts
within a second (``tests/test_kernels_interrupt.py``). The hook is Numba's event API
(``numba:compiler_lock``, ``numba:llvm_lock``); no library offers this, hence the code here.

Do not import this module from code that runs at start-up: ``import numba`` costs ~0.3-0.5 s.
"""

from __future__ import annotations

import math
import signal
import threading
from collections.abc import Callable
from typing import Any

import numba
import numba.core.event
import numpy as np


class _HoldSigintWhileCompiling(numba.core.event.Listener):
    """Hold SIGINT on the main thread inside Numba's compiler lock; deliver it at a safe point.

    Safe points: ``on_start`` of a compiler-lock acquisition (broadcast *before* the lock is
    taken, so an exception there leaves nothing held) and ``on_end`` of the outermost release
    (broadcast *after* the lock is released), in both cases outside any LLVM call. Registered
    first, it runs before the per-compile timing listeners, so none of them sees a start
    without its end.
    """

    def __init__(self) -> None:
        self.compiling = 0  # depth of the compiler lock on the main thread
        self.in_llvm = 0  # depth of llvmlite calls on the main thread
        self.previous: Callable[..., Any] | None = None
        self.held = False

    def _hold(self, signum: int, frame: object) -> None:
        self.held = True

    def _deliver(self) -> None:
        handler, self.previous, self.held = self.previous, None, False
        if handler is not None:
            signal.signal(signal.SIGINT, handler)
            handler(signal.SIGINT, None)  # default_int_handler raises KeyboardInterrupt here

    def on_start(self, event: numba.core.event.Event) -> None:
        if threading.current_thread() is not threading.main_thread():
            return
        if event.kind == "numba:llvm_lock":
            self.in_llvm += 1
            return
        if self.compiling == 0:
            current = signal.getsignal(signal.SIGINT)
            if callable(current):  # SIG_DFL, SIG_IGN or a C handler: left as they are
                self.previous, self.held = current, False
                signal.signal(signal.SIGINT, self._hold)
        elif self.held and self.in_llvm == 0:
            self._deliver()
        self.compiling += 1

    def on_end(self, event: numba.core.event.Event) -> None:
        if threading.current_thread() is not threading.main_thread():
            return
        if event.kind == "numba:llvm_lock":
            self.in_llvm = max(self.in_llvm - 1, 0)
            return
        self.compiling = max(self.compiling - 1, 0)
        if self.compiling == 0 and self.previous is not None:
            if self.held:
                self._deliver()
            else:
                signal.signal(signal.SIGINT, self.previous)
                self.previous = None


_HOLD_SIGINT = _HoldSigintWhileCompiling()
numba.core.event.register("numba:compiler_lock", _HOLD_SIGINT)
numba.core.event.register("numba:llvm_lock", _HOLD_SIGINT)

#: Compiled once per machine and cached; releases the GIL; division by zero gives inf/NaN as
#: in NumPy instead of raising.
jit = numba.njit(nogil=True, cache=True, error_model="numpy")

#: Rows of the power sums (``usblkit.montecarlo.statistics.FIELDS``).
N_COLS = 9


@jit
def _pairwise_leaf(a, lo, n):
    """NumPy's pairwise-sum leaf (n <= 128): see :func:`pairwise_rows`."""
    if n < 8:
        res = 0.0
        for i in range(n):
            res += a[lo + i]
        return res
    r0, r1, r2, r3 = a[lo], a[lo + 1], a[lo + 2], a[lo + 3]
    r4, r5, r6, r7 = a[lo + 4], a[lo + 5], a[lo + 6], a[lo + 7]
    i = 8
    stop = n - (n % 8)
    while i < stop:
        j = lo + i
        r0 += a[j]
        r1 += a[j + 1]
        r2 += a[j + 2]
        r3 += a[j + 3]
        r4 += a[j + 4]
        r5 += a[j + 5]
        r6 += a[j + 6]
        r7 += a[j + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[lo + i]
        i += 1
    return res


@jit
def pairwise_rows(A, n, out, stack, vals):
    """out[r] = sum(A[r, :n]) for every row r, exactly as ``numpy.add.reduce`` on each row.

    NumPy (``loops_utils.h.src``, ``pairwise_sum``): below 8 elements a plain loop from 0.0;
    up to 128 elements eight interleaved accumulators combined as ((r0+r1)+(r2+r3)) +
    ((r4+r5)+(r6+r7)) then the remainder; above, the sum of the two halves split at n/2
    rounded down to a multiple of 8. The split depends on n only, so one walk of the tree
    serves every row; it runs on an explicit stack (``stack`` (3, 64) int64 and ``vals``
    (64, rows) scratch: Numba's cache cannot reload self-recursive functions).
    """
    rows = A.shape[0]
    if n <= 128:
        for r in range(rows):
            out[r] = _pairwise_leaf(A[r], 0, n)
        return
    top, nv = 0, 0
    stack[0, 0], stack[1, 0], stack[2, 0] = 0, n, 0  # lo, length, state
    while top >= 0:
        lo, c = stack[0, top], stack[1, top]
        if c <= 128:
            for r in range(rows):
                vals[nv, r] = _pairwise_leaf(A[r], lo, c)
            nv += 1
            top -= 1
            continue
        n2 = c // 2
        n2 -= n2 % 8
        state = stack[2, top]
        if state == 0:  # push the left half
            stack[2, top] = 1
            stack[0, top + 1], stack[1, top + 1], stack[2, top + 1] = lo, n2, 0
            top += 1
        elif state == 1:  # push the right half
            stack[2, top] = 2
            stack[0, top + 1], stack[1, top + 1], stack[2, top + 1] = lo + n2, c - n2, 0
            top += 1
        else:  # both halves done: left + right
            for r in range(rows):
                vals[nv - 2, r] = vals[nv - 2, r] + vals[nv - 1, r]
            nv -= 1
            top -= 1
    for r in range(rows):
        out[r] = vals[0, r]


@jit
def row_sums(E8, n_valid, stack, vals, sums, out, e, i):
    """Power sums of one row of errors into out[:, e, i].

    E8 (8, s): rows 0, 1 hold the errors ex, ey (invalid samples 0: they then add exact
    zeros); rows 2-7 are filled here with ex², ex ey, ey², r ex, r ey, r²
    (r = ex² + ey²). Columns of out: count, then the sums of the eight rows.
    """
    s = E8.shape[1]
    ex = E8[0]
    ey = E8[1]
    xx_ = E8[2]
    xy_ = E8[3]
    yy_ = E8[4]
    rx_ = E8[5]
    ry_ = E8[6]
    rr_ = E8[7]
    for j in range(s):
        x = ex[j]
        y = ey[j]
        xx = x * x
        yy = y * y
        r = xx + yy
        xx_[j] = xx
        xy_[j] = x * y
        yy_[j] = yy
        rx_[j] = r * x
        ry_[j] = r * y
        rr_[j] = r * r
    pairwise_rows(E8, s, sums, stack, vals)
    out[0, e, i] = n_valid
    for c in range(8):
        out[1 + c, e, i] = sums[c]


# ---------------------------------------------------------------------------------------------
# Monte Carlo: per-AUV estimators
# ---------------------------------------------------------------------------------------------
@jit
def known_depth_row(wx, wy, sigma_a, gx, gy, qx, qy, z, ex, ey):
    """Errors of (x, y) = z (a, b)/sqrt(1 - a² - b²) for one (AUV, point) row; returns n valid.

    A sample with a² + b² >= 1 is invalid: error 0 (the oracle: t = 0 there, then zeroed).
    Branch-free, so the loop vectorizes.
    """
    n_ok = 0
    for j in range(wx.shape[0]):
        ax = wx[j] * sigma_a + gx
        ay = wy[j] * sigma_a + gy
        t = ax * ax + ay * ay
        ok = t < 1.0
        f = z / math.sqrt(1.0 - (t if ok else 0.0))
        ex[j] = ax * f - qx if ok else 0.0
        ey[j] = ay * f - qy if ok else 0.0
        n_ok += 1 if ok else 0
    return n_ok


@jit
def range_row(wx, wy, ws, has_ws, sigma_a, sigma_S, gx, gy, qx, qy, S, ex, ey):
    """Errors of x = S_hat a, y = S_hat b (Eqs 10-11) for one (AUV, point) row."""
    if has_ws:
        for j in range(wx.shape[0]):
            S_hat = ws[j] * sigma_S + S
            ex[j] = (wx[j] * sigma_a + gx) * S_hat - qx
            ey[j] = (wy[j] * sigma_a + gy) * S_hat - qy
    else:
        for j in range(wx.shape[0]):
            ex[j] = (wx[j] * sigma_a + gx) * S - qx
            ey[j] = (wy[j] * sigma_a + gy) * S - qy
    return wx.shape[0]


@jit
def _per_auv_row(W, Ws, has_ws, estimator, sigma_a, sigma_S, gx, gy, qx, qy, z, S, a, i, p, ex, ey):
    if estimator == 0:
        return known_depth_row(
            W[0, a, i], W[1, a, i], sigma_a, gx[a, p], gy[a, p], qx[a, p], qy[a, p], z[a, p],
            ex, ey,
        )  # fmt: skip
    return range_row(
        W[0, a, i], W[1, a, i], Ws[a, i], has_ws, sigma_a, sigma_S, gx[a, p], gy[a, p],
        qx[a, p], qy[a, p], S[a, p], ex, ey,
    )  # fmt: skip


@jit
def per_auv_sums(W, Ws, has_ws, estimator, sigma_a, sigma_S, gx, gy, qx, qy, z, S, p0, out):
    """Power sums (9, m, k) of a block of the per-AUV estimators.

    W : (2, m, k, s) standard normals (phase noise x, y); Ws : (m, k, s) range noise (used
    when ``has_ws``); estimator 0 = known-depth, 1 = range; geometry arrays (m, P) indexed at
    point p0 + i.
    """
    _, m, k, s = W.shape
    E8 = np.empty((8, s))
    stack = np.empty((3, 64), dtype=np.int64)
    vals = np.empty((64, 8))
    sums = np.empty(8)
    for a in range(m):
        for i in range(k):
            nv = _per_auv_row(
                W, Ws, has_ws, estimator, sigma_a, sigma_S, gx, gy, qx, qy, z, S, a, i, p0 + i,
                E8[0], E8[1],
            )  # fmt: skip
            row_sums(E8, float(nv), stack, vals, sums, out, a, i)


@jit
def per_auv_errors(W, Ws, has_ws, estimator, sigma_a, sigma_S, gx, gy, qx, qy, z, S, p0, ex, ey):
    """Errors (m, k, s) of the per-AUV estimators (invalid samples: 0)."""
    _, m, k, s = W.shape
    for a in range(m):
        for i in range(k):
            _per_auv_row(
                W, Ws, has_ws, estimator, sigma_a, sigma_S, gx, gy, qx, qy, z, S, a, i, p0 + i,
                ex[a, i], ey[a, i],
            )  # fmt: skip


# ---------------------------------------------------------------------------------------------
# Monte Carlo: shared offset (chord Gauss-Newton in lock-step over the unconverged samples)
# ---------------------------------------------------------------------------------------------
@jit
def _chord_term(ux, uy, z2, zx, zy):
    """One AUV's H_k^T r_k of the chord Gauss-Newton: H = (I - g g^T)/S, r = (zx, zy) - g.

    (ux, uy) the AUV's horizontal offset from the USV iterate [m], z2 its depth squared [m²],
    (zx, zy) its measured direction cosines [-]; g = (ux, uy)/S, S² = ux² + uy² + z2.
    """
    inv_S = 1.0 / math.sqrt(ux * ux + uy * uy + z2)
    gx = ux * inv_S
    gy = uy * inv_S
    rx = zx - gx
    ry = zy - gy
    c = gx * rx + gy * ry
    return (rx - gx * c) * inv_S, (ry - gy * c) * inv_S


@jit
def shared_offset_row(W, i, sigma_a, G, ixx, ixy, iyy, tol2, max_iter, dx, dy, good, R):
    """Shared-offset ML of the s samples of point i of a block W (2, m, k, s).

    G (9, m): the point's gx, gy, qx, qy, z, z², jxx, jxy, jyy. Writes the offsets dx, dy (s,)
    and convergence ``good`` (s,). R is scratch (4 m + 11, s).

    The arithmetic of each sample is that of the oracle
    ``tests/oracles/montecarlo_numpy.py::_shared_offset_group`` term by term (sums over AUVs
    in AUV order, starting from the first term). Iterations run in lock-step
    over the samples not yet converged, kept compacted at the front of the scratch rows (the
    loops over samples have no early exit, so they vectorize); a sample leaves when its step
    is within tolerance or its iterate is NaN (which never recovers), and its last iterate is
    what the oracle's whole-group iteration keeps.
    """
    m = W.shape[1]
    s = W.shape[3]
    Zx = R[0:m]
    Zy = R[m : 2 * m]
    cZx = R[2 * m : 3 * m]
    cZy = R[3 * m : 4 * m]
    cdx = R[4 * m]
    cdy = R[4 * m + 1]
    Sx = R[4 * m + 2]
    Sy = R[4 * m + 3]
    cidx = R[4 * m + 4]  # float row holding the sample index of each compacted slot
    for a in range(m):
        gxa, gya = G[0, a], G[1, a]
        for j in range(s):
            Zx[a, j] = W[0, a, i, j] * sigma_a + gxa
            Zy[a, j] = W[1, a, i, j] * sigma_a + gya
    # start: information-weighted mean of the per-AUV known-depth estimates, with the weights
    # J_k * ok (ok = 1.0 or 0.0, as the oracle's jxx * ok) and the estimates of AUVs at or above
    # the horizon set to 0; loops over samples without branches (they vectorize)
    Axx = R[4 * m + 5]
    Axy = R[4 * m + 6]
    Ayy = R[4 * m + 7]
    Bx = R[4 * m + 8]
    By = R[4 * m + 9]
    Nok = R[4 * m + 10]
    for a in range(m):
        za, qxa, qya = G[4, a], G[2, a], G[3, a]
        jxa, jxya, jya = G[6, a], G[7, a], G[8, a]
        Zxa, Zya = Zx[a], Zy[a]
        for j in range(s):
            zx = Zxa[j]
            zy = Zya[j]
            t = 1.0 - zx * zx - zy * zy
            okf = 1.0 if t > 0.0 else 0.0
            sc = za / math.sqrt(t if t > 0.0 else 1.0)
            ex = zx * sc - qxa if t > 0.0 else 0.0
            ey = zy * sc - qya if t > 0.0 else 0.0
            wxx = jxa * okf
            wxy = jxya * okf
            wyy = jya * okf
            if a == 0:
                Axx[j] = wxx
                Axy[j] = wxy
                Ayy[j] = wyy
                Bx[j] = wxx * ex + wxy * ey
                By[j] = wxy * ex + wyy * ey
                Nok[j] = okf
            else:
                Axx[j] += wxx
                Axy[j] += wxy
                Ayy[j] += wyy
                Bx[j] += wxx * ex + wxy * ey
                By[j] += wxy * ex + wyy * ey
                Nok[j] += okf
    for j in range(s):
        det = Axx[j] * Ayy[j] - Axy[j] * Axy[j]
        dx[j] = (Ayy[j] * Bx[j] - Axy[j] * By[j]) / det
        dy[j] = (Axx[j] * By[j] - Axy[j] * Bx[j]) / det
        good[j] = False
    na = 0
    for j in range(s):
        if Nok[j] > 0.0:
            cdx[na] = dx[j]
            cdy[na] = dy[j]
            cidx[na] = j
            for a in range(m):
                cZx[a, na] = Zx[a, j]
                cZy[a, na] = Zy[a, j]
            na += 1
    # chord Gauss-Newton: delta += A0^-1 sum_k H_k^T r_k, H = (I - g g^T)/S
    for _ in range(max_iter):
        if na == 0:
            break
        for a in range(m):
            qxa, qya, z2a = G[2, a], G[3, a], G[5, a]
            cZxa, cZya = cZx[a], cZy[a]
            if a == 0:
                for t in range(na):
                    Sx[t], Sy[t] = _chord_term(qxa + cdx[t], qya + cdy[t], z2a, cZxa[t], cZya[t])
            else:
                for t in range(na):
                    hx, hy = _chord_term(qxa + cdx[t], qya + cdy[t], z2a, cZxa[t], cZya[t])
                    Sx[t] += hx
                    Sy[t] += hy
        w = 0
        for t in range(na):
            sx = ixx * Sx[t] + ixy * Sy[t]
            sy = ixy * Sx[t] + iyy * Sy[t]
            x = cdx[t] + sx
            y = cdy[t] + sy
            j = int(cidx[t])
            if sx * sx + sy * sy <= tol2:
                dx[j] = x
                dy[j] = y
                good[j] = math.isfinite(x) and math.isfinite(y)
            elif math.isnan(x) or math.isnan(y):
                dx[j] = x
                dy[j] = y
            else:
                cdx[w] = x
                cdy[w] = y
                cidx[w] = cidx[t]
                for a in range(m):
                    cZx[a, w] = cZx[a, t]
                    cZy[a, w] = cZy[a, t]
                w += 1
        na = w
    for t in range(na):  # not converged in max_iter steps: keep the last iterate, invalid
        j = int(cidx[t])
        dx[j] = cdx[t]
        dy[j] = cdy[t]


@jit
def _point_geometry(G, gx, gy, qx, qy, z, jxx, jxy, jyy, p):
    """Copy point p's geometry into G (9, m): rows gx, gy, qx, qy, z, z², jxx, jxy, jyy."""
    for a in range(gx.shape[0]):
        G[0, a] = gx[a, p]
        G[1, a] = gy[a, p]
        G[2, a] = qx[a, p]
        G[3, a] = qy[a, p]
        G[4, a] = z[a, p]
        G[5, a] = z[a, p] * z[a, p]
        G[6, a] = jxx[a, p]
        G[7, a] = jxy[a, p]
        G[8, a] = jyy[a, p]


@jit
def shared_offset_block(
    W, sigma_a, gx, gy, qx, qy, z, jxx, jxy, jyy, ixx, ixy, iyy, tol2, max_iter, p0, dx, dy, ok
):
    """Offsets dx, dy (k, s) and convergence ok (k, s) of a block of normals W (2, m, k, s)."""
    _, m, k, s = W.shape
    G = np.empty((9, m))
    R = np.empty((4 * m + 11, s))
    for i in range(k):
        p = p0 + i
        _point_geometry(G, gx, gy, qx, qy, z, jxx, jxy, jyy, p)
        shared_offset_row(
            W, i, sigma_a, G, ixx[p], ixy[p], iyy[p], tol2[p], max_iter, dx[i], dy[i], ok[i], R
        )


@jit
def shared_offset_sums(
    W, sigma_a, gx, gy, qx, qy, z, jxx, jxy, jyy, ixx, ixy, iyy, tol2, max_iter, p0, out
):
    """Power sums (9, 1, k) of the shared-offset estimates of a block W (2, m, k, s)."""
    _, m, k, s = W.shape
    G = np.empty((9, m))
    R = np.empty((4 * m + 11, s))
    E8 = np.empty((8, s))
    ex = E8[0]
    ey = E8[1]
    ok = np.empty(s, dtype=np.bool_)
    stack = np.empty((3, 64), dtype=np.int64)
    vals = np.empty((64, 8))
    sums = np.empty(8)
    for i in range(k):
        p = p0 + i
        _point_geometry(G, gx, gy, qx, qy, z, jxx, jxy, jyy, p)
        shared_offset_row(
            W, i, sigma_a, G, ixx[p], ixy[p], iyy[p], tol2[p], max_iter, ex, ey, ok, R
        )
        nv = 0
        for j in range(s):
            if ok[j]:
                nv += 1
            else:
                ex[j] = 0.0
                ey[j] = 0.0
        row_sums(E8, float(nv), stack, vals, sums, out, 0, i)


@jit
def error_sums(X, valid, out):
    """Power sums out (F, E, k) of errors X (D, E, k, s) over the valid samples (E, k, s).

    Rows of out: count, sum e_i, sum e_i e_j (i <= j, row by row), sum r e_i, sum r²
    (r = |e|², summed over the components in order); invalid samples add exact zeros.
    F = 2 + 2 D + D (D + 1) / 2.
    """
    D, E, k, s = X.shape
    F = out.shape[0]
    Q = np.empty((F - 1, s))
    stack = np.empty((3, 64), dtype=np.int64)
    vals = np.empty((64, F - 1))
    sums = np.empty(F - 1)
    for e in range(E):
        for i in range(k):
            nv = 0
            for j in range(s):
                ok = valid[e, i, j]
                nv += 1 if ok else 0
                for d in range(D):
                    Q[d, j] = X[d, e, i, j] if ok else 0.0
                c = D
                for a in range(D):
                    for b in range(a, D):
                        Q[c, j] = Q[a, j] * Q[b, j]
                        c += 1
                r = Q[0, j] * Q[0, j]
                for d in range(1, D):
                    r += Q[d, j] * Q[d, j]
                for d in range(D):
                    Q[c + d, j] = r * Q[d, j]
                Q[F - 2, j] = r * r
            pairwise_rows(Q, s, sums, stack, vals)
            out[0, e, i] = nv
            for c in range(F - 1):
                out[1 + c, e, i] = sums[c]


# ---------------------------------------------------------------------------------------------
# Planner: the exact clearance of Dubins legs from circles, and the shortest clear word
# ---------------------------------------------------------------------------------------------
@jit
def _minimum(a, b):
    """``np.minimum`` of two floats (a NaN wins)."""
    if a != a:
        return a
    if b != b:
        return b
    return a if a <= b else b


@jit
def leg_distance(x, y, h, turns, seg, rho, qx, qy):
    """Minimum distance from (qx, qy) to one Dubins leg (start x, y, h; turns (3,), seg (3,)).

    Each segment's minimum is interior (the radial foot on an arc, the perpendicular foot on a
    line) or at an end; the ends are shared between consecutive segments, so they are counted
    once: the leg start, then every segment end (``planning.geometry.leg_clearance``).
    """
    cos_h = np.cos(h)
    sin_h = np.sin(h)
    dx = qx - x
    dy = qy - y
    dist = np.sqrt(dx * dx + dy * dy)
    for j in range(3):
        ell = seg[j]
        k = turns[j]
        if k == 0:  # straight segment
            x1 = x + ell * cos_h
            y1 = y + ell * sin_h
            h1, c1, s1 = h, cos_h, sin_h
            ux = qx - x
            uy = qy - y
            t = ux * cos_h + uy * sin_h
            d = np.abs(uy * cos_h - ux * sin_h)  # distance to the line
            if t <= 0.0 or t >= ell:
                d = np.inf
        else:
            kf = float(k)
            h1 = h + kf * ell / rho
            c1 = np.cos(h1)
            s1 = np.sin(h1)
            ox = x - kf * rho * sin_h  # turning centre
            oy = y + kf * rho * cos_h
            x1 = ox + kf * rho * s1
            y1 = oy - kf * rho * c1
            vx = qx - ox
            vy = qy - oy
            # polar angle of v = q - o from the arc start direction e0 = k (sin h, -cos h),
            # counted in the turning sense, in (-pi, pi]
            rel = np.arctan2(cos_h * vx + sin_h * vy, kf * (sin_h * vx - cos_h * vy))
            sweep = ell / rho
            lim = sweep - 2.0 * np.pi if rel < 0.0 else sweep - 0.0
            d = np.abs(np.sqrt(vx * vx + vy * vy) - rho)
            if not rel <= lim:
                d = np.inf
        dist = _minimum(dist, d)
        ex = qx - x1
        ey = qy - y1
        dist = _minimum(dist, np.sqrt(ex * ex + ey * ey))
        x, y, h, cos_h, sin_h = x1, y1, h1, c1, s1
    return dist


@jit
def leg_distances(S, turns, seg, rho, cx, cy, out):
    """out[i, c]: minimum distance from circle centre c (cx, cy (m,)) to leg i (S (n, 3),
    turns (n, 3) int8, seg (n, 3))."""
    for i in range(S.shape[0]):
        for c in range(cx.shape[0]):
            out[i, c] = leg_distance(S[i, 0], S[i, 1], S[i, 2], turns[i], seg[i], rho, cx[c], cy[c])


@jit
def shortest_clear_words(A, B, segs, totals, ctr, rad, turns, rho, tol, cost, word):
    """Per leg A[i] -> B[i], the shortest word (``totals`` (n, 6)) clear of every circle.

    Words in stable order of length; a circle is checked exactly only when the leg passes its
    ellipse test |c - a| + |c - b| - 2 r <= L + tol; the first word with every clearance
    >= -tol wins. ``cost`` (n,) and ``word`` (n,) int8 are filled (+inf and -1 where none is).
    """
    n = A.shape[0]
    m = ctr.shape[0]
    nw = totals.shape[1]
    rank = np.empty(nw, dtype=np.int64)
    focal = np.empty(m)
    for i in range(n):
        ax, ay, ah = A[i, 0], A[i, 1], A[i, 2]
        for c in range(m):
            ux = ctr[c, 0] - ax
            uy = ctr[c, 1] - ay
            vx = ctr[c, 0] - B[i, 0]
            vy = ctr[c, 1] - B[i, 1]
            focal[c] = np.sqrt(ux * ux + uy * uy) + np.sqrt(vx * vx + vy * vy) - 2.0 * rad[c]
        for r in range(nw):  # stable insertion sort of the word lengths
            rank[r] = r
        for r in range(1, nw):
            key = rank[r]
            q = r - 1
            while q >= 0 and totals[i, rank[q]] > totals[i, key]:
                rank[q + 1] = rank[q]
                q -= 1
            rank[q + 1] = key
        cost[i] = np.inf
        word[i] = -1
        for r in range(nw):
            w = rank[r]
            L = totals[i, w]
            if not np.isfinite(L):
                break
            clear = True
            for c in range(m):
                if focal[c] <= L + tol:
                    d = leg_distance(ax, ay, ah, turns[w], segs[i, w], rho, ctr[c, 0], ctr[c, 1])
                    if d - rad[c] < -tol:
                        clear = False
                        break
            if clear:
                cost[i] = L
                word[i] = w
                break


# ---------------------------------------------------------------------------------------------
# Ocean: the path sums of rays in a piecewise-linear profile (``usblkit.ocean``)
# ---------------------------------------------------------------------------------------------
#: kinds of a ray's bound (``usblkit.ocean``): open, turning point, reflection
_OPEN, _TURN, _REFLECT = 0, 1, 2


@jit
def _log1p_ratio(u):
    """ln(1 + u)/u, 1 at u = 0."""
    if u == 0.0:
        return 1.0
    return np.log1p(u) / u


@jit
def _layer_terms(ca, cb, sa, sb, dz, g, xi, full, acc):
    """acc += (x, t, dx/dxi, dx/dc0, dt/dc0) of a pass from speed ca to cb over dz
    (``usblkit.ocean``'s layer closed forms; t, dx/dc0 and dt/dc0 only if ``full``)."""
    w = (ca + cb) * dz
    q = sa + sb
    acc[0] += xi * w / q
    acc[2] += w / (q * sa * sb)
    if full:
        k = xi * xi * w / (q * (1.0 + sb))
        acc[1] += dz / ca * _log1p_ratio(g * dz / ca) + k * _log1p_ratio(k * g)
        acc[3] += xi * w / (sa * sb * (cb * sa + ca * sb))
        acc[4] += (
            -w * (1.0 - xi * xi * (ca * ca + cb * cb)) / ((ca * sa + cb * sb) * ca * sa * cb * sb)
        )


@jit
def _turn_terms(ca, sa, cv, g_abs, xi, full, acc):
    """acc += the terms from speed ca to the turning point (c = cv = 1/xi), gradient g_abs."""
    acc[0] += sa / (g_abs * xi)
    acc[2] += -1.0 / (g_abs * xi * xi * sa)
    if full:
        dcv = cv * cv * sa * sa / (cv + ca)
        acc[1] += np.log1p((dcv + cv * sa) / ca) / g_abs
        acc[3] += -xi * ca / (g_abs * sa)
        acc[4] += -(xi * xi * ca / (sa * (1.0 + sa)) + 1.0 / ca) / g_abs


@jit
def _clip0(v):
    """``np.maximum(v, 0.0)`` of a float (NaN stays NaN)."""
    return 0.0 if v < 0.0 else v


@jit
def _sine(c0, sin0, c):
    """abs(sin theta) where the speed is c, of the ray (c0, sin0), without cancellation."""
    return np.sqrt(_clip0((c0 - c) * (c0 + c) + (c * sin0) ** 2)) / c0


@jit
def _node_a(c0, sin0, c):
    """(c0 s)² at speed c (<= 0: the ray cannot reach that speed)."""
    return (c0 - c) * (c0 + c) + (c * sin0) ** 2


@jit
def _segment(z, c, g, c0, sin0, off, xi, za, zb, full, acc):
    """acc += the sums over [za, zb] (no turning point inside): the partial layers at the
    ends in closed form, the whole layers between them (those the ray reaches at both ends)."""
    if not zb > za:
        return
    n = z.shape[0]
    ia = min(max(np.searchsorted(z, za, side="right") - 1, 0), n - 2)
    ib = min(max(np.searchsorted(z, zb, side="left") - 1, 0), n - 2)
    ca = np.interp(za, z, c) + off
    cb = np.interp(zb, z, c) + off
    sa = _sine(c0, sin0, ca)
    sb = _sine(c0, sin0, cb)
    if ia >= ib:
        _layer_terms(ca, cb, sa, sb, zb - za, g[ia], xi, full, acc)
        return
    cj = c[ia + 1] + off
    aj = _node_a(c0, sin0, cj)
    sj = np.sqrt(_clip0(aj)) / c0
    _layer_terms(ca, cj, sa, sj, z[ia + 1] - za, g[ia], xi, full, acc)
    for j in range(ia + 1, ib):
        ck = c[j + 1] + off
        ak = _node_a(c0, sin0, ck)
        sk = np.sqrt(_clip0(ak)) / c0
        if aj > 0.0 and ak > 0.0:
            _layer_terms(cj, ck, sj, sk, z[j + 1] - z[j], g[j], xi, full, acc)
        cj, aj, sj = ck, ak, sk
    _layer_terms(cj, cb, sj, sb, zb - z[ib], g[ib], xi, full, acc)


@jit
def ray_segments(z, c, g, c0, cos0, sin0, off, za, zb, full, out):
    """out[:, i] = the sums (x, t, dx/dxi, dx/dc0, dt/dc0) of ray i over [za[i], zb[i]]
    (0 where zb <= za)."""
    acc = np.empty(5)
    for i in range(c0.shape[0]):
        acc[:] = 0.0
        _segment(z, c, g, c0[i], sin0[i], off[i], cos0[i] / c0[i], za[i], zb[i], full, acc)
        for r in range(5):
            out[r, i] = acc[r]


@jit
def _bound(z, c, g, ray, zq, down, reflects, full, acc):
    """acc = the sums from zq to the ray's bound below (``down``) or above it; returns the
    bound's kind and depth. The bound is the turning point in the layer next to the first node
    beyond zq that the ray cannot reach (c0 s <= 0 there), else the table's end if it
    ``reflects``, else open (NaN sums)."""
    a0, s0, d0, xi, cv = ray
    n = z.shape[0]
    hit = -1
    if down:
        for j in range(np.searchsorted(z, zq, side="right"), n):
            if _node_a(a0, s0, c[j] + d0) <= 0.0:
                hit = j
                break
    else:
        for j in range(np.searchsorted(z, zq, side="left") - 1, -1, -1):
            if _node_a(a0, s0, c[j] + d0) <= 0.0:
                hit = j
                break
    acc[:] = 0.0
    if hit >= 0:
        if down:
            j = max(hit - 1, 0)
            zt0 = max(zq, z[j])
            _segment(z, c, g, a0, s0, d0, xi, zq, zt0, full, acc)
        else:
            j = min(hit, n - 2)
            zt0 = min(zq, z[j + 1])
            _segment(z, c, g, a0, s0, d0, xi, zt0, zq, full, acc)
        ct = np.interp(zt0, z, c) + d0
        st = _sine(a0, s0, ct)
        gj = abs(g[j])
        _turn_terms(ct, st, cv, gj, xi, full, acc)
        dzt = cv * cv * st * st / ((cv + ct) * gj)
        return _TURN, zt0 + dzt if down else zt0 - dzt
    if reflects:
        end = z[n - 1] if down else z[0]
        if down:
            _segment(z, c, g, a0, s0, d0, xi, zq, end, full, acc)
        else:
            _segment(z, c, g, a0, s0, d0, xi, end, zq, full, acc)
        return _REFLECT, end
    acc[:] = np.nan
    return _OPEN, np.nan


@jit
def ray_bounds(z, c, g, top, bottom, c0, cos0, sin0, off, z_lo, z_hi, full, P, Q, R, kinds,
               depths):  # fmt: skip
    """The path sums of rays i between z_lo[i] <= z_hi[i] and their two bounds.

    P[:, i] over [upper bound, z_lo], Q over [z_lo, z_hi], R over [z_hi, lower bound] (rows x,
    t, dx/dxi, dx/dc0, dt/dc0; NaN for an open side); kinds[0|1, i] the kind of the upper
    (lower) bound (open, turning point, reflection at the table's first node if ``top``, at
    its last if ``bottom``), depths[0|1, i] its depth (NaN if open) (:func:`_bound`).
    """
    acc = np.empty(5)
    for i in range(c0.shape[0]):
        ray = (c0[i], sin0[i], off[i], cos0[i] / c0[i], c0[i] / cos0[i])
        kinds[1, i], depths[1, i] = _bound(z, c, g, ray, z_hi[i], True, bottom, full, acc)
        R[:, i] = acc
        kinds[0, i], depths[0, i] = _bound(z, c, g, ray, z_lo[i], False, top, full, acc)
        P[:, i] = acc
        acc[:] = 0.0
        _segment(z, c, g, ray[0], ray[1], ray[2], ray[3], z_lo[i], z_hi[i], full, acc)
        Q[:, i] = acc


@jit
def _side_delay(z, c, g, ray, zq, down, reflects, need, acc):
    """A lower bound [s] of the vertical delay tau = t - xi x from zq to the ray's bound below
    (``down``) or above it (:func:`_bound`): the layers' own tau added outward from zq, stopped
    as soon as the sum reaches ``need``; +inf where the side is open (the ray leaves the
    table), the whole sum at a reflection or a turning point."""
    a0, s0, d0, xi, cv = ray
    n = z.shape[0]
    tau = 0.0
    zp = zq
    cp = np.interp(zq, z, c) + d0
    sp = _sine(a0, s0, cp)
    if down:
        j = np.searchsorted(z, zq, side="right")  # the first node below zq
        while True:
            if tau >= need:
                return tau
            if j >= n:
                return tau if reflects else np.inf
            cj = c[j] + d0
            aj = _node_a(a0, s0, cj)
            acc[:] = 0.0
            if aj <= 0.0:  # the ray turns in this layer
                _turn_terms(cp, sp, cv, abs(g[j - 1]), xi, True, acc)
                return tau + (acc[1] - xi * acc[0])
            sj = np.sqrt(aj) / a0
            if z[j] > zp:
                _layer_terms(cp, cj, sp, sj, z[j] - zp, g[j - 1], xi, True, acc)
                tau += acc[1] - xi * acc[0]
            zp, cp, sp = z[j], cj, sj
            j += 1
    j = np.searchsorted(z, zq, side="left") - 1  # the last node above zq
    while True:
        if tau >= need:
            return tau
        if j < 0:
            return tau if reflects else np.inf
        cj = c[j] + d0
        aj = _node_a(a0, s0, cj)
        acc[:] = 0.0
        if aj <= 0.0:
            _turn_terms(cp, sp, cv, abs(g[j]), xi, True, acc)
            return tau + (acc[1] - xi * acc[0])
        sj = np.sqrt(aj) / a0
        if zp > z[j]:
            _layer_terms(cj, cp, sj, sp, zp - z[j], g[j], xi, True, acc)
            tau += acc[1] - xi * acc[0]
        zp, cp, sp = z[j], cj, sj
        j -= 1


@jit
def ray_delays(z, c, g, top, bottom, c0, cos0, sin0, off, z_lo, z_hi, need, out):
    """out[0|1, i]: lower bounds [s] of the vertical delays of ray i above z_lo[i] (to its
    upper bound) and below z_hi[i] (to its lower bound), each summed only until it reaches
    need[i] (:func:`_side_delay`; +inf on an open side)."""
    acc = np.empty(5)
    for i in range(c0.shape[0]):
        ray = (c0[i], sin0[i], off[i], cos0[i] / c0[i], c0[i] / cos0[i])
        out[0, i] = _side_delay(z, c, g, ray, z_lo[i], False, top, need[i], acc)
        out[1, i] = _side_delay(z, c, g, ray, z_hi[i], True, bottom, need[i], acc)


@jit
def direct_sums(z, c, g, z_lo, z_hi, off, c0, cos0, sin0, which, out):
    """Sums of the direct ray i over [z_lo[i], z_hi[i]], layer by layer (``usblkit.ocean``'s
    closed forms, in the order of operations of its per-layer NumPy expressions).

    ``which`` 0: out[0] = x [m], out[1] = dx/dxi [m²/s]; 1: out[0] = t [s]; 2: out[0] =
    dx/dc0 [s], out[1] = dt/dc0 [s²/m]. The end speeds of a layer's overlap are c[j] + off +
    g[j] (a - z[j]); layers without overlap add nothing.
    """
    n_layers = z.shape[0] - 1
    for i in range(c0.shape[0]):
        lo, hi, d0, a0, s0 = z_lo[i], z_hi[i], off[i], c0[i], sin0[i]
        xi = cos0[i] / a0
        first = max(np.searchsorted(z, lo, side="right") - 1, 0)
        last = min(np.searchsorted(z, hi, side="left"), n_layers)
        r0 = 0.0
        r1 = 0.0
        for j in range(first, last):
            a = min(max(lo, z[j]), z[j + 1])
            b = min(max(hi, z[j]), z[j + 1])
            dz = b - a
            if not dz > 0.0:
                continue
            ca = c[j] + d0 + g[j] * (a - z[j])
            cb = c[j] + d0 + g[j] * (b - z[j])
            sa = _sine(a0, s0, ca)
            sb = _sine(a0, s0, cb)
            if which == 0:
                r0 += xi * (ca + cb) * dz / (sa + sb)
                r1 += (ca + cb) * dz / ((sa + sb) * sa * sb)
            elif which == 1:
                gl = (cb - ca) / dz
                k = xi * xi * (ca + cb) * dz / ((sa + sb) * (1.0 + sb))
                r0 += dz / ca * _log1p_ratio(gl * dz / ca) + k * _log1p_ratio(k * gl)
            else:
                w = (ca + cb) * dz
                r0 += xi * w / (sa * sb * (cb * sa + ca * sb))
                num = -w * (1.0 - xi * xi * (ca * ca + cb * cb))
                r1 += num / ((ca * sa + cb * sb) * ca * sa * cb * sb)
        out[0, i] = r0
        out[1, i] = r1


@jit
def max_speeds(z, c, z_lo, z_hi, off, out):
    """out[i] = max c over [z_lo[i], z_hi[i]] (at an end or an interior node) + off[i]."""
    n = z.shape[0]
    for i in range(z_lo.shape[0]):
        lo, hi = z_lo[i], z_hi[i]
        m = max(np.interp(lo, z, c), np.interp(hi, z, c))
        for j in range(np.searchsorted(z, lo, side="right"), n - 1):
            if not z[j] < hi:
                break
            if z[j] > lo and c[j] > m:
                m = c[j]
        out[i] = m + off[i]


@jit
def grid_nodes(z, c, g, off, cv, S, cum, nd, nu, TD, TU):
    """Per ray k of a grid (c0 = cv[k], horizontal where the speed is cv[k], xi = 1/cv[k]) at
    every node j of the table (speeds c + off): S[j, k] = abs(sin theta) there; cum[:, j, k]
    the sums (x, dx/dxi, t) of the whole layers before node j that the ray crosses (both ends
    reachable, as :func:`_segment` counts them), so that layers ia..ib-1 sum to
    cum[:, ib, k] - cum[:, ia, k]; nd[j, k] the first node >= j the ray cannot reach (n if
    none, nd has n + 1 rows) and nu[j, k] the last node <= j it cannot reach (-1 if none).

    TD[:, j, k] (x, dx/dxi, t) from node j down to the ray's bound: the whole layers to the
    last node it reaches and the turning arc in the next layer (:func:`_bound`'s terms), or
    the layers to the last node if it reaches every one (a reflection there); NaN if it cannot
    reach node j. TU[:, j, k] the same from node j up."""
    n = z.shape[0]
    acc = np.empty(5)
    for k in range(cv.shape[0]):
        c0 = cv[k]
        xi = 1.0 / c0
        for j in range(n):
            S[j, k] = np.sqrt(_clip0(_node_a(c0, 0.0, c[j] + off))) / c0
        cum[0, 0, k] = 0.0
        cum[1, 0, k] = 0.0
        cum[2, 0, k] = 0.0
        for j in range(n - 1):
            acc[:] = 0.0
            if _node_a(c0, 0.0, c[j] + off) > 0.0 and _node_a(c0, 0.0, c[j + 1] + off) > 0.0:
                _layer_terms(c[j] + off, c[j + 1] + off, S[j, k], S[j + 1, k], z[j + 1] - z[j],
                             g[j], xi, True, acc)  # fmt: skip
            cum[0, j + 1, k] = cum[0, j, k] + acc[0]
            cum[1, j + 1, k] = cum[1, j, k] + acc[2]
            cum[2, j + 1, k] = cum[2, j, k] + acc[1]
        nxt = n
        nd[n, k] = n
        for j in range(n - 1, -1, -1):
            if _node_a(c0, 0.0, c[j] + off) <= 0.0:
                nxt = j
            nd[j, k] = nxt
        prv = -1
        for j in range(n):
            if _node_a(c0, 0.0, c[j] + off) <= 0.0:
                prv = j
            nu[j, k] = prv
        for j in range(n):
            hit = nd[j, k]
            for r in range(3):
                TD[r, j, k] = np.nan
                TU[r, j, k] = np.nan
            if hit > j:
                jt = hit - 1 if hit < n else n - 1
                for r in range(3):
                    TD[r, j, k] = cum[r, jt, k] - cum[r, j, k]
                if hit < n:
                    acc[:] = 0.0
                    _turn_terms(c[jt] + off, S[jt, k], c0, abs(g[jt]), xi, True, acc)
                    TD[0, j, k] += acc[0]
                    TD[1, j, k] += acc[2]
                    TD[2, j, k] += acc[1]
            hit = nu[j, k]
            if hit < j:
                jt = hit + 1
                for r in range(3):
                    TU[r, j, k] = cum[r, j, k] - cum[r, jt, k]
                if hit >= 0:
                    acc[:] = 0.0
                    _turn_terms(c[jt] + off, S[jt, k], c0, abs(g[hit]), xi, True, acc)
                    TU[0, j, k] += acc[0]
                    TU[1, j, k] += acc[2]
                    TU[2, j, k] += acc[1]


@jit
def _grid_segment(z, c, g, off, S, cum, k, xi, za, zb, ia, ib, ca, cb, sa, sb, full, acc):
    """acc += the sums (x, dx/dxi, and t if ``full``) over [za, zb] of grid ray k
    (:func:`_segment` with the whole layers from the running sums); ia, ib the layers of za
    and zb as there."""
    if not zb > za:
        return
    if ia >= ib:
        _layer_terms(ca, cb, sa, sb, zb - za, g[ia], xi, full, acc)
        return
    _layer_terms(ca, c[ia + 1] + off, sa, S[ia + 1, k], z[ia + 1] - za, g[ia], xi, full, acc)
    acc[0] += cum[0, ib, k] - cum[0, ia + 1, k]
    acc[2] += cum[1, ib, k] - cum[1, ia + 1, k]
    if full:
        acc[1] += cum[2, ib, k] - cum[2, ia + 1, k]
    _layer_terms(c[ib] + off, cb, S[ib, k], sb, zb - z[ib], g[ib], xi, full, acc)


@jit
def _grid_side(z, c, g, off, S, cum, nd, nu, TD, TU, k, c0, zq, cq, sq, j0, down, reflects,
               full, acc):  # fmt: skip
    """acc = the sums (x, dx/dxi, and t if ``full``) from zq (speed cq, sine sq) to grid ray
    k's bound below (``down``) or above; returns its kind (:func:`_bound`: the partial layer
    at zq, then TD or TU of :func:`grid_nodes` from the node next to it). j0: the first node
    below zq (``down``), else the last node above it (-1: none)."""
    n = z.shape[0]
    xi = 1.0 / c0
    acc[:] = 0.0
    if down:
        if j0 >= n:  # zq at the last node
            if reflects:
                return _REFLECT
            acc[:] = np.nan
            return _OPEN
        hit = nd[j0, k]
        if hit == j0:  # the ray turns in zq's own layer
            _turn_terms(cq, sq, c0, abs(g[max(j0 - 1, 0)]), xi, full, acc)
            return _TURN
        if hit < n or reflects:
            _layer_terms(cq, c[j0] + off, sq, S[j0, k], z[j0] - zq, g[max(j0 - 1, 0)], xi, full,
                         acc)  # fmt: skip
            acc[0] += TD[0, j0, k]
            acc[2] += TD[1, j0, k]
            if full:
                acc[1] += TD[2, j0, k]
            return _TURN if hit < n else _REFLECT
    else:
        if j0 < 0:  # zq at the first node
            if reflects:
                return _REFLECT
            acc[:] = np.nan
            return _OPEN
        hit = nu[j0, k]
        if hit == j0:
            _turn_terms(cq, sq, c0, abs(g[min(j0, n - 2)]), xi, full, acc)
            return _TURN
        if hit >= 0 or reflects:
            _layer_terms(c[j0] + off, cq, S[j0, k], sq, zq - z[j0], g[min(j0, n - 2)], xi, full,
                         acc)  # fmt: skip
            acc[0] += TU[0, j0, k]
            acc[2] += TU[1, j0, k]
            if full:
                acc[1] += TU[2, j0, k]
            return _TURN if hit >= 0 else _REFLECT
    acc[:] = np.nan
    return _OPEN


@jit
def _window_entries(cv, k0, xi_edge, xi_lo, xi_hi, G):
    """The first and last entry (e_a, e_b) of the table cells of :func:`grid_tables` (entry 0
    at ray parameter xi_edge, entry e >= 1 at 1/cv[k0 + e - 1], none past the grid) whose
    ray parameters meet [xi_lo, xi_hi] (e_a > e_b where none does); every entry where the
    window is the whole line."""
    if xi_lo == -np.inf and xi_hi == np.inf:
        return 0, G - 1
    K = cv.shape[0]
    e_a, e_b = G, -1
    xa = xi_edge
    for j in range(G - 1):
        k = k0 + j
        if k >= K:
            break
        xb = 1.0 / cv[k]
        if min(xa, xb) <= xi_hi and max(xa, xb) >= xi_lo:
            if j < e_a:
                e_a = j
            e_b = j + 1
        xa = xb
    return e_a, e_b


@jit
def grid_tables(z, c, g, top, bottom, off, cv, S, cum, nd, nu, TD, TU, z_lo, z_hi, c_star, k0,
                edge, reach, xi_lo, xi_hi, X3, D3, kinds):  # fmt: skip
    """x and dx/dxi of P, Q, R (X3, D3 (3, M, G)) and the bounds' kinds (2, M, G) of each
    pair i (z_lo[i] <= z_hi[i], speed offset ``off``) on its table: entry 0 the ray of grazing
    angle ``edge`` at c_star[i] (exact, :func:`_bound`), entries 1.. the grid rays
    k0[i], k0[i] + 1, ... (cv > c_star[i]) from the running sums of :func:`grid_nodes`;
    entries past the grid are NaN. x_Q falls along the table and every family's x is at least
    x_Q, so P and R are evaluated only from the entry before the first with x_Q <= reach[i]
    (the pair's largest distance); before it they are NaN and the bounds open. Only the
    entries of the cells whose ray parameters (1/cv, cos(edge)/c_star at entry 0) meet
    [xi_lo[i], xi_hi[i]] are evaluated (the span from the first such cell to the last); the
    others are NaN and open too."""
    n = z.shape[0]
    K = cv.shape[0]
    G = X3.shape[2]
    acc = np.empty(5)
    for i in range(z_lo.shape[0]):
        lo, hi, cs = z_lo[i], z_hi[i], c_star[i]
        ray = (cs, np.sin(edge), off, np.cos(edge) / cs, cs / np.cos(edge))
        e_a, e_b = _window_entries(cv, k0[i], np.cos(edge) / cs, xi_lo[i], xi_hi[i], G)
        first = G  # the first entry (of the window) with x_Q <= reach
        X3[1, i, 0], D3[1, i, 0] = np.nan, np.nan
        if e_a == 0:
            acc[:] = 0.0
            _segment(z, c, g, ray[0], ray[1], ray[2], ray[3], lo, hi, False, acc)
            X3[1, i, 0], D3[1, i, 0] = acc[0], acc[2]
            if X3[1, i, 0] <= reach[i]:
                first = 0
        c_lo = np.interp(lo, z, c) + off
        c_hi = np.interp(hi, z, c) + off
        ia = min(max(np.searchsorted(z, lo, side="right") - 1, 0), n - 2)
        ib = min(max(np.searchsorted(z, hi, side="left") - 1, 0), n - 2)
        j_dn = np.searchsorted(z, hi, side="right")
        j_up = np.searchsorted(z, lo, side="left") - 1
        for e in range(1, G):
            k = k0[i] + e - 1
            if k >= K or e < e_a or e > e_b:
                X3[1, i, e] = np.nan
                D3[1, i, e] = np.nan
                continue
            c0 = cv[k]
            acc[0] = 0.0
            acc[2] = 0.0
            _grid_segment(z, c, g, off, S, cum, k, 1.0 / c0, lo, hi, ia, ib, c_lo, c_hi,
                          _sine(c0, 0.0, c_lo), _sine(c0, 0.0, c_hi), False, acc)  # fmt: skip
            X3[1, i, e], D3[1, i, e] = acc[0], acc[2]
            if first == G and acc[0] <= reach[i]:
                first = e
        start = max(first - 1, 0)
        for e in range(G):
            k = k0[i] + e - 1
            if e < start or k >= K or e < e_a or e > e_b:
                for r in (0, 2):
                    X3[r, i, e] = np.nan
                    D3[r, i, e] = np.nan
                kinds[0, i, e] = _OPEN
                kinds[1, i, e] = _OPEN
                continue
            if e == 0:  # exact sums of the grazing ray (as ray_bounds)
                kinds[1, i, 0], _ = _bound(z, c, g, ray, hi, True, bottom, False, acc)
                X3[2, i, 0], D3[2, i, 0] = acc[0], acc[2]
                kinds[0, i, 0], _ = _bound(z, c, g, ray, lo, False, top, False, acc)
                X3[0, i, 0], D3[0, i, 0] = acc[0], acc[2]
                continue
            c0 = cv[k]
            kinds[1, i, e] = _grid_side(z, c, g, off, S, cum, nd, nu, TD, TU, k, c0, hi, c_hi,
                                        _sine(c0, 0.0, c_hi), j_dn, True, bottom, False,
                                        acc)  # fmt: skip
            X3[2, i, e], D3[2, i, e] = acc[0], acc[2]
            kinds[0, i, e] = _grid_side(z, c, g, off, S, cum, nd, nu, TD, TU, k, c0, lo, c_lo,
                                        _sine(c0, 0.0, c_lo), j_up, False, top, False,
                                        acc)  # fmt: skip
            X3[0, i, e], D3[0, i, e] = acc[0], acc[2]


@jit
def _entry_times(z, c, g, top, bottom, off, cv, S, cum, nd, nu, TD, TU, lo, hi, cs, km, edge,
                 acc, T):  # fmt: skip
    """T[0..2] = the travel times over P, Q, R of one table entry of the pair (lo, hi, cs):
    grid ray km from the running sums, or where km < 0 the grazing ray at ``edge``."""
    n = z.shape[0]
    if km < 0:
        ray = (cs, np.sin(edge), off, np.cos(edge) / cs, cs / np.cos(edge))
        _bound(z, c, g, ray, hi, True, bottom, True, acc)
        T[2] = acc[1]
        _bound(z, c, g, ray, lo, False, top, True, acc)
        T[0] = acc[1]
        acc[:] = 0.0
        _segment(z, c, g, ray[0], ray[1], ray[2], ray[3], lo, hi, True, acc)
        T[1] = acc[1]
        return
    c0 = cv[km]
    xi = 1.0 / c0
    c_lo = np.interp(lo, z, c) + off
    c_hi = np.interp(hi, z, c) + off
    s_lo = _sine(c0, 0.0, c_lo)
    s_hi = _sine(c0, 0.0, c_hi)
    ia = min(max(np.searchsorted(z, lo, side="right") - 1, 0), n - 2)
    ib = min(max(np.searchsorted(z, hi, side="left") - 1, 0), n - 2)
    acc[:] = 0.0
    _grid_segment(z, c, g, off, S, cum, km, xi, lo, hi, ia, ib, c_lo, c_hi, s_lo, s_hi, True,
                  acc)  # fmt: skip
    T[1] = acc[1]
    _grid_side(z, c, g, off, S, cum, nd, nu, TD, TU, km, c0, hi, c_hi, s_hi,
               np.searchsorted(z, hi, side="right"), True, bottom, True, acc)  # fmt: skip
    T[2] = acc[1]
    _grid_side(z, c, g, off, S, cum, nd, nu, TD, TU, km, c0, lo, c_lo, s_lo,
               np.searchsorted(z, lo, side="left") - 1, False, top, True, acc)  # fmt: skip
    T[0] = acc[1]


@jit
def grid_times(z, c, g, top, bottom, off, cv, S, cum, nd, nu, TD, TU, z_lo, z_hi, c_star, k, edge,
               T3):  # fmt: skip
    """T3[:, m]: the travel times over P, Q, R of table entry k[m] of pair m (a grid ray from
    the running sums, or the grazing ray at ``edge`` of :func:`grid_tables` where k[m] < 0)."""
    acc = np.empty(5)
    T = np.empty(3)
    for m in range(z_lo.shape[0]):
        _entry_times(z, c, g, top, bottom, off, cv, S, cum, nd, nu, TD, TU, z_lo[m], z_hi[m],
                     c_star[m], k[m], edge, acc, T)  # fmt: skip
        for r in range(3):
            T3[r, m] = T[r]


@jit
def _fsum3(c0, c1, c2, v0, v1, v2):
    """c0 v0 + c1 v1 + c2 v2, a part with c = 0 not counted (``ocean._combine``)."""
    s = 0.0
    if c0 != 0.0:
        s += c0 * v0
    if c1 != 0.0:
        s += c1 * v1
    if c2 != 0.0:
        s += c2 * v2
    return s


@jit
def lead_cells(z, c, g, top, bottom, off, cv, S, cum, nd, nu, TD, TU, z_lo, z_hi, c_star, k0,
               edge, X3, D3, kinds, phi, cut, co, n_lower, n_upper, above, pair, X, T_first,
               out, cells):  # fmt: skip
    """The table cells where a turned or reflected eigenray of query q (distance X[q], pair
    pair[q] of the tables X3, D3, kinds, phi, cut of :func:`grid_tables`) may arrive first:
    (q, family, cell) in cells[:, :n] (n returned; only the first cells.shape[1] are written),
    out[q] whether q has one.

    In each cell (entries a, b) of each family (co (F, 3, 2) on P, Q, R for a source below /
    above, n_lower, n_upper bounds) that can hold a root for X (a sign change of x - X, or a
    caustic with X beyond both ends: dx changes sign), with F(xi) = xi X + tau(xi) the
    family's time function (F' = X - x, F'' = -dx/dxi) and F_e = T_e + xi_e d_e, d_e = X - x_e:
    a root reached from an end e along a monotone branch has T = T_e + integral of xi dx, so
    T_e + min(xi_a d_e, xi_b d_e) <= T <= T_e + max(xi_a d_e, xi_b d_e). A cell with a caustic
    takes the smaller lower bound of its two ends (its roots are reached from one). A
    monotone cell brackets exactly one root, reached from both ends: the larger lower bound
    and the smaller upper bound; where x rises with xi, F is concave and the root its maximum
    (T >= F_a, F_b), where x falls, F is convex and the root its minimum (T <= F_a, F_b); a
    cell whose lower bound exceeds its upper one is not continuous (a jump the table does not
    mark): it is kept and bounds nothing. U,
    the smallest upper bound over the query's monotone brackets (a root the whole search
    solves), and T_first bound the first arrival: a cell is kept if its lower bound is within
    1e-9 relative of min(U, T_first). The ends' times come from :func:`_entry_times`, only
    for candidate cells, once per pair while consecutive queries share it. A cell whose right
    end's beta x_Q exceeds X holds no root (x >= beta x_Q, and x_Q falls as phi grows). As
    the search, a cell whose dx has the same sign at both ends is taken as monotone.
    """
    G = X3.shape[2]
    F = co.shape[0]
    cap = cells.shape[1]
    acc = np.empty(5)
    Tm = np.empty((G, 3))
    done = np.empty(G, dtype=np.int64)
    done[:] = -1
    cand_f = np.empty(F * G, dtype=np.int64)
    cand_j = np.empty(F * G, dtype=np.int64)
    cand_lb = np.empty(F * G)
    cof = np.empty((2, F, 3))
    for sd in range(2):
        for f in range(F):
            for r in range(3):
                cof[sd, f, r] = co[f, r, sd]
    n_out = 0
    for q in range(X.shape[0]):
        p = pair[q]
        side = 1 if above[p] else 0
        Xq = X[q]
        lo, hi, cs = z_lo[p], z_hi[p], c_star[p]
        nc = 0
        U = np.inf
        for j in range(G - 1):
            if cut[p, j] or phi[p, j + 1] != phi[p, j + 1]:
                continue
            # every family crosses [z_lo, z_hi] beta >= 1 times and x_Q falls as phi grows: a
            # cell whose right end's beta x_Q is beyond X holds no root of the family
            q_b = X3[1, p, j + 1]
            if q_b > Xq:
                continue
            up_ok = kinds[0, p, j] != _OPEN and kinds[0, p, j + 1] != _OPEN
            low_ok = kinds[1, p, j] != _OPEN and kinds[1, p, j + 1] != _OPEN
            Pa, Qa, Ra = X3[0, p, j], X3[1, p, j], X3[2, p, j]
            Pb, Rb = X3[0, p, j + 1], X3[2, p, j + 1]
            for f in range(F):
                if (n_lower[f] > 0 and not low_ok) or (n_upper[f] > 0 and not up_ok):
                    continue
                c0, c1, c2 = cof[side, f, 0], cof[side, f, 1], cof[side, f, 2]
                if c1 * q_b > Xq:
                    continue
                xa = _fsum3(c0, c1, c2, Pa, Qa, Ra)
                xb = _fsum3(c0, c1, c2, Pb, q_b, Rb)
                if not (np.isfinite(xa) and np.isfinite(xb)):
                    continue
                da = _fsum3(c0, c1, c2, D3[0, p, j], D3[1, p, j], D3[2, p, j])
                db = _fsum3(c0, c1, c2, D3[0, p, j + 1], D3[1, p, j + 1], D3[2, p, j + 1])
                cand = (xa < Xq) != (xb < Xq)
                caustic = da * db < 0.0
                if not cand and caustic:  # dx/dxi changes sign: a caustic in the cell
                    if da > 0.0:  # x rises with xi at the left end, falls with phi: a minimum
                        cand = Xq < min(xa, xb)
                    else:
                        cand = Xq > max(xa, xb)
                if not cand:
                    continue
                for e in (j, j + 1):  # the entries' times, once per pair
                    if done[e] != p:
                        _entry_times(z, c, g, top, bottom, off, cv, S, cum, nd, nu, TD, TU, lo,
                                     hi, cs, -1 if e == 0 else k0[p] + e - 1, edge, acc,
                                     Tm[e])  # fmt: skip
                        done[e] = p
                ta = _fsum3(c0, c1, c2, Tm[j, 0], Tm[j, 1], Tm[j, 2])
                tb = _fsum3(c0, c1, c2, Tm[j + 1, 0], Tm[j + 1, 1], Tm[j + 1, 2])
                xi_a = np.cos(phi[p, j]) / cs
                xi_b = np.cos(phi[p, j + 1]) / cs
                d_a = Xq - xa
                d_b = Xq - xb
                lb_a = ta + min(xi_a * d_a, xi_b * d_a)
                lb_b = tb + min(xi_a * d_b, xi_b * d_b)
                if caustic:
                    lb = min(lb_a, lb_b)
                else:
                    lb = max(lb_a, lb_b)
                    ub = min(ta + max(xi_a * d_a, xi_b * d_a), tb + max(xi_a * d_b, xi_b * d_b))
                    F_a = ta + xi_a * d_a
                    F_b = tb + xi_b * d_b
                    if (da > 0.0 and db >= 0.0) or (da >= 0.0 and db > 0.0):  # F concave
                        lb = max(lb, max(F_a, F_b))
                    elif (da < 0.0 and db <= 0.0) or (da <= 0.0 and db < 0.0):  # F convex
                        ub = min(ub, min(F_a, F_b))
                    if lb > ub + 1e-9 * abs(ub):  # bounds that disagree: not continuous
                        lb = -np.inf
                    elif ub < U:  # NaN never
                        U = ub
                cand_f[nc] = f
                cand_j[nc] = j
                cand_lb[nc] = lb
                nc += 1
        limit = min(T_first[q], U) * (1.0 + 1e-9) + 1e-12
        kept = False
        for k in range(nc):
            if not (cand_lb[k] > limit):  # NaN keeps the cell
                if n_out < cap:
                    cells[0, n_out] = q
                    cells[1, n_out] = cand_f[k]
                    cells[2, n_out] = cand_j[k]
                n_out += 1
                kept = True
        out[q] = kept
    return n_out
