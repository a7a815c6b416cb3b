"""The package's vocabulary: every enumerated choice, defined once.

Scenario rules, CLI options (``click.Choice``) and the models import these instead of keeping
their own copies of the lists. Each ``Literal`` type has its tuple of values next to it, in the
order shown to users; :func:`check_choice` gives the one error message all layers use.

Imports only the standard library (import-linter: models, scenario and CLI all depend on it).
"""

from __future__ import annotations

from typing import Any, Literal, get_args

__all__ = [
    "DEPTH_MODES",
    "ESTIMATORS",
    "FORMATION_POLICIES",
    "GUIDANCES",
    "PLANNER_MODES",
    "PLANNER_SEARCHES",
    "RAY_MODELS",
    "RM_POLICIES",
    "SIGMA_MODELS",
    "TRIAL_MODELS",
    "DepthMode",
    "Estimator",
    "FormationPolicy",
    "GuidanceName",
    "PlannerMode",
    "PlannerSearch",
    "RayModel",
    "RmPolicy",
    "SigmaModel",
    "TrialModel",
    "check_choice",
]

#: Position estimators of the Monte Carlo (§4.2): horizontal fix with known depth, the
#: range/phase estimator, and the Gauss–Newton ML fix of a shared 3-D offset.
Estimator = Literal["known-depth", "range", "shared-offset"]
ESTIMATORS: tuple[Estimator, ...] = get_args(Estimator)

#: Every model of the Monte Carlo driver: the paper's estimators and the at-sea fix (attitude,
#: installation, refraction; beyond the paper) with a ray-traced or a straight-ray processor.
TrialModel = Literal["known-depth", "range", "shared-offset", "sea-ray-traced", "sea-straight"]
TRIAL_MODELS: tuple[TrialModel, ...] = get_args(TrialModel)

#: Route planner (§3.4): never enter an AUV circle, or only touch each tangentially.
PlannerMode = Literal["avoid", "touch"]
PLANNER_MODES: tuple[PlannerMode, ...] = get_args(PlannerMode)

#: Order search of the planner: exact (Held–Karp), heuristic, or exact up to a size limit.
PlannerSearch = Literal["auto", "exact", "heuristic"]
PLANNER_SEARCHES: tuple[PlannerSearch, ...] = get_args(PlannerSearch)

#: Phase noise σ of a fix: a constant, or from the link budget's SNR.
SigmaModel = Literal["constant", "snr"]
SIGMA_MODELS: tuple[SigmaModel, ...] = get_args(SigmaModel)

#: Choice of the optimal horizontal distance r_m (usblkit.formation.r_m).
RmPolicy = Literal["argmax", "det_fraction", "crlb_limit"]
RM_POLICIES: tuple[RmPolicy, ...] = get_args(RmPolicy)

#: USV guidance of a mission (docs/guidance.md): the paper's tours, station keeping at the
#: summed-FIM optimum, receding-horizon information seeking.
GuidanceName = Literal["tour", "station", "info"]
GUIDANCES: tuple[GuidanceName, ...] = get_args(GuidanceName)

#: The formation's side of the loop: fixed task-point bearings, or rotated toward the optimal
#: formation for the USV's position.
FormationPolicy = Literal["fixed", "adaptive"]
FORMATION_POLICIES: tuple[FormationPolicy, ...] = get_args(FormationPolicy)

#: AUV depth in the Fisher information: known (depth sensor) or estimated.
DepthMode = Literal["known", "unknown"]
DEPTH_MODES: tuple[DepthMode, ...] = get_args(DepthMode)

#: Ray model of a processor at sea: rays traced through the sound-speed profile, or straight
#: lines at the sound speed of the array (the paper's model).
RayModel = Literal["ray-traced", "straight"]
RAY_MODELS: tuple[RayModel, ...] = get_args(RayModel)


def check_choice(name: str, value: Any, choices: tuple[str, ...]) -> None:
    """Raise ``ValueError`` naming ``name``, ``value`` and the allowed ``choices``."""
    if value not in choices:
        raise ValueError(f"{name} must be one of {', '.join(map(repr, choices))}; got {value!r}")
