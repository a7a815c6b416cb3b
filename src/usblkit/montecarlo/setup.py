"""The validated settings of one Monte Carlo run (:class:`Trial`, :class:`SeaSetup`) and the
errors a model's kernel returns (:class:`Estimates`).

What a run models (the array, the noise, the water and the vessel) and how it samples
(:class:`~usblkit.montecarlo.streams.TrialDesign`) are checked once here, before any draw, and
read by the models' ``prepare`` functions (:mod:`usblkit.montecarlo.estimators`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from usblkit._types import FloatArray
from usblkit.montecarlo.geometry import TrialGeometry
from usblkit.montecarlo.streams import TrialDesign
from usblkit.ocean import SoundSpeedProfile
from usblkit.usbl import Attitude, Installation, MeasurementNoise, UsblArray
from usblkit.vocab import ESTIMATORS, TRIAL_MODELS, TrialModel, check_choice

__all__ = ["Estimates", "SeaSetup", "Trial", "trial"]


@dataclass(frozen=True)
class Estimates:
    """Errors estimate - truth of the AUV position of a block's samples, (E, k, s) each [m].

    ``valid`` is None when every sample is valid, else a boolean mask of the same shape;
    errors of invalid samples are 0 (the statistics drop them).
    """

    x: FloatArray
    y: FloatArray
    valid: npt.NDArray[np.bool_] | None
    z: FloatArray | None = None  #: depth errors (the at-sea models), else None


@dataclass(frozen=True)
class SeaSetup:
    """The at-sea conditions of the ``"sea-*"`` models (beyond the paper).

    Attributes
    ----------
    profile : usblkit.ocean.SoundSpeedProfile, optional
        The nominal water (the truth is nominal + a drawn uniform offset); default isovelocity
        at the array's sound speed (the paper's water).
    attitude : usblkit.usbl.Attitude
        The vessel's reported roll, pitch and heading [rad], scalars (default level, heading 0).
    installation : usblkit.usbl.Installation
        Nominal misalignment and lever arm (default none).
    antenna_depth : float
        Depth of the GNSS antenna [m] (negative: above the water).
    """

    profile: SoundSpeedProfile | None = None
    attitude: Attitude = field(default_factory=Attitude)
    installation: Installation = field(default_factory=Installation)
    antenna_depth: float = 0.0


@dataclass(frozen=True, eq=False)
class Trial:
    """Everything a run's models read, validated (see :func:`trial`)."""

    model: TrialModel
    geometry: TrialGeometry
    array: UsblArray
    noise: MeasurementNoise  #: phase and timing for every model; the nuisances for ``"sea-*"`` only
    design: TrialDesign
    sea: SeaSetup  #: used by the ``"sea-*"`` models only
    profile: SoundSpeedProfile  #: ``sea.profile`` or the isovelocity water of the array

    @property
    def range_noise(self) -> float:
        """sigma_S = c sigma_t / 2 [m]."""
        return self.array.sound_speed * self.noise.timing / 2.0


_NUISANCES = ("roll_pitch", "heading", "misalignment", "sound_speed")


def _check_noise(noise: MeasurementNoise) -> MeasurementNoise:
    if not isinstance(noise, MeasurementNoise):
        raise TypeError(f"noise must be a MeasurementNoise; got {noise!r}")
    used = [name for name in ("depth", "gps", "sound_speed_error") if getattr(noise, name) != 0.0]
    if used:
        raise ValueError(
            "the Monte Carlo models no depth-sensor, GPS or sound-speed bias noise; got "
            f"noise.{used[0]} = {getattr(noise, used[0]):g}"
        )
    return noise


def trial(
    model: str,
    geometry: TrialGeometry,
    *,
    array: UsblArray,
    noise: MeasurementNoise,
    design: TrialDesign,
    sea: SeaSetup | None,
) -> Trial:
    """Check a run's settings against its model (``ValueError`` names the first bad one)."""
    check_choice("estimator", model, TRIAL_MODELS)
    if not isinstance(array, UsblArray):
        raise TypeError(f"array must be a UsblArray; got {array!r}")
    sn = _check_noise(noise)
    if sn.phase <= 0.0:
        raise ValueError(f"noise.phase must be in (0, inf) rad; got {sn.phase:g}")
    if model in ESTIMATORS:
        used = [name for name in _NUISANCES if getattr(sn, name) != 0.0]
        if used:
            raise ValueError(
                f"estimator {model!r} has no at-sea nuisances; got noise.{used[0]} = "
                f"{getattr(sn, used[0]):g} (use a 'sea-*' model)"
            )
        if sea is not None:
            raise ValueError(f"sea is for the 'sea-*' models only; got estimator {model!r}")
    elif sn.timing <= 0.0:
        raise ValueError(
            "noise.phase and noise.timing must be > 0 (the 3-D fix needs phases and a range); "
            f"got phase={sn.phase:g}, timing={sn.timing:g}"
        )
    setup = SeaSetup() if sea is None else sea
    shaped = [n for n in ("roll", "pitch", "heading") if np.ndim(getattr(setup.attitude, n))]
    if shaped:
        raise ValueError(
            f"sea.attitude.{shaped[0]} must be a scalar (one reported attitude per run); got "
            f"shape {np.shape(getattr(setup.attitude, shaped[0]))}"
        )
    water = setup.profile or SoundSpeedProfile.isovelocity(array.sound_speed)
    return Trial(model, geometry, array, sn, design, setup, water)
