r"""USBL error budget at sea: position error per source vs slant range and elevation.

The fix is the standard USBL one: phases (direction) and the travel time (range) of one AUV
give its 3-D position, by ray tracing through the sound-speed profile
(:func:`usblkit.usbl.position_from_phases_and_time_at_sea`). For each source of error:

- **First order.** With H = dh/dX (square, 3 × 3) the fix is X = h⁻¹(measurements) and a
  perturbation G δν of the measurements moves it by H⁻¹ G δν, so each source contributes
  P_s = H⁻¹ G_s Σ_s G_sᵀ H⁻ᵀ: its 1σ 3-D error is sqrt(trace P_s) and its horizontal error
  (DRMS) sqrt(P_s,ee + P_s,nn). The sources are independent: the total is the root sum of
  squares, equal to sqrt(trace J⁻¹) of :func:`usblkit.fisher.sea_per_auv_fisher_information`.
- **Whether the first order holds.** At every grid point and for every source the fix is
  evaluated at sigma points of the source's whitened noise w (Σ_s = L Lᵀ, δν = L w):
  central differences at ±1σ give the second-order term (the Hessian A_c of each position
  component c in w) and the 1σ secant; the part of the error the linear term misses is, to
  second order for a Gaussian w,

  .. math:: \Delta^2 = \sum_c \tfrac14\big[(\operatorname{tr} A_c)^2
            + 2\operatorname{tr}(A_c^2)\big] + \lVert S - D\rVert_F^2

  (S the ±1σ secant slopes, D = H⁻¹ G_s L the linear ones: a third-order mismatch), and the
  **nonlinearity** of the source is Δ / σ_lin. The fix is also tried at ±``probe`` σ along each
  axis and diagonal of w. The linearisation holds where the nonlinearity is at most
  ``tolerance`` and every probe has a solution; elsewhere a Monte Carlo of ``samples`` draws of
  the source alone (and one of all sources together, for the total) gives the value: the
  share of fixes without a solution (the measured direction at or above the horizon, or no
  ray that uses up the travel time) and the RMS 3-D and horizontal error of those with one.
  The Monte Carlo is the one of the at-sea model (:func:`usblkit.montecarlo.sea.errors`: the
  truth simulated with the drawn errors through exact eigenrays, the processor fixing with
  the nominal values); a truth that no direct ray reaches under a drawn error counts as a fix
  without a solution.
- **Noise or bias.** Phase noise, timing noise, heading and roll/pitch are redrawn every ping
  (noise: the mean of N independent fixes has 1/sqrt(N) of their σ); the misalignment residual
  and the sound-speed error stay the same for a whole mission (bias: a draw per calibration
  or per cast, the same in every fix, so it does not average down). The error of the mean of
  N fixes at one point is sqrt(σ_noise²/N + σ_bias²) (:meth:`ErrorBudget.averaged`).
- **Refraction ignored** is the deterministic bias of a processor that assumes straight rays
  at the sound speed of the array (the paper's model), evaluated against ray-traced truth,
  exactly (no linearising): ‖X_straight - X_true‖. It is not part of the ray-traced totals.

Errors are also given as a percentage of the slant range, the form in which USBL makers state
accuracy, and the total horizontally as DRMS and 2DRMS.

Geometry: the AUV at slant range S and elevation e (depression angle of the straight line
below the horizontal) from the array: horizontal distance S cos e, depth z_a + S sin e. Every
grid point carries a status (:data:`STATUS`): ``linear``, ``monte-carlo`` (some source's
linearisation fails: its value and the total come from the Monte Carlo), ``shadow`` (no ray
of the profile's arrival reaches the AUV: with ``"first"``, no eigenray of any family) or
``out-of-cast`` (the AUV is deeper than the profile's last depth); the last two have no value
(NaN). A grid with no point inside the profile is refused.

Hand-written: the error propagation is this package's own at-sea model; the sampling reuses
the project's Monte Carlo kernel.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from usblkit import ocean, usbl
from usblkit._types import ArrayLike, FloatArray
from usblkit._validation import check_range
from usblkit.fisher import sea_nuisance_jacobian
from usblkit.montecarlo import sea as sea_mc
from usblkit.usbl import MeasurementNoise

__all__ = [
    "ILLUSTRATIVE_NOISE",
    "KINDS",
    "SOURCES",
    "STATUS",
    "ErrorBudget",
    "LinearityCheck",
    "MonteCarloCheck",
    "MonteCarloTooLarge",
    "error_budget",
]

#: Illustrative 1σ values of a survey-grade installation (not from the paper, which has only
#: the phase noise): AHRS heading 0.1°, roll/pitch 0.05°, misalignment residual after a
#: calibration 0.1° per axis, a profile 1 m/s off, and a 0.1 ms round-trip timing jitter.
#: Radians, m/s and s; the phase noise comes from the scenario.
ILLUSTRATIVE_NOISE = {
    "timing": 1e-4,
    "heading": float(np.radians(0.1)),
    "roll_pitch": float(np.radians(0.05)),
    "misalignment": float(np.radians(0.1)),
    "sound_speed": 1.0,
}

#: the error sources, in the order of the arrays of :class:`ErrorBudget`
SOURCES = (
    "phase noise",
    "timing noise",
    "heading",
    "roll/pitch",
    "misalignment residual",
    "sound-speed error",
    "refraction ignored",
)

#: what each source is: ``noise`` (redrawn every ping: averages down over N fixes), ``bias``
#: (the same for a whole mission: does not average down) or ``model`` (the deterministic error
#: of a straight-ray processor)
KINDS = {
    "phase noise": "noise",
    "timing noise": "noise",
    "heading": "noise",
    "roll/pitch": "noise",
    "misalignment residual": "bias",
    "sound-speed error": "bias",
    "refraction ignored": "model",
}

#: status of a grid point, by code (:attr:`ErrorBudget.status`)
STATUS = ("linear", "monte-carlo", "shadow", "out-of-cast")
_LINEAR, _MONTE_CARLO, _SHADOW, _OUT = range(4)

#: the whitened noise of one fix: its axes in the order of the draws of
#: :class:`usblkit.montecarlo.sea.SeaDraws` (phase x, y; timing; roll, pitch, heading;
#: misalignment roll, pitch, yaw; sound speed) and which of them each random source draws
_N_AXES = 10
_AXES = {
    "phase noise": (0, 1),
    "timing noise": (2,),
    "heading": (5,),
    "roll/pitch": (3, 4),
    "misalignment residual": (6, 7, 8),
    "sound-speed error": (9,),
}
_RANDOM = SOURCES[:-1]
_BLOCK = 4096  # fixes per call of the kernel (its ray tables are rays × layers)

Progress = Callable[[int, int], None]


@dataclass(frozen=True)
class LinearityCheck:
    """How each grid point is checked for the validity of the first-order budget.

    Attributes
    ----------
    tolerance : float
        Largest nonlinearity (the part of the error the linear term misses, relative to the
        linear σ; module docstring) for which the linear σ is used, in (0, 1]. Below the
        default 0.07 a Monte Carlo finds the RMS within about 1 % of the first order
        (docs/ocean.md).
    probe : float
        The fix must have a solution at ±probe σ along every axis and diagonal of the
        source's whitened noise [σ], in [1, 6].
    samples : int
        Monte Carlo draws per source at each point that fails the check, in [100, 10⁶].
    seed : int
        Seed of the Monte Carlo (:class:`numpy.random.SeedSequence`), >= 0.
    max_fixes : int, optional
        Refuse (:class:`MonteCarloTooLarge`) a Monte Carlo of more fixes, counted once the
        check has found where the first order fails (default: no limit).
    """

    tolerance: float = 0.07
    probe: float = 3.0
    samples: int = 500
    seed: int = 0
    max_fixes: int | None = None

    def __post_init__(self) -> None:
        check_range("check.tolerance", self.tolerance, lo=0.0, hi=1.0, lo_open=True)
        check_range("check.probe", self.probe, lo=1.0, hi=6.0, unit="σ")
        for name, lo, hi in (("samples", 100, 10**6), ("seed", 0, 2**63 - 1)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | np.integer) or not lo <= v <= hi:
                raise ValueError(f"check.{name} must be an integer in [{lo}, {hi}]; got {v!r}")
            object.__setattr__(self, name, int(v))
        object.__setattr__(self, "tolerance", float(self.tolerance))
        object.__setattr__(self, "probe", float(self.probe))
        m = self.max_fixes
        if m is not None and (isinstance(m, bool) or not isinstance(m, int | np.integer) or m < 0):
            raise ValueError(f"check.max_fixes must be None or an integer >= 0; got {m!r}")


class MonteCarloTooLarge(ValueError):
    """The Monte Carlo where the first order fails needs more fixes than ``max_fixes``."""

    def __init__(self, fixes: int, points: int, limit: int) -> None:
        self.fixes, self.points, self.limit = fixes, points, limit
        super().__init__(
            f"the Monte Carlo at the {points} grid points where the first order fails needs "
            f"{fixes:,} fixes, above the limit of {limit:,}: fewer samples or a smaller grid"
        )


@dataclass(frozen=True)
class MonteCarloCheck:
    """The Monte Carlo at the grid points where the linearisation fails (NaN elsewhere).

    Arrays have shape (n_sources, n_e, n_s): one row per random source (the order of
    :data:`SOURCES` without the last, deterministic, one) and a last row for all the sources
    drawn together (the total).

    Attributes
    ----------
    no_solution : ndarray
        Share of the fixes without a solution, in [0, 1].
    rms : ndarray
        3-D RMS error of the fixes with a solution [m] (about the truth: bias included).
    horizontal_rms : ndarray
        Horizontal RMS error (DRMS) of the same fixes [m].
    rms_std_error : ndarray
        Standard error of ``rms`` [m] (delta method on the mean squared error).
    samples : int
        Draws per source and point.
    seed : int
    """

    no_solution: FloatArray
    rms: FloatArray
    horizontal_rms: FloatArray
    rms_std_error: FloatArray
    samples: int
    seed: int

    def no_solution_std_error(self) -> FloatArray:
        """Binomial standard error of :attr:`no_solution`, sqrt(p (1 - p) / n)."""
        p = self.no_solution
        return np.sqrt(p * (1.0 - p) / self.samples)


@dataclass(frozen=True)
class ErrorBudget:
    """Position error of a one-AUV USBL fix per source on a (elevation, slant range) grid.

    Arrays indexed by source have shape (n_sources, n_e, n_s) in the order of
    :data:`SOURCES`; NaN at ``shadow`` and ``out-of-cast`` points.

    Attributes
    ----------
    slant_range : ndarray, shape (n_s,)
        S [m].
    elevation : ndarray, shape (n_e,)
        e [rad] below the horizontal.
    linear_sigma, linear_horizontal_sigma : ndarray
        First-order 1σ 3-D and horizontal error of each source [m] (0 for the deterministic
        bias).
    bias, horizontal_bias : ndarray
        Deterministic 3-D and horizontal position bias [m] (refraction ignored; 0 for the
        random sources).
    nonlinearity : ndarray
        What the first-order term misses relative to it (module docstring); 0 for a source
        that is off.
    linear : ndarray of bool
        Whether the first order holds for the source at the point (nonlinearity within the
        tolerance and a solution at every probe).
    monte_carlo : MonteCarloCheck
    status : ndarray of int, shape (n_e, n_s)
        Index into :data:`STATUS`.
    sources : tuple of str
        :data:`SOURCES`.
    profile_name : str
        The sound-speed profile.
    profile_depth : tuple of float
        (first, last) depth of the profile [m].
    array_depth : float
        [m].
    check : LinearityCheck
    """

    slant_range: FloatArray
    elevation: FloatArray
    linear_sigma: FloatArray
    linear_horizontal_sigma: FloatArray
    bias: FloatArray
    horizontal_bias: FloatArray
    nonlinearity: FloatArray
    linear: np.ndarray
    monte_carlo: MonteCarloCheck
    status: np.ndarray
    sources: tuple[str, ...]
    profile_name: str
    profile_depth: tuple[float, float]
    array_depth: float
    check: LinearityCheck

    # -- the values: first order where it holds, else the Monte Carlo ----------------------
    def _value(self, linear: FloatArray, mc: FloatArray) -> FloatArray:
        out = linear.copy()
        n = len(_RANDOM)
        use = ~self.linear[:n]
        out[:n][use] = mc[:n][use]
        return out

    @property
    def sigma(self) -> FloatArray:
        """1σ 3-D error of each source [m]: first order where it holds, else the Monte Carlo
        RMS of the fixes with a solution (0 for the deterministic bias)."""
        return self._value(self.linear_sigma, self.monte_carlo.rms)

    @property
    def horizontal_sigma(self) -> FloatArray:
        """Horizontal 1σ (DRMS) of each source [m], as :attr:`sigma`."""
        return self._value(self.linear_horizontal_sigma, self.monte_carlo.horizontal_rms)

    @property
    def kinds(self) -> tuple[str, ...]:
        """:data:`KINDS` of each source."""
        return tuple(KINDS[s] for s in self.sources)

    def _class_total(self, values: FloatArray, kind: str) -> FloatArray:
        rows = [k for k, s in enumerate(self.sources) if KINDS[s] == kind]
        return np.sqrt(np.sum(values[rows] ** 2, axis=0))

    @property
    def noise_sigma(self) -> FloatArray:
        """Root sum of squares of the noise sources' :attr:`sigma`, (n_e, n_s) [m]."""
        return self._class_total(self.sigma, "noise")

    @property
    def bias_sigma(self) -> FloatArray:
        """Root sum of squares of the bias sources' :attr:`sigma`, (n_e, n_s) [m]."""
        return self._class_total(self.sigma, "bias")

    @property
    def point_linear(self) -> np.ndarray:
        """Whether every source's first order holds, (n_e, n_s)."""
        return np.asarray(self.status == _LINEAR)

    def _total(self, linear: FloatArray, mc: FloatArray) -> FloatArray:
        rss = np.sqrt(np.sum(linear[: len(_RANDOM)] ** 2, axis=0))
        return np.where(self.status == _MONTE_CARLO, mc, rss)

    @property
    def total_sigma(self) -> FloatArray:
        """1σ 3-D error of the ray-traced fix with every random source, (n_e, n_s) [m]: the
        root sum of squares of the first-order terms (= sqrt(trace J⁻¹)) where they all
        hold, else the Monte Carlo with all sources drawn together."""
        return self._total(self.linear_sigma, self.monte_carlo.rms[-1])

    @property
    def drms(self) -> FloatArray:
        """Horizontal RMS error (DRMS) of the fix with every random source, (n_e, n_s) [m]."""
        return self._total(self.linear_horizontal_sigma, self.monte_carlo.horizontal_rms[-1])

    @property
    def twice_drms(self) -> FloatArray:
        """2DRMS [m] (the radius that holds 95-98 % of the fixes)."""
        return 2.0 * self.drms

    def averaged(self, n_fixes: ArrayLike) -> dict[str, FloatArray]:
        """Error of the mean of N independent fixes at each point (module docstring).

        sqrt(σ_noise²/N + σ_bias²), 3-D and horizontal, shape (..., n_e, n_s) for N of shape
        (...); NaN where the first order does not hold (the Monte Carlo's survivors are not
        independent Gaussian fixes) and where there is no fix.
        """
        N = check_range("n_fixes", n_fixes, lo=1.0)[..., None, None]
        ok = self.point_linear
        out = {}
        for key, lin in (("sigma_m", self.linear_sigma),
                         ("horizontal_sigma_m", self.linear_horizontal_sigma)):  # fmt: skip
            noise = self._class_total(lin, "noise")
            bias = self._class_total(lin, "bias")
            out[key] = np.where(ok, np.sqrt(noise**2 / N + bias**2), np.nan)
        return out

    @property
    def percent_sigma(self) -> FloatArray:
        """:attr:`sigma` as % of the slant range."""
        return 100.0 * self.sigma / self.slant_range

    @property
    def percent_bias(self) -> FloatArray:
        """:attr:`bias` as % of the slant range."""
        return 100.0 * self.bias / self.slant_range

    # -- tables -----------------------------------------------------------------------------
    def status_names(self) -> np.ndarray:
        """:attr:`status` as names of :data:`STATUS`, (n_e, n_s)."""
        return np.asarray(STATUS, dtype=object)[self.status]

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready arrays (NaN where there is no fix; the status says why)."""
        mc = self.monte_carlo
        sources = {}
        for k, name in enumerate(self.sources):
            entry: dict[str, Any] = {
                "kind": KINDS[name],
                "sigma_m": self.sigma[k].tolist(),
                "horizontal_sigma_m": self.horizontal_sigma[k].tolist(),
                "bias_m": self.bias[k].tolist(),
                "horizontal_bias_m": self.horizontal_bias[k].tolist(),
            }
            if name in _RANDOM:
                holds = self.linear[k].astype(object)
                holds[self.status >= _SHADOW] = None  # no fix: neither
                entry |= {
                    "linear_sigma_m": self.linear_sigma[k].tolist(),
                    "nonlinearity": self.nonlinearity[k].tolist(),
                    "linearisation_holds": holds.tolist(),
                    "monte_carlo_no_solution_share": mc.no_solution[k].tolist(),
                }
            sources[name] = entry
        return {
            "profile": self.profile_name,
            "profile_depth_m": list(self.profile_depth),
            "array_depth_m": self.array_depth,
            "slant_range_m": self.slant_range.tolist(),
            "elevation_deg": np.round(np.degrees(self.elevation), 9).tolist(),
            "status": self.status_names().tolist(),
            "status_legend": {
                "linear": "first-order values (every source's linearisation holds)",
                "monte-carlo": "a source's linearisation fails: its value and the total are "
                "Monte Carlo RMS errors of the fixes with a solution",
                "shadow": "no ray of the profile's arrival (first or direct) reaches the AUV: "
                "no fix",
                "out-of-cast": "the AUV is deeper than the profile's last depth: not modelled",
            },
            "check": {
                "tolerance": self.check.tolerance,
                "probe_sigma": self.check.probe,
                "monte_carlo_samples": self.check.samples,
                "seed": self.check.seed,
            },
            "sources": sources,
            "total_sigma_m": self.total_sigma.tolist(),
            "total_monte_carlo_no_solution_share": mc.no_solution[-1].tolist(),
            "drms_m": self.drms.tolist(),
            "twice_drms_m": self.twice_drms.tolist(),
            "noise_sigma_m": self.noise_sigma.tolist(),
            "bias_sigma_m": self.bias_sigma.tolist(),
        }

    def _nearest(self, slant_range: float, elevation: float) -> tuple[int, int]:
        i = int(np.argmin(np.abs(self.elevation - elevation)))
        j = int(np.argmin(np.abs(self.slant_range - slant_range)))
        return i, j

    def at(self, *, slant_range: float, elevation: float) -> dict[str, Any]:
        """Every number of the grid point nearest (S [m], e [rad]): per source and totals.

        Returns ``{"status", "slant_range_m", "elevation_deg", "sources": {name: {...}},
        "totals": {...}, "mean_of_n_fixes": {...}}`` with errors in m and % of S.
        """
        i, j = self._nearest(slant_range, elevation)
        S = float(self.slant_range[j])
        mc = self.monte_carlo

        def pct(v: float) -> float:
            return 100.0 * v / S

        sources: dict[str, dict[str, Any]] = {}
        for k, name in enumerate(self.sources):
            s, h = float(self.sigma[k, i, j]), float(self.horizontal_sigma[k, i, j])
            b, hb = float(self.bias[k, i, j]), float(self.horizontal_bias[k, i, j])
            row: dict[str, Any] = {
                "kind": KINDS[name],
                "sigma_m": s, "sigma_percent": pct(s), "horizontal_sigma_m": h,
                "bias_m": b, "bias_percent": pct(b), "horizontal_bias_m": hb,
            }  # fmt: skip
            if name in _RANDOM:
                row |= {
                    "linear_sigma_m": float(self.linear_sigma[k, i, j]),
                    "nonlinearity": float(self.nonlinearity[k, i, j]),
                    "value_from": "first order" if self.linear[k, i, j] else "Monte Carlo",
                    "monte_carlo_no_solution_share": float(mc.no_solution[k, i, j]),
                    "monte_carlo_rms_std_error_m": float(mc.rms_std_error[k, i, j]),
                }
            sources[name] = row
        total, drms = float(self.total_sigma[i, j]), float(self.drms[i, j])
        n = np.array([1.0, 10.0, 100.0, 1000.0])
        avg = self.averaged(n)
        return {
            "status": STATUS[int(self.status[i, j])],
            "slant_range_m": S,
            "elevation_deg": round(math.degrees(float(self.elevation[i])), 9),
            "sources": sources,
            "totals": {
                "noise_sigma_m": float(self.noise_sigma[i, j]),
                "bias_sigma_m": float(self.bias_sigma[i, j]),
                "sigma_m": total,
                "sigma_percent": pct(total),
                "drms_m": drms,
                "twice_drms_m": 2.0 * drms,
                "drms_percent": pct(drms),
                "monte_carlo_no_solution_share": float(mc.no_solution[-1, i, j]),
            },
            "mean_of_n_fixes": {
                "n_fixes": n.tolist(),
                "sigma_m": avg["sigma_m"][:, i, j].tolist(),
                "horizontal_sigma_m": avg["horizontal_sigma_m"][:, i, j].tolist(),
                "bias_floor_m": float(self.bias_sigma[i, j])
                if self.status[i, j] == 0
                else math.nan,
            },
        }

    def rows(self) -> list[dict[str, Any]]:
        """Long-format table: one row per (source or total, elevation, slant range)."""
        out: list[dict[str, Any]] = []
        nan = np.full(self.status.shape, np.nan)
        mc = self.monte_carlo
        status = self.status_names()
        E, S = np.meshgrid(np.round(np.degrees(self.elevation), 9), self.slant_range, indexing="ij")
        blocks: list[tuple[str, str, tuple[FloatArray, ...]]] = []
        for k, name in enumerate(self.sources):
            random = name in _RANDOM
            blocks.append((name, KINDS[name], (
                self.sigma[k], self.horizontal_sigma[k], self.bias[k],
                self.linear_sigma[k] if random else nan,
                self.nonlinearity[k] if random else nan,
                mc.no_solution[k] if random else nan,
            )))  # fmt: skip
        for name, kind, total in (("noise total", "noise", self.noise_sigma),
                                  ("bias total", "bias", self.bias_sigma)):  # fmt: skip
            blocks.append((name, kind, (total, nan, nan, nan, nan, nan)))
        zero = np.zeros(self.status.shape)
        everything = (self.total_sigma, self.drms, zero, nan, nan, mc.no_solution[-1])
        blocks.append(("total (ray-traced fix)", "total", everything))
        for name, kind, (sig, hor, bia, lin, nonlin, fail) in blocks:
            for (i, j), s in np.ndenumerate(sig):
                out.append(
                    {
                        "source": name,
                        "kind": kind,
                        "elevation_deg": float(E[i, j]),
                        "slant_range_m": float(S[i, j]),
                        "status": str(status[i, j]),
                        "sigma_m": float(s),
                        "horizontal_sigma_m": float(hor[i, j]),
                        "bias_m": float(bia[i, j]),
                        "sigma_percent_of_slant_range": float(100.0 * s / S[i, j]),
                        "bias_percent_of_slant_range": float(100.0 * bia[i, j] / S[i, j]),
                        "linear_sigma_m": float(lin[i, j]),
                        "nonlinearity": float(nonlin[i, j]),
                        "monte_carlo_no_solution_share": float(fail[i, j]),
                    }
                )
        return out


# ------------------------------------------------------------------------------------------
# the pipeline: geometry -> first order -> check -> Monte Carlo where it fails -> budget
# ------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class _Geometry:
    """The grid's AUVs, which of them have a fix, and the nominal conditions."""

    antenna: FloatArray  #: (3,) GNSS antenna [m]
    auv: FloatArray  #: (n_e, n_s, 1, 3) [m] (a placeholder where there is no fix)
    status: np.ndarray  #: (n_e, n_s) codes of STATUS (linear for every point with a fix)
    attitude: usbl.Attitude
    installation: usbl.Installation
    profile: ocean.SoundSpeedProfile
    array: usbl.UsblArray

    @property
    def fixed(self) -> np.ndarray:
        """Points with a fix, (n_e, n_s)."""
        return np.asarray(self.status < _SHADOW)

    def kernel_inputs(self, noise: MeasurementNoise, where: np.ndarray) -> sea_mc.SeaInputs:
        """The Monte Carlo kernel's inputs for the points ``where`` (flattened)."""
        auv = self.auv[where]
        return sea_mc.SeaInputs(
            antenna=np.broadcast_to(self.antenna, (auv.shape[0], 3)),
            auv=auv, attitude=self.attitude, installation=self.installation, noise=noise,
            profile=self.profile, array=self.array, straight=False,
        )  # fmt: skip


def _geometry(S: FloatArray, e: FloatArray, za: float, kw: dict[str, Any]) -> _Geometry:
    """AUV positions, the shadow and out-of-cast points, the antenna above the array."""
    profile: ocean.SoundSpeedProfile = kw["profile"]
    Eg, Sg = np.meshgrid(e, S, indexing="ij")
    p = Sg * np.cos(Eg)
    z = za + Sg * np.sin(Eg)
    outside = z > profile.depth[-1]
    if np.all(outside):
        raise ValueError(
            f"the sound-speed profile {profile.name or '(unnamed)'} covers "
            f"{profile.depth[0]:g}-{profile.depth[-1]:g} m, but every AUV of the grid is deeper "
            f"({float(z.min()):.6g} m at the shortest slant range and lowest elevation, up to "
            f"{float(z.max()):.6g} m): give a profile that reaches {float(z.max()):.6g} m or "
            "shorter slant ranges"
        )
    zz = np.where(outside, za + 1.0, z)
    # shadow: no ray of the profile's arrival (``"first"``: no eigenray of any family)
    ray = ocean.arrival(profile, source_depth=za, receiver_depth=zz, horizontal_distance=p)
    shadow = ~outside & (ray.status != ocean.RayStatus.OK)
    status = np.where(outside, _OUT, np.where(shadow, _SHADOW, _LINEAR)).astype(np.int8)
    none = status >= _SHADOW
    auv = np.stack([np.where(none, 1.0, p), np.zeros_like(p), np.where(none, za + 1.0, z)], -1)
    # the antenna above the array so that the array (with the lever arm) is at z_a, x = y = 0
    pose0 = usbl.array_pose(np.zeros(3), attitude=kw["attitude"],
                            installation=kw["installation"])  # fmt: skip
    return _Geometry(
        antenna=-pose0.position + np.array([0.0, 0.0, za]), auv=auv[..., None, :],
        status=status, **kw,
    )  # fmt: skip


@dataclass(frozen=True)
class _FirstOrder:
    """Linear error per unit whitened draw of each random source, (n_e, n_s, 3, n_axes)."""

    slopes: dict[str, FloatArray]

    def sigma(self, horizontal: bool) -> FloatArray:
        rows = slice(0, 2) if horizontal else slice(0, 3)
        return np.stack(
            [np.sqrt(np.sum(self.slopes[s][..., rows, :] ** 2, axis=(-2, -1))) for s in _RANDOM]
        )


def _first_order(g: _Geometry, noise: MeasurementNoise) -> _FirstOrder:
    """D_s = H⁻¹ G_s L_s at every point (exact Jacobians of :func:`usblkit.usbl.sea_jacobian`)."""
    jac = usbl.sea_jacobian(
        g.antenna, g.auv, array=g.array, profile=g.profile, attitude=g.attitude,
        installation=g.installation,
    )  # fmt: skip
    Hi = np.linalg.inv(jac.auv_position[..., 0, :, :])  # (n_e, n_s, 3, 3)
    G = sea_nuisance_jacobian(jac)[..., 0, :, :]  # (n_e, n_s, 3, 7)
    eye = np.eye(3)
    columns = {  # source -> (measurement-space perturbation columns, their sigmas)
        "phase noise": (eye[:, :2], [noise.phase] * 2),
        "timing noise": (eye[:, 2:], [0.5 * noise.timing]),
        "heading": (G[..., 2:3], [noise.heading]),
        "roll/pitch": (G[..., 0:2], [noise.roll_pitch] * 2),
        "misalignment residual": (G[..., 3:6], [noise.misalignment] * 3),
        "sound-speed error": (G[..., 6:7], [noise.sound_speed]),
    }
    return _FirstOrder({s: Hi @ (cols * np.asarray(sig)) for s, (cols, sig) in columns.items()})


def _fix_errors(inputs: sea_mc.SeaInputs, w: FloatArray) -> FloatArray:
    """Errors fix - truth (k, s, 3) [m] for whitened draws w (k, s, 10) (NaN: no fix).

    A block whose truth a drawn error puts in a shadow (the kernel raises) is split until
    the sample without a direct ray is found; it counts as a fix without a solution.
    """
    draws = sea_mc.SeaDraws(
        phase=np.moveaxis(w[..., 0:2], -1, 0)[:, None],
        range=w[None, ..., 2],
        attitude=np.moveaxis(w[..., 3:6], -1, 0),
        misalignment=np.moveaxis(w[..., 6:9], -1, 0),
        sound_speed=w[..., 9],
    )
    try:
        return np.moveaxis(sea_mc.errors(inputs, draws, 0)[:, 0], 0, -1)
    except ValueError:
        k, s = w.shape[:2]
        if k == 1 and s == 1:
            return np.full((1, 1, 3), np.nan)
        if k > 1:
            h = k // 2
            parts = [(_points(inputs, slice(0, h)), w[:h]), (_points(inputs, slice(h, k)), w[h:])]
            return np.concatenate([_fix_errors(i, x) for i, x in parts], axis=0)
        h = s // 2
        return np.concatenate([_fix_errors(inputs, w[:, :h]), _fix_errors(inputs, w[:, h:])], 1)


def _points(inputs: sea_mc.SeaInputs, sl: slice) -> sea_mc.SeaInputs:
    return replace(inputs, antenna=inputs.antenna[sl], auv=inputs.auv[sl])


def _evaluate(inputs: sea_mc.SeaInputs, w: FloatArray, tick: Callable[[int], None]) -> FloatArray:
    """:func:`_fix_errors` in blocks of about :data:`_BLOCK` fixes, (k, s, 3)."""
    k, s = w.shape[:2]
    per = max(1, _BLOCK // s)  # points per block
    step = s if per > 1 or s <= _BLOCK else _BLOCK  # samples per block
    out = np.empty((k, s, 3))
    for p0 in range(0, k, per):  # blocks of points (and of samples), not single points
        sub = _points(inputs, slice(p0, p0 + per))
        for s0 in range(0, s, step):
            out[p0 : p0 + per, s0 : s0 + step] = _fix_errors(sub, w[p0 : p0 + per, s0 : s0 + step])
            tick(out[p0 : p0 + per, s0 : s0 + step, 0].size)
    return out


def _probes(axes: tuple[int, ...], probe: float) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Sigma points of a source in the 10 whitened axes: at 1σ, ±e_i (rows +, - per axis) and
    ±(e_i + e_j) per pair (the Hessian); at ±``probe`` σ, every axis and diagonal."""
    E = np.eye(_N_AXES)[list(axes)]
    single = np.concatenate([[e, -e] for e in E])
    pairs = [(E[i], E[j]) for i in range(len(E)) for j in range(i + 1, len(E))]
    both = np.array([s * (a + b) for a, b in pairs for s in (1.0, -1.0)]).reshape(-1, _N_AXES)
    across = np.array([s * (a - b) for a, b in pairs for s in (1.0, -1.0)]).reshape(-1, _N_AXES)
    far = probe * np.concatenate([single, both / math.sqrt(2.0), across / math.sqrt(2.0)])
    return single, both, far


@dataclass(frozen=True)
class _Check:
    nonlinearity: FloatArray  #: (n_random, n_e, n_s)
    linear: np.ndarray  #: (n_random, n_e, n_s) bool


def _second_order(
    g: _Geometry, noise: MeasurementNoise, first: _FirstOrder, check: LinearityCheck, tick: Any
) -> _Check:
    """The nonlinearity of every source and the probes (module docstring), vectorized."""
    on = [s for s, v in zip(_RANDOM, _sigmas(noise), strict=True) if v > 0.0]
    sets = {s: _probes(_AXES[s], check.probe) for s in on}
    W = np.concatenate([np.zeros((1, _N_AXES)), *(np.concatenate(sets[s]) for s in on)])
    fixed = g.fixed
    inputs = g.kernel_inputs(noise, fixed)
    k = inputs.auv.shape[0]
    f = _evaluate(inputs, np.broadcast_to(W, (k, *W.shape)), tick)  # (k, n_probe, 3)
    lin_sigma = first.sigma(horizontal=False)[:, fixed]  # (n_random, k)
    nonlin = np.zeros((len(_RANDOM), k))
    ok = np.ones((len(_RANDOM), k), dtype=bool)
    f0, row = f[:, 0], 1
    for s in on:  # the six sources: their axes differ in number
        single, pair, far = sets[s]
        n = len(_AXES[s])
        fs = f[:, row : row + len(single)].reshape(k, n, 2, 3)
        fp = f[:, row + len(single) : row + len(single) + len(pair)].reshape(
            k, len(pair) // 2, 2, 3
        )
        ff = f[:, row + len(single) + len(pair) : row + len(single) + len(pair) + len(far)]
        row += len(single) + len(pair) + len(far)
        A = np.empty((k, 3, n, n))  # f(±u) summed, less 2 f0: uᵀ A u (central, O(h⁴))
        diag = np.swapaxes(fs[:, :, 0] + fs[:, :, 1] - 2.0 * f0[:, None], 1, 2)  # (k, 3, n)
        A[:, :, range(n), range(n)] = diag
        iu = [(i, j) for i in range(n) for j in range(i + 1, n)]
        for q, (i, j) in enumerate(iu):  # at most 3 pairs
            cross = 0.5 * (fp[:, q, 0] + fp[:, q, 1] - 2.0 * f0 - diag[..., i] - diag[..., j])
            A[:, :, i, j] = A[:, :, j, i] = cross
        tr = np.trace(A, axis1=-2, axis2=-1)  # (k, 3)
        second = 0.25 * np.sum(tr**2 + 2.0 * np.sum(A * A, axis=(-2, -1)), axis=-1)
        secant = np.swapaxes(0.5 * (fs[:, :, 0] - fs[:, :, 1]), 1, 2)  # (k, 3, n)
        third = np.sum((secant - first.slopes[s][fixed]) ** 2, axis=(-2, -1))
        r = _RANDOM.index(s)
        with np.errstate(invalid="ignore", divide="ignore"):
            nonlin[r] = np.sqrt(second + third) / lin_sigma[r]
        ok[r] = (nonlin[r] <= check.tolerance) & np.all(np.isfinite(ff), axis=(-2, -1))
    return _Check(_scatter(nonlin, fixed), _scatter(ok, fixed, fill=True))


def _scatter(values: np.ndarray, where: np.ndarray, fill: Any = np.nan) -> np.ndarray:
    out = np.full((values.shape[0], *where.shape), fill, dtype=values.dtype)
    out[:, where] = values
    return out


def _monte_carlo(
    g: _Geometry, noise: MeasurementNoise, linear: np.ndarray, check: LinearityCheck, tick: Any
) -> MonteCarloCheck:
    """The Monte Carlo of each source that fails the check, and of all together, there.

    Common random numbers: one standard normal draw (k, n, 10) for the points where any
    source fails; a source's run uses its axes of the same draws at its points, the total all
    of them, so the sources and the total are compared on the same noise.
    """
    shape = (len(_RANDOM) + 1, *g.status.shape)
    stats = {name: np.full(shape, np.nan) for name in ("fail", "rms", "hrms", "se")}
    any_fails = (~np.all(linear, axis=0)) & g.fixed
    if not np.any(any_fails):
        return MonteCarloCheck(stats["fail"], stats["rms"], stats["hrms"], stats["se"],
                               samples=check.samples, seed=check.seed)  # fmt: skip
    n = check.samples
    W = np.random.default_rng(check.seed).standard_normal((int(any_fails.sum()), n, _N_AXES))
    runs = [(r, (~linear[r]) & g.fixed, _AXES[s]) for r, s in enumerate(_RANDOM)]
    runs.append((len(_RANDOM), any_fails, tuple(range(_N_AXES))))
    for r, where, axes in runs:  # 7 runs, each vectorized over its points and draws
        if not np.any(where):
            continue
        rows = where[any_fails]  # the run's points among those drawn
        w = np.zeros((int(rows.sum()), n, _N_AXES))
        w[..., list(axes)] = W[rows][..., list(axes)]
        err = _evaluate(g.kernel_inputs(noise, where), w, tick)
        ok = np.all(np.isfinite(err), axis=-1)
        n_ok = ok.sum(axis=1)
        q3 = np.where(ok, np.sum(np.where(ok[..., None], err, 0.0) ** 2, axis=-1), 0.0)
        qh = np.where(ok, np.sum(np.where(ok[..., None], err[..., :2], 0.0) ** 2, axis=-1), 0.0)
        with np.errstate(invalid="ignore", divide="ignore"):
            m3, mh = q3.sum(1) / n_ok, qh.sum(1) / n_ok
            var = (np.sum(q3**2, axis=1) / n_ok - m3**2) / n_ok
            stats["fail"][r][where] = 1.0 - n_ok / n
            stats["rms"][r][where] = np.sqrt(m3)
            stats["hrms"][r][where] = np.sqrt(mh)
            stats["se"][r][where] = np.sqrt(np.maximum(var, 0.0)) / (2.0 * np.sqrt(m3))
    return MonteCarloCheck(
        no_solution=stats["fail"], rms=stats["rms"], horizontal_rms=stats["hrms"],
        rms_std_error=stats["se"], samples=check.samples, seed=check.seed,
    )  # fmt: skip


def _refraction_bias(g: _Geometry) -> FloatArray:
    """Straight-ray fix - truth (n_e, n_s, 3) [m] from the noise-free measurements (exact)."""
    kw: dict[str, Any] = {"array": g.array, "profile": g.profile, "attitude": g.attitude,
                          "installation": g.installation}  # fmt: skip
    m = usbl.sea_measurements(g.antenna, g.auv, **kw)
    fix = usbl.position_from_phases_and_time_at_sea(
        m.phase_differences, m.travel_time, antenna_xyz=g.antenna, straight_rays=True, **kw
    )
    return (fix - g.auv)[..., 0, :]


def error_budget(
    *,
    slant_range: ArrayLike,
    elevation: ArrayLike,
    profile: ocean.SoundSpeedProfile,
    noise: MeasurementNoise,
    array: usbl.UsblArray,
    array_depth: float = 0.0,
    attitude: usbl.Attitude | None = None,
    installation: usbl.Installation | None = None,
    check: LinearityCheck | None = None,
    progress: Progress | None = None,
) -> ErrorBudget:
    """Error budget of the one-AUV USBL fix (see the module docstring for the model).

    Parameters
    ----------
    slant_range : array_like, shape (n_s,)
        S [m], > 0.
    elevation : array_like, shape (n_e,)
        e [rad], in (0, pi/2].
    profile : usblkit.ocean.SoundSpeedProfile
        The water (truth, and the ray-traced processor's model).
    noise : usblkit.usbl.MeasurementNoise
        1σ of each random source (a 0 source is 0).
    array : usblkit.usbl.UsblArray
        f [Hz], d [m] (K from c at the array's depth in ``profile``).
    array_depth : float
        z_a [m] of the array (inside the profile); the AUV is at z_a + S sin e.
    attitude : usblkit.usbl.Attitude, optional
        Nominal attitude (roll, pitch, heading) [rad], scalars; default level, heading 0.
    installation : usblkit.usbl.Installation, optional
        Nominal misalignment (the residual is ``noise.misalignment``) and lever arm.
    check : LinearityCheck, optional
        The check of the first order and its Monte Carlo (default :class:`LinearityCheck`).
    progress : callable, optional
        ``progress(done, total)`` in fixes evaluated (the check and the Monte Carlo).

    Returns
    -------
    ErrorBudget

    Raises
    ------
    ValueError
        A bad argument, or a grid with every AUV deeper than the profile (naming the
        profile's depths and the depths the grid needs).
    MonteCarloTooLarge
        The Monte Carlo would need more than ``check.max_fixes`` fixes (raised after the
        check, before any draw).
    """
    S = check_range("slant_range", slant_range, lo=0.0, lo_open=True, unit="m").reshape(-1)
    e = check_range("elevation", elevation, lo=0.0, hi=np.pi / 2, lo_open=True, unit="rad")
    e = e.reshape(-1)
    za = float(profile.check_depth("array_depth", array_depth))
    chk = check or LinearityCheck()
    kw = {"attitude": attitude or usbl.Attitude(),
          "installation": installation or usbl.Installation(),
          "profile": profile, "array": array}  # fmt: skip
    g = _geometry(S, e, za, kw)
    first = _first_order(g, noise)
    counter = _Counter(progress, g, noise, chk)
    sec = _second_order(g, noise, first, chk, counter.tick)
    counter.monte_carlo(sec.linear, chk.max_fixes)
    mc = _monte_carlo(g, noise, sec.linear, chk, counter.tick)
    none = ~g.fixed
    status = np.where(g.fixed & ~np.all(sec.linear, axis=0), _MONTE_CARLO, g.status)
    n_src = len(SOURCES)
    lin = np.zeros((n_src, *g.status.shape))
    lin_h = np.zeros_like(lin)
    lin[:-1], lin_h[:-1] = first.sigma(horizontal=False), first.sigma(horizontal=True)
    bias, bias_h = np.zeros_like(lin), np.zeros_like(lin)
    refr = _refraction_bias(g)
    bias[-1], bias_h[-1] = np.linalg.norm(refr, axis=-1), np.hypot(refr[..., 0], refr[..., 1])
    nonlin = np.zeros_like(lin)
    nonlin[:-1] = sec.nonlinearity
    linear = np.ones(lin.shape, dtype=bool)
    linear[:-1] = sec.linear
    for a in (lin, lin_h, bias, bias_h, nonlin):
        a[:, none] = np.nan
    return ErrorBudget(
        slant_range=S, elevation=e, linear_sigma=lin, linear_horizontal_sigma=lin_h,
        bias=bias, horizontal_bias=bias_h, nonlinearity=nonlin, linear=linear,
        monte_carlo=mc, status=status.astype(np.int8), sources=SOURCES,
        profile_name=profile.name,
        profile_depth=(float(profile.depth[0]), float(profile.depth[-1])), array_depth=za,
        check=chk,
    )  # fmt: skip


class _Counter:
    """Progress in fixes: the check's count is known at once, the Monte Carlo's after it."""

    def __init__(
        self,
        progress: Progress | None,
        g: _Geometry,
        noise: MeasurementNoise,
        check: LinearityCheck,
    ) -> None:
        self.progress = progress
        n_probe = 1 + sum(
            len(np.concatenate(_probes(_AXES[s], check.probe)))
            for s, v in zip(_RANDOM, _sigmas(noise), strict=True)
            if v > 0.0
        )
        self.samples = check.samples
        self.done = 0
        self.total = int(np.count_nonzero(g.fixed)) * n_probe

    def monte_carlo(self, linear: np.ndarray, limit: int | None) -> None:
        """Count the Monte Carlo's fixes; refuse more than ``limit``."""
        points = int(np.count_nonzero(~np.all(linear, axis=0)))
        fixes = (int(np.count_nonzero(~linear)) + points) * self.samples
        if limit is not None and fixes > limit:
            raise MonteCarloTooLarge(fixes, points, limit)
        self.total = self.done + fixes

    def tick(self, n: int) -> None:
        self.done += n
        if self.progress is not None:
            self.progress(self.done, self.total)


def _sigmas(noise: MeasurementNoise) -> tuple[float, ...]:
    """σ of each random source in :data:`SOURCES` order."""
    return (noise.phase, noise.timing, noise.heading, noise.roll_pitch, noise.misalignment,
            noise.sound_speed)  # fmt: skip
