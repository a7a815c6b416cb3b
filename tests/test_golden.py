"""Golden outputs: what the package computed before the restructuring, compared portably.

Each test recomputes an output and compares it with the file captured by
``tests/golden/capture.py`` before the code moved. The values are kept; what is compared is what
is reproducible on every machine that installs the project (another CPU's SIMD paths, another
OpenBLAS core, another libm or library build):

* discrete outputs (orders, directions, Dubins words, counts, flags, strings): exactly;
* floats of closed forms: to a relative tolerance of a few ulps (:data:`CLOSED`);
* seeded Monte Carlo numbers (same RNG stream): :data:`MONTE_CARLO`; roots found by ``brentq``:
  :func:`brentq_tolerance`; printed simulation CSVs: :data:`PRINTED_9`;
* an optimiser's result (``plan_route``) by its objective value (the route length,
  :data:`ROUTE_LENGTH`) and by optimality: the constraints hold and no neighbouring contact
  angle gives a shorter route (:func:`_assert_locally_optimal`), not by the bits of a flat
  argmin (the capture machine's contact angles of random instance 2 differ from this
  machine's by 9.6e-7 rad with the same length to the last bit).

Every float of a golden file needs a rule here (an unknown key fails, naming it), so a new key
gets a tolerance with its reason. A later change may add keys to results.json; every captured
key must still be there. Regenerate the files only for an intended, explained change of numbers.
On failure the message shows the capture environment (``tests/golden/ENVIRONMENT.json``) next
to this one.
"""

from __future__ import annotations

import csv
import importlib.util
import io
import json
import math
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from usblkit import planning
from usblkit.planning.geometry import contact_poses, leg_lengths
from usblkit.planning.route import verify_route

GOLDEN = Path(__file__).resolve().parent / "golden"

_spec = importlib.util.spec_from_file_location("golden_capture", GOLDEN / "capture.py")
assert _spec is not None
assert _spec.loader is not None
capture = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(capture)

EPS = float(np.finfo(float).eps)  # 2.22e-16: one ulp of 1.0


@dataclass(frozen=True)
class Tol:
    """``|actual - expected| <= atol + rtol * max(|expected|, floor)``."""

    rtol: float
    atol: float = 0.0
    floor: float = 0.0  #: magnitude below which rtol applies to ``floor`` (cancellations, logs)

    def bound(self, expected: float) -> float:
        return self.atol + self.rtol * max(abs(expected), self.floor)

    def ok(self, expected: float, actual: float) -> bool:
        if math.isnan(expected) or math.isinf(expected):
            return expected == actual or (math.isnan(expected) and math.isnan(actual))
        return abs(actual - expected) <= self.bound(expected)


# --------------------------------------------------------------------------------------------
# Tolerances, each with its reason
#
# CLOSED: a closed form evaluated here is at most ~100 correctly rounded operations (½ ulp
# each), NumPy's pairwise sums over ≤ 4 AUVs (≤ 2 roundings deep) and ≤ ~10 libm calls
# (sin, cos, sqrt, exp, log10, arctan2: glibc ≤ 1 ulp, NumPy's AVX-512 SVML paths ≤ 4 ulp).
# Errors of independent roundings add mostly in quadrature, so a few ulps are expected; a
# worst-case linear sum of the libm terms alone is 10 × 4 = 40 half-ulps ≈ 20 ulp: 32 ulp
# leaves a margin of 1.6 on that worst case. Measured: the capture machine and this one differ
# by 1 ulp (formations/m1/lg_det_J), nowhere else in the closed forms. ``floor=1``: a log
# (lg det J, dB) has an absolute error of (relative error of its argument) / ln 10, so near 0
# the tolerance is that of |value| = 1.
CLOSED = Tol(rtol=32 * EPS, floor=1.0)
# A difference / range of closed forms (max |lg det a - lg det b|, ptp over θ) of operands up to
# |lg det| ≈ 6: the absolute error is that of the operands, 32 ulp of 8 (the next power of 2).
CLOSED_DIFFERENCE = Tol(rtol=0.0, atol=32 * EPS * 8.0)
# The spread F = |Σ_k exp(2 i φ_k)|² of m ≤ 4 unit phasors: terms of magnitude up to m² = 16
# cancel (F = 0 for symmetric formations), so the absolute error is 32 ulp of 16.
SPREAD = Tol(rtol=32 * EPS, atol=32 * EPS * 16.0)
# MONTE_CARLO (seeded, same RNG stream, so the same draws): each sample's error is the fixed
# point of a contracting Gauss-Newton iteration; rounding is not accumulated over iterations but
# re-made in the last ones, ~60 operations per step, amplified by the condition of the 2×2
# information matrix (≤ (S/z)² ≈ 10 for the quick run's geometries): ≲ 10 × 60 × ½ ulp ≈ 7e-14
# per sample. Means of 200 samples (pairwise, ≤ 8 roundings deep), a square root and a ratio
# add a few ulps. 1e-12 (4500 ulp) is 15 × that budget. It assumes no sample changes its
# number of iterations: the stop test |step|² ≤ tol² flips only if |step|² lies within a few
# ulps of tol², probability ~1e-13 per test, ~1e-8 over the ~10⁵ tests of a run. The normal
# draws use NumPy's own ziggurat (libm log/exp only in the rare tails, ≤ 1 ulp). Measured: the
# capture machine and this one differ by 1 ulp (montecarlo/m4/ratio_std_error).
MONTE_CARLO = Tol(rtol=1e-12)
# Counts of failed samples are exact (a flip would show as a different count).


def brentq_tolerance(xtol: float, rtol: float) -> Tol:
    """Two ``brentq`` roots of the same function on two machines.

    SciPy's contract: the returned x0 satisfies ``isclose(x, x0, atol=xtol, rtol=rtol)`` for
    the exact root x, so two runs differ by at most twice that; the function's own rounding
    moves the exact root by ~eps |f| / |f'|, negligible against xtol here.
    """
    return Tol(rtol=2.0 * rtol, atol=2.0 * xtol)


# usblkit.formation's r_m roots: brentq(..., xtol=1e-12 * z, rtol=1e-14) at the depth z = 800 m
# of the quick run (formations/depth_m of the golden).
R_M_ROOT = brentq_tolerance(xtol=1e-12 * 800.0, rtol=1e-14)

# PRINTED_9: the simulate CSVs print floats with 9 significant digits (``f"{v:.9g}"``). Two
# values a few ulps apart print the same digits unless they straddle a rounding boundary; then
# they differ by one unit of the 9th digit, ≤ 1e-8 of the value (leading digit 1). The values
# themselves (a 10-minute mission: Kalman filter updates, which contract errors, and a USV path
# steered by them) agree to ~1e-13 relative between machines (the budget of MONTE_CARLO),
# invisible at 9 digits. A near-zero value printed (cov_xy, a drift) is the residue of terms of
# its column's size: its absolute tolerance is 1e-12 of the column's largest |value|.
PRINTED_9 = Tol(rtol=1e-8)
PRINTED_9_COLUMN_ATOL = 1e-12

# ROUTE_LENGTH: the route length is a sum of 3 (k + 1) ≤ 18 Dubins segment lengths, each ~30
# operations and ≤ 5 libm calls (atan2, acos, sqrt, mod 2π): ≲ 18 × 35 ½-ulps ≈ 300 ulp of the
# length in the worst case. The argmin of the refinement is flat (its spread between machines,
# ~1e-6 rad, changes the length by ½ L'' Δθ² ≲ ½ × 20 m/rad² × 1e-12 rad² = 1e-11 m ≈ 4e-14
# of a 240 m route, 200 ulp). 1e-12 (4500 ulp) covers both with a margin of 9. Measured: the
# capture machine and this one (and its emulated older-CPU path) give the same length to the
# last bit, although the contact angles of random instance 2 differ by 9.6e-7 rad.
ROUTE_LENGTH = Tol(rtol=1e-12)
# A neighbour (one contact angle moved by ±δ) must not be shorter beyond the same tolerance:
# the re-evaluated length carries the same rounding, and a returned angle ε ≈ 1e-6 rad off a
# flat minimum lets a neighbour at δ ≈ ε be shorter by ≲ L'' ε δ ≈ 2e-11 m, within it.
NEIGHBOUR_STEPS = (1e-3, 1e-5, 1e-7)  # [rad]
# The contact angles themselves are not compared: where r_k = r_s (circle 0 of the paper's
# example, and every circle with r̂_k < r_s = 4 m in the random instances) the route runs along
# the circle, and every contact on that shared arc gives the same route, so the argmin is a
# whole interval and where the refinement stops in it depends on rounding.
# ARGMIN_RESOLUTION (touch mode, the paper's example): where the minimum is not degenerate,
# rounding of the objective (ROUTE_LENGTH: δL ≲ 1e-12 L) hides a move of the argmin by
# Δθ ≲ sqrt(2 δL / L''); with L = 66.5 m and the flattest non-degenerate contact's
# L'' = 0.88 m/rad² (contact 1, measured by central differences) that is 1.2e-5 rad. The curve,
# and with it the depth by which the route enters a circle, moves by at most (r_k + r_s) Δθ.
ARGMIN_RESOLUTION = 2e-5  # [rad]


# --------------------------------------------------------------------------------------------
# Environment on failure


def _environment_note(*names: str) -> str:
    """The capture environment of ``names``, the verified machines and this one (JSON lines)."""
    rec = capture.read_environment()
    lines = ["", "capture environment (tests/golden/ENVIRONMENT.json):"]
    lines += [f"  {n}: {json.dumps(rec.get('captured', {}).get(n), sort_keys=True)}" for n in names]
    verified = rec.get("verified", {})
    lines += [f"  verified {k}: {json.dumps(v, sort_keys=True)}" for k, v in verified.items()]
    lines += ["this machine:", f"  {json.dumps(capture.environment(), sort_keys=True)}"]
    return "\n".join(lines)


def _check(problems: list[str], *names: str) -> None:
    if problems:
        pytest.fail("\n".join(problems[:40]) + _environment_note(*names), pytrace=False)


# --------------------------------------------------------------------------------------------
# Nested results (results.json)

_INDEX = re.compile(r"/\d+(?=/|$)")


def _compare_tree(
    expected: Any, actual: Any, rule: Callable[[str], Tol | None], path: str = ""
) -> list[str]:
    """Paths where ``actual`` is not ``expected`` under ``rule`` (extra keys allowed)."""
    if isinstance(expected, dict):
        if not isinstance(actual, dict):
            return [f"{path}: expected a mapping, got {actual!r}"]
        out: list[str] = []
        for k, v in expected.items():
            if k not in actual:
                out.append(f"{path}/{k}: missing")
            else:
                out.extend(_compare_tree(v, actual[k], rule, f"{path}/{k}"))
        return out
    if isinstance(expected, list):
        if not isinstance(actual, list) or len(actual) != len(expected):
            return [f"{path}: expected {len(expected)} items, got {actual!r}"]
        out = []
        for i, (e, a) in enumerate(zip(expected, actual, strict=True)):
            out.extend(_compare_tree(e, a, rule, f"{path}/{i}"))
        return out
    if isinstance(expected, float):
        tol = rule(_INDEX.sub("", path))
        if tol is None:
            return [f"{path}: no comparison rule for this float (add one to test_golden.py)"]
        if type(actual) is not float or not tol.ok(expected, actual):
            return [f"{path}: {expected!r} != {actual!r} (allowed ± {tol.bound(expected):.3g})"]
        return []
    if type(expected) is not type(actual) or expected != actual:  # ints, bools, str, None
        return [f"{path}: {expected!r} != {actual!r} (compared exactly)"]
    return []


#: results.json: the rule of each float key (path without list indices), first match wins.
RESULTS_RULES: tuple[tuple[str, Tol], ...] = (
    (r"/fig5/max_abs_diff_(a_b|c_d)", CLOSED_DIFFERENCE),
    (r"/fig[89]/lg_det_range_over_theta_at_p(3000|_eq_z)", CLOSED_DIFFERENCE),
    (r"/fig[589]/spread_F(_min|_max)?", SPREAD),
    (r"/formations/(m\d_spread_at_90_deg|m\d/spread_F)", SPREAD),
    (r"/fig5/lg_det_at_p\w+", CLOSED),
    (r"/fig8/best_theta_deg_at_p3000", CLOSED),  # grid angles (the argmax picks grid points)
    (r"/fig[89]/depth_m", CLOSED),
    (r"/formations/(depth_m|horizontal_distance_m)", CLOSED),
    (r"/formations/m\d/(azimuths_deg|lg_det_J|point_error_bound_m)", CLOSED),
    (r"/link_budget/\w+", CLOSED),  # dB sums, Thorp's polynomial, log10, W(exp(x))
    (r"/montecarlo/depth_m", CLOSED),
    (r"/montecarlo/m\d/(horizontal_distance_m|bound_point_error_m)", CLOSED),
    (r"/montecarlo/m\d/(point_error_m|ratio|ratio_std_error)", MONTE_CARLO),
    (r"/montecarlo/max_abs_ratio_deviation_in_std_errors", MONTE_CARLO),
    (r"/route/r_m_under_each_policy_m/(det_fraction|crlb_limit)", R_M_ROOT),
    (r"/route/(r_m_m|r_m_under_each_policy_m/argmax|radii_m)", CLOSED),
    (r"/route/length_m", ROUTE_LENGTH),
    # /route/min_clearance_m: see _route_clearance_rule (the planner's tolerance)
)


def _results_rule(route_tol: float) -> Callable[[str], Tol | None]:
    def rule(path: str) -> Tol | None:
        if path == "/route/min_clearance_m":
            return _route_clearance_rule(route_tol)
        for pattern, tol in RESULTS_RULES:
            if re.fullmatch(pattern, path):
                return tol
        return None

    return rule


def _route_clearance_rule(planner_tol: float) -> Tol:
    """Clearance of a touched circle in avoid mode: in [-tol, +rounding] on every machine.

    The planner accepts a leg that enters a circle by up to ``tol`` = 1e-9 max(r_k, r_s) and the
    refinement pushes the route against that limit (the goldens hold -3.99999e-9 with
    tol = 4e-9), while a contact exactly on its circle gives ±rounding (~1e-15 m). Two machines
    therefore agree to ``tol`` plus the rounding of a distance of ~100 m (32 ulp of 128 m).
    """
    return Tol(rtol=0.0, atol=planner_tol + 32 * EPS * 128.0)


def test_reproduce_quick_results_unchanged(reproduce_quick: Path) -> None:
    name = "reproduce_quick_results.json"
    expected = json.loads((GOLDEN / name).read_text())
    actual = capture.read_results(reproduce_quick)
    route_tol = actual["route"]["clearance_tolerance_m"]  # the planner's, 1e-9 max(r_k, r_s)
    _check(_compare_tree(expected, actual, _results_rule(route_tol)), name)
    clearance = actual["route"]["min_clearance_m"]
    assert min(clearance) >= -route_tol - 32 * EPS * 128.0, clearance  # the constraint itself


def test_results_rules_cover_every_key_and_catch_changes() -> None:
    """Every float of the golden has a rule, and a change beyond its tolerance is reported."""
    expected = json.loads((GOLDEN / "reproduce_quick_results.json").read_text())
    rule = _results_rule(4e-9)
    assert _compare_tree(expected, expected, rule) == []

    def changed(path: tuple[str | int, ...], value: Any) -> Any:
        out = json.loads(json.dumps(expected))
        node = out
        for key in path[:-1]:
            node = node[key]
        node[path[-1]] = value
        return out

    lg = expected["formations"]["m1"]["lg_det_J"]
    ratio = expected["montecarlo"]["m2"]["ratio"][1]
    assert (
        _compare_tree(expected, changed(("formations", "m1", "lg_det_J"), lg + 1e-15), rule) == []
    )
    assert _compare_tree(
        expected, changed(("formations", "m1", "lg_det_J"), lg * (1 + 1e-13)), rule
    )
    assert _compare_tree(
        expected, changed(("montecarlo", "m2", "ratio", 1), ratio * (1 + 1e-10)), rule
    )
    assert _compare_tree(expected, changed(("montecarlo", "samples"), 201), rule)
    assert _compare_tree(expected, changed(("route", "legs", 0), "RSL"), rule)
    assert _compare_tree({"x": 1.0}, {"x": 1.0}, rule) == [
        "/x: no comparison rule for this float (add one to test_golden.py)"
    ]


# --------------------------------------------------------------------------------------------
# CSVs (simulate, sweep): parsed, compared column by column

EXACT = "exact"


def _parse(text: str) -> tuple[list[str], list[list[str]]]:
    rows = list(csv.reader(io.StringIO(text)))
    return rows[0], rows[1:]


def _float(s: str) -> float:
    return math.nan if s == "" else float(s)


def _compare_csv(
    expected_text: str, actual_text: str, columns: Mapping[str, str | Tol]
) -> list[str]:
    """Problems of ``actual_text`` against ``expected_text``; ``columns`` holds each rule."""
    header, rows = _parse(expected_text)
    a_header, a_rows = _parse(actual_text)
    if a_header != header:
        return [f"header: {header} != {a_header}"]
    if len(a_rows) != len(rows):
        return [f"rows: {len(rows)} != {len(a_rows)}"]
    unknown = [c for c in header if c not in columns]
    if unknown:
        return [f"no comparison rule for columns {unknown} (add one to test_golden.py)"]
    out: list[str] = []
    for j, col in enumerate(header):
        rule = columns[col]
        e_col = [r[j] for r in rows]
        a_col = [r[j] for r in a_rows]
        if rule == EXACT:
            bad = [i for i, (e, a) in enumerate(zip(e_col, a_col, strict=True)) if e != a]
            out.extend(f"{col} row {i}: {e_col[i]!r} != {a_col[i]!r}" for i in bad[:5])
            continue
        assert isinstance(rule, Tol)
        e = np.array([_float(v) for v in e_col])
        a = np.array([_float(v) for v in a_col])
        finite = np.isfinite(e)
        if not np.array_equal(finite, np.isfinite(a)):
            out.append(f"{col}: empty / non-finite cells differ")
            continue
        scale = float(np.max(np.abs(e[finite]), initial=0.0))
        atol = rule.atol + (PRINTED_9_COLUMN_ATOL * scale if rule is PRINTED_9 else 0.0)
        bound = atol + rule.rtol * np.maximum(np.abs(e), np.abs(a))
        bad_idx = np.flatnonzero(finite & ~(np.abs(a - e) <= bound))
        out.extend(f"{col} row {i}: {e_col[i]} != {a_col[i]}" for i in bad_idx[:5])
    return out


#: simulate CSVs: indices, names, outcomes and statuses exactly; every float as printed (9 digits)
SIMULATE_COLUMNS: Mapping[str, Mapping[str, str | Tol]] = {
    "mission_slots.csv": {
        **dict.fromkeys(["auv", "name", "step", "outcome"], EXACT),
        **dict.fromkeys(
            ["start_s", "reply_s", "end_s", "slant_range_m", "echo_margin_db", "phase_sigma_rad"],
            PRINTED_9,
        ),
    },
    "mission_tracks.csv": {
        **dict.fromkeys(["auv", "name", "status"], EXACT),
        **dict.fromkeys(
            [
                "time_s",
                "true_x_m",
                "true_y_m",
                "depth_m",
                "est_x_m",
                "est_y_m",
                "est_drift_x_m_s",
                "est_drift_y_m_s",
                "sigma_x_m",
                "sigma_y_m",
                "cov_xy_m2",
                "pcrlb_sigma_x_m",
                "pcrlb_sigma_y_m",
                "dr_x_m",
                "dr_y_m",
                "nees",
            ],
            PRINTED_9,
        ),
    },
    "mission_usv.csv": dict.fromkeys(["time_s", "x_m", "y_m", "heading_rad"], PRINTED_9),
}

#: sweep results.csv (floats written with repr, all 17 digits): inputs and bounds are closed
#: forms, the mc_* columns Monte Carlo; the failure count is a count (exact).
SWEEP_COLUMNS: Mapping[str, str | Tol] = {
    **dict.fromkeys(["cell_index", "m", "estimator", "mc_n_failed"], EXACT),
    **dict.fromkeys(
        [
            "depth_m",
            "horizontal_distance_m",
            "crlb_trace_m2",
            "point_error_bound_m",
            "log10_det_fim_per_m4",
            "mc_bound_m2",
        ],
        CLOSED,
    ),
    **dict.fromkeys(
        [
            "mc_point_error_m",
            "mc_point_error_sq_m2",
            "mc_point_error_sq_se_m2",
            "mc_ratio",
            "mc_ratio_se",
        ],
        MONTE_CARLO,
    ),
}


def test_simulate_csvs_unchanged(tmp_path: Path) -> None:
    actual = capture.simulate_csvs(tmp_path)
    problems: list[str] = []
    for name, columns in SIMULATE_COLUMNS.items():
        expected = (GOLDEN / f"simulate_{name}").read_text()
        problems.extend(f"{name}: {p}" for p in _compare_csv(expected, actual[name], columns))
    _check(problems, *(f"simulate_{n}" for n in SIMULATE_COLUMNS))


def test_sweep_results_csv_unchanged(tmp_path: Path) -> None:
    expected = (GOLDEN / "sweep_results.csv").read_text()
    _check(_compare_csv(expected, capture.sweep_csv(tmp_path), SWEEP_COLUMNS), "sweep_results.csv")


def test_csv_comparison_catches_changes() -> None:
    """The column rules are not vacuous: a changed word, count or 8th digit is reported."""
    text = (GOLDEN / "sweep_results.csv").read_text()
    header, rows = _parse(text)
    j_ratio, j_est, j_failed = (header.index(c) for c in ("mc_ratio", "estimator", "mc_n_failed"))

    def changed(j: int, value: str) -> str:
        out = io.StringIO()
        w = csv.writer(out, lineterminator="\n")
        w.writerow(header)
        w.writerows([*rows[:3], [*rows[3][:j], value, *rows[3][j + 1 :]], *rows[4:]])
        return out.getvalue()

    assert _compare_csv(text, text, SWEEP_COLUMNS) == []
    ratio = float(rows[3][j_ratio])
    assert _compare_csv(text, changed(j_ratio, repr(ratio * (1 + 1e-10))), SWEEP_COLUMNS)
    assert _compare_csv(text, changed(j_est, "range"), SWEEP_COLUMNS)
    failed = repr(float(rows[3][j_failed]) + 1.0)
    assert _compare_csv(text, changed(j_failed, failed), SWEEP_COLUMNS)


# --------------------------------------------------------------------------------------------
# Routes: exact structure, tight length, constraints, local optimality


def _hex(values: list[str]) -> np.ndarray:
    return np.array([float.fromhex(v) for v in values])


def _route_length_at(route: planning.Route, angles: np.ndarray, tol: float) -> float:
    """Length of ``route``'s order and directions through contact ``angles``, re-evaluated.

    The project's own functions (contact_poses, leg_lengths, with the planner's clearance
    tolerance in avoid mode): +inf if a leg has no collision-free word.
    """
    idx = list(route.order)
    contacts = contact_poses(
        route.centres[idx], route.radii[idx], angles, np.asarray(route.directions, dtype=float)
    )
    waypoints = np.vstack([route.start[None, :], contacts, route.goal[None, :]])
    kw: dict[str, Any] = {"turning_radius": route.turning_radius}
    if route.mode == "avoid":
        kw.update(centres=route.centres, radii=route.radii, tolerance=tol)
    lengths, words = leg_lengths(waypoints[:-1], waypoints[1:], **kw)
    if np.any(words < 0):
        return math.inf
    return float(np.sum(lengths))


def _planner_tol(route: planning.Route) -> float:
    """The planner's clearance tolerance: 1e-9 max(r_k, r_s) (usblkit.planning.planner)."""
    return 1e-9 * max(float(np.max(route.radii)), route.turning_radius)


def _assert_locally_optimal(route: planning.Route, expected: Mapping[str, Any]) -> list[str]:
    """Objective, constraints and optimality of ``route`` against the golden record."""
    out: list[str] = []
    tol = _planner_tol(route)
    length = route.length
    e_length = float.fromhex(expected["length"])
    if not ROUTE_LENGTH.ok(e_length, length):
        out.append(f"length {length!r} != {e_length!r} (± {ROUTE_LENGTH.bound(e_length):.3g})")
    # constraints: legs end on their contacts, contacts on their circles, sampled clearance
    try:
        verify_route(route, tol)
    except RuntimeError as exc:
        out.append(f"constraint: {exc}")
    rounding = 32 * EPS * 128.0  # a distance of ≲ 128 m from its circle, 32 ulp
    if route.mode == "avoid" and float(np.min(route.min_clearance)) < -tol - rounding:
        out.append(f"enters a circle: min_clearance {route.min_clearance.tolist()} < -{tol:g}")
    # the golden argmin, re-evaluated here, is as long as the golden length, and no shorter
    # than this machine's route: both are (near-)minima of the same objective
    golden_angles = _hex(expected["contact_angles"])
    at_golden = _route_length_at(route, golden_angles, tol)
    if not ROUTE_LENGTH.ok(e_length, at_golden):
        out.append(f"golden angles give {at_golden!r} here, not {e_length!r}")
    if length > at_golden + ROUTE_LENGTH.bound(e_length):
        out.append(f"longer ({length!r}) than the golden angles re-evaluated ({at_golden!r})")
    # no neighbour is shorter: each contact angle moved by ±δ, the others kept
    here = _route_length_at(route, route.contact_angles, tol)
    for k in range(len(route.order)):
        for step in NEIGHBOUR_STEPS:
            for sign in (-1.0, 1.0):
                theta = route.contact_angles.copy()
                theta[k] += sign * step
                n = _route_length_at(route, theta, tol)
                if n < here - ROUTE_LENGTH.bound(here):
                    out.append(f"contact {k} moved by {sign * step:g} rad: {n!r} < {here!r}")
    return out


def _route_problems(route: planning.Route, expected: Mapping[str, Any]) -> list[str]:
    """Discrete structure exactly, then :func:`_assert_locally_optimal`."""
    out = []
    for key, got in (
        ("order", list(route.order)),
        ("directions", list(route.directions)),
        ("words", [leg.word for leg in route.legs]),
    ):
        want = [leg["word"] for leg in expected["legs"]] if key == "words" else expected[key]
        if got != want:
            out.append(f"{key}: {want} != {got} (compared exactly)")
    return out or _assert_locally_optimal(route, expected)


@pytest.mark.parametrize(("key", "mode"), [("paper_avoid", "avoid"), ("paper_touch", "touch")])
def test_paper_example_routes_unchanged(key: str, mode: str) -> None:
    expected = json.loads((GOLDEN / "plan_routes.json").read_text())[key]
    route = planning.paper_example().plan(mode=mode)
    problems = _route_problems(route, expected)
    if mode == "touch":  # which circles are entered: exactly; by how much: ARGMIN_RESOLUTION
        tol = _planner_tol(route)
        e_clear = _hex(expected["min_clearance"])
        if not np.array_equal(route.min_clearance < -tol, e_clear < -tol):
            problems.append(f"entered circles: {e_clear.tolist()} -> {route.min_clearance}")
        reach = (float(np.max(route.radii)) + route.turning_radius) * ARGMIN_RESOLUTION
        if np.any(np.abs(route.min_clearance - e_clear) > reach + tol):
            problems.append(f"min_clearance {route.min_clearance.tolist()} != {e_clear.tolist()}")
    _check([f"{key}: {p}" for p in problems], "plan_routes.json")


def test_random_routes_unchanged() -> None:
    expected = json.loads((GOLDEN / "plan_routes.json").read_text())["random"]
    assert capture.random_instances() == [e["problem"] for e in expected]  # exact inputs
    problems: list[str] = []
    for i, e in enumerate(expected):
        inst = e["problem"]
        route = planning.plan_route(
            inst["start"], inst["goal"], inst["circles"], turning_radius=inst["turning_radius"]
        )
        problems.extend(f"random {i}: {p}" for p in _route_problems(route, e["route"]))
    _check(problems, "plan_routes.json")


def test_optimality_check_catches_a_worse_route() -> None:
    """The neighbour test is not vacuous: a contact angle 1e-3 rad off the optimum fails it.

    Contact 1 of the paper's example (r_1 = 4 m > r_s = 3 m: not on a degenerate arc).
    """
    expected = json.loads((GOLDEN / "plan_routes.json").read_text())["paper_touch"]
    route = planning.paper_example().plan(mode="touch")
    tol = _planner_tol(route)
    theta = route.contact_angles.copy()
    theta[1] += 1e-3
    worse = _route_length_at(route, theta, tol)
    best = _route_length_at(route, route.contact_angles, tol)
    assert worse > best + ROUTE_LENGTH.bound(best)
    assert ROUTE_LENGTH.ok(float.fromhex(expected["length"]), best)


def test_environment_record_covers_every_golden_file() -> None:
    rec = capture.read_environment()
    assert sorted(rec["captured"]) == sorted(capture.GOLDEN_FILES)
    assert sorted(p.name for p in GOLDEN.iterdir() if p.suffix in (".csv", ".json")) == sorted(
        [*capture.GOLDEN_FILES, "ENVIRONMENT.json"]
    )
    env = capture.environment()
    for key in ("python", "platform", "numpy", "scipy", "numba", "llvmlite", "numpy_cpu_baseline"):
        assert key in env
