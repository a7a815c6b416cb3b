r"""Mission simulation over time: a USV tracks a moving AUV formation with TDMA USBL fixes.

The paper analyses snapshots; this package joins every model of usblkit in a fixed-step
simulation of a whole mission (beyond the paper; docs/mission.md). Its modules are the stages
of :func:`~usblkit.mission.simulate.run_mission`, in the order they run:

* :mod:`~usblkit.mission.config` — :class:`MissionSetup` (every input, validated, SI: the
  ``[mission]`` section read by attribute, :class:`Fleet`, :class:`Vessel`, the array, link
  budget, noise, :class:`FixModel`, :class:`SeaConditions`), built once by
  :meth:`MissionSetup.from_scenario`; no scenario import.
* :mod:`~usblkit.mission.truth` — formation motion (:func:`formation_trajectory`: task points
  move rigidly along waypoints, §2.1 of [1]; each AUV circles its task point, §4.1) and DVL/INS
  dead reckoning (:func:`dead_reckoning`: position random walk plus a drifting velocity bias).
* :mod:`~usblkit.mission.guidance` — the USV as a Dubins car flying the legs a guidance
  policy chooses (:class:`Guidance`; default :class:`TourPlanner`: closed tours from
  :func:`usblkit.planning.plan_route`, repeated with the formation, re-planned when it has
  moved, fall-backs ``touch`` mode then a half-turn loiter).
* :mod:`~usblkit.mission.measurement` — the link budget of every (step, AUV) (Eq. 1, phase σ
  from the SNR with ``sigma_model="snr"``), simulated fixes
  (:func:`usblkit.usbl.simulate_measurements` with GPS, heading, depth and timing noise) and
  :func:`usbl_measurement_model` (Eqs. 13-15 with the array rotated by the heading).
* :mod:`~usblkit.mission.tdma` — the TDMA cycle: round-robin slots of 2S/c + τ + guard; an AUV
  answers within r_c when its echo margin with a log-normal fading draw is positive.
* :mod:`~usblkit.mission.estimation` — a bank of iterated EKFs over X = [x, y, b_x, b_y]
  (:func:`ekf_predict`, :func:`ekf_update`, on :mod:`usblkit.filtering`) and the posterior
  CRLB of Tichavský et al. [2] on the realised fix schedule.
* :mod:`~usblkit.mission.result` — :class:`MissionResult` and its summary.
* :mod:`~usblkit.mission.simulate` — :func:`run_mission`, :func:`simulate_scenario`.

Why hand-written: the simulation is the glue of this package's own models; the filter is the
textbook one (:mod:`usblkit.filtering`).

References
----------
[1] The paper of :mod:`usblkit` (its reference is there).

[2] P. Tichavský, C. H. Muravchik, A. Nehorai, "Posterior Cramér-Rao bounds for discrete-time
    nonlinear filtering", IEEE Trans. Signal Process. 46(5), 1386-1396, 1998.
    doi:10.1109/78.668800
"""

from __future__ import annotations

from usblkit import planning  # noqa: F401  (``mission.planning.plan_route`` is patched by tools)
from usblkit.mission.config import (
    DeadReckoningModel,
    FixModel,
    Fleet,
    MissionSetup,
    SeaConditions,
    Vessel,
)
from usblkit.mission.estimation import FilterBank, ekf_predict, ekf_update
from usblkit.mission.guidance import Epoch, FormationPlan, Guidance, Leg, TourPlanner, Track
from usblkit.mission.measurement import usbl_measurement_model
from usblkit.mission.result import MissionResult
from usblkit.mission.simulate import run_mission, simulate_scenario
from usblkit.mission.tdma import FIX, NEGATIVE_MARGIN, OUT_OF_RANGE, SLOT_BUSY, STATUS_NAMES
from usblkit.mission.truth import DeadReckoning, dead_reckoning, formation_trajectory

__all__ = [
    "FIX",
    "NEGATIVE_MARGIN",
    "OUT_OF_RANGE",
    "SLOT_BUSY",
    "STATUS_NAMES",
    "DeadReckoning",
    "DeadReckoningModel",
    "Epoch",
    "FilterBank",
    "FixModel",
    "Fleet",
    "FormationPlan",
    "Guidance",
    "Leg",
    "MissionResult",
    "MissionSetup",
    "SeaConditions",
    "TourPlanner",
    "Track",
    "Vessel",
    "dead_reckoning",
    "ekf_predict",
    "ekf_update",
    "formation_trajectory",
    "run_mission",
    "simulate_scenario",
    "usbl_measurement_model",
]
