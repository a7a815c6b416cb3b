r"""The calibration measurement model, its exact Jacobian, the Fisher information and rank.

Per ping i the data are y_i = (Delta phi_x, Delta phi_y, T) (array-frame phases [rad], one-way
travel time [s]); the model is the at-sea measurement of :func:`usblkit.usbl.sea_measurements`
(ray-traced, vessel attitude, mounting misalignment, lever arm, K at the array) with the
parameters

    theta = (east, north, depth of the transponder [m], misalignment roll, pitch, yaw [rad],
             sound-speed scale s [1], lever-arm correction forward, port, up [m]).

**Sound-speed scale.** The processor's profile c(z) is replaced by s c(z). A uniform scale
leaves every ray path unchanged (Snell's invariant xi = cos(theta)/c scales by 1/s and the
ray's angle at every depth, cos(theta) = xi c, does not change), so the launch direction is
the same and

.. math:: h(\theta) = \big(K_a\,n_a / s,\; T_0 / s\big), \qquad
          \partial h/\partial s = -h/s

with K_a and T_0 of the nominal profile (tested against a ray trace in the scaled profile).

**Noise.** The reported attitude and antenna position are noisy: to first order their noise
enters as extra Gaussian terms through the exact Jacobians G of :func:`usblkit.usbl.sea_jacobian`,

.. math:: R_i = \mathrm{diag}(\sigma_\varphi^2, \sigma_\varphi^2, \sigma_T^2)
          + G_{att} \Sigma_{att} G_{att}^\mathsf{T} + G_{ant} \Sigma_{ant} G_{ant}^\mathsf{T},
          \qquad J = \sum_i H_i^\mathsf{T} R_i^{-1} H_i

the Fisher information of the pattern for the unknowns (the same form as
:func:`usblkit.fisher.fisher_information_with_nuisance`, per ping). Pings are independent.

**Rank.** A pattern observes the unknowns when J has full rank. :func:`observability` scales J
to unit diagonal (so metres, radians and the scale compare) and counts the eigenvalues above
``rtol`` times the largest; the eigenvectors below span the null space N, and the parameters
with weight in it (the diagonal of the projector N Nᵀ) form the combinations the pattern cannot
see, grouped where the projector couples them (a grouping that does not depend on the basis
chosen for N). A rank-deficient J still bounds every parameter outside those combinations:
the unit vector e_i is then in the range of J, and e_iᵀ J⁺ e_i is its CRLB (an estimable
function of the parameters; Stoica & Marzetta, IEEE Trans. Signal Process. 49(1), 2001);
:func:`observable_bounds` gives that 1σ, and infinity for the parameters in a combination.

Hand-written: the model is this package's own at-sea measurement, nothing to take from a
library; the solver is SciPy's (:mod:`usblkit.calibration.solve`).
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import TypeVar

import numpy as np

from usblkit import usbl
from usblkit._types import ArrayLike, FloatArray
from usblkit.calibration.records import CalibrationRecords

__all__ = [
    "PARAMETER_LABELS",
    "PARAMETER_NAMES",
    "PARAMETER_UNITS",
    "CalibrationState",
    "ObservableBounds",
    "Observability",
    "UnobservableError",
    "Unknowns",
    "fisher_information",
    "jacobian",
    "measurement_covariance",
    "observability",
    "observable_bounds",
    "predict",
    "whitening",
]

PARAMETER_NAMES = (
    "east",
    "north",
    "depth",
    "roll",
    "pitch",
    "yaw",
    "sound_speed_scale",
    "lever_forward",
    "lever_port",
    "lever_up",
)
PARAMETER_UNITS = ("m", "m", "m", "rad", "rad", "rad", "1", "m", "m", "m")
#: The parameters in words (reports, figures).
PARAMETER_LABELS = dict(
    zip(
        PARAMETER_NAMES,
        ("east", "north", "depth", "roll", "pitch", "yaw", "sound-speed scale",
         "lever-arm forward", "lever-arm port", "lever-arm up"),
        strict=True,
    )
)  # fmt: skip
_T = TypeVar("_T")


@dataclass(frozen=True)
class CalibrationState:
    """A value of every calibration parameter (the full vector theta).

    Attributes
    ----------
    transponder : tuple of float
        (east, north, depth) [m].
    misalignment : tuple of float
        (roll, pitch, yaw) of the array relative to the body [rad].
    sound_speed_scale : float
        s: the water is s c(z) for the processor's profile c(z) [1], > 0.
    lever_arm_correction : tuple of float
        Added to the nominal lever arm, body (forward, port, up) [m].
    """

    transponder: tuple[float, float, float]
    misalignment: tuple[float, float, float] = (0.0, 0.0, 0.0)
    sound_speed_scale: float = 1.0
    lever_arm_correction: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        v = np.concatenate(
            [np.ravel(np.asarray(self.transponder, dtype=float)),
             np.ravel(np.asarray(self.misalignment, dtype=float)),
             [float(self.sound_speed_scale)],
             np.ravel(np.asarray(self.lever_arm_correction, dtype=float))]
        )  # fmt: skip
        if v.shape != (10,) or not np.all(np.isfinite(v)):
            raise ValueError(f"CalibrationState needs 10 finite numbers; got {v!r}")
        if v[6] <= 0.0:
            raise ValueError(f"sound_speed_scale must be in (0, inf); got {v[6]:g}")
        object.__setattr__(self, "transponder", tuple(float(x) for x in v[0:3]))
        object.__setattr__(self, "misalignment", tuple(float(x) for x in v[3:6]))
        object.__setattr__(self, "sound_speed_scale", float(v[6]))
        object.__setattr__(self, "lever_arm_correction", tuple(float(x) for x in v[7:10]))

    def vector(self) -> FloatArray:
        """theta in :data:`PARAMETER_NAMES` order, shape (10,)."""
        return np.array(
            [*self.transponder, *self.misalignment, self.sound_speed_scale,
             *self.lever_arm_correction]
        )  # fmt: skip

    @classmethod
    def from_vector(cls, theta: ArrayLike) -> CalibrationState:
        """The state of a (10,) vector in :data:`PARAMETER_NAMES` order."""
        t = np.asarray(theta, dtype=float)
        if t.shape != (10,):
            raise ValueError(f"theta must have shape (10,); got {t.shape}")
        return cls(tuple(t[0:3]), tuple(t[3:6]), float(t[6]), tuple(t[7:10]))


@dataclass(frozen=True)
class Unknowns:
    """Which parameters the calibration estimates (the others stay at their given value).

    The transponder's horizontal position and the misalignment are always estimated.

    Attributes
    ----------
    depth : bool
        Estimate the transponder depth (else it is known).
    sound_speed : bool
        Estimate the sound-speed scale s (else s = 1).
    lever_arm : bool
        Estimate a correction of the lever arm (else the nominal lever arm is exact).
    """

    depth: bool = False
    sound_speed: bool = False
    lever_arm: bool = False

    @property
    def mask(self) -> np.ndarray:
        """Boolean (10,) mask of the estimated entries of theta."""
        m = np.ones(10, dtype=bool)
        m[2] = self.depth
        m[6] = self.sound_speed
        m[7:10] = self.lever_arm
        return m

    @property
    def names(self) -> tuple[str, ...]:
        """Names of the estimated parameters, in order."""
        return tuple(n for n, k in zip(PARAMETER_NAMES, self.mask, strict=True) if k)


def _installation(records: CalibrationRecords, state: CalibrationState) -> usbl.Installation:
    lever = np.asarray(records.setup.lever_arm) + np.asarray(state.lever_arm_correction)
    return usbl.Installation(misalignment=state.misalignment, lever_arm=tuple(lever))


def _at_sea(fn: Callable[..., _T], records: CalibrationRecords, state: CalibrationState) -> _T:
    """``fn`` (sea_measurements or sea_jacobian) at the records' pings and ``state``; a target
    the model cannot reach is named the transponder (:class:`usblkit.usbl.SeaGeometryError`)."""
    att = records.attitude
    with transponder_named():
        return fn(
            records.antenna,
            np.array([state.transponder]),
            array=records.setup.array,
            profile=records.setup.profile,
            attitude=usbl.Attitude(roll=att[:, 0], pitch=att[:, 1], heading=att[:, 2]),
            installation=_installation(records, state),
        )


@contextlib.contextmanager
def transponder_named() -> Iterator[None]:
    """Inside the block, a target the at-sea model cannot reach is called the transponder
    (:class:`usblkit.usbl.SeaGeometryError` words it as an AUV)."""
    try:
        yield
    except usbl.SeaGeometryError as exc:
        raise ValueError(exc.about("the transponder")) from None


def predict(records: CalibrationRecords, state: CalibrationState) -> FloatArray:
    """Noise-free (Delta phi_x [rad], Delta phi_y [rad], T [s]) of every ping, shape (N, 3).

    :func:`usblkit.usbl.sea_measurements` at the reported antenna position and attitude, then
    divided by the sound-speed scale (module docstring).
    """
    m = _at_sea(usbl.sea_measurements, records, state)
    h = np.concatenate([m.phase_differences[:, 0], m.travel_time[:, 0, None]], axis=-1)
    return h / state.sound_speed_scale


def _blocks(records: CalibrationRecords, state: CalibrationState) -> usbl.SeaJacobian:
    return _at_sea(usbl.sea_jacobian, records, state)


def jacobian(records: CalibrationRecords, state: CalibrationState) -> FloatArray:
    """Exact dh/dtheta of :func:`predict`, shape (N, 3, 10) (columns :data:`PARAMETER_NAMES`).

    Transponder and misalignment columns from :func:`usblkit.usbl.sea_jacobian`; the lever arm
    moves the array by F R_wb dl (F = diag(1, 1, -1), R_wb the vessel attitude), so its columns
    are G_ant F R_wb; the scale column is -h/s. All divided by s. Finite-difference tested.
    """
    J = _blocks(records, state)
    s = state.sound_speed_scale
    att = records.attitude
    R_wb = usbl.rotation_matrix(roll=att[:, 0], pitch=att[:, 1], yaw=att[:, 2])  # (N, 3, 3)
    F = np.array([1.0, 1.0, -1.0])
    H = np.empty((records.n_pings, 3, 10))
    H[..., 0:3] = J.auv_position[:, 0]
    H[..., 3:6] = J.misalignment[:, 0]
    H[..., 6] = -predict(records, state)  # times s below: -h0/s² = -(h/s)
    H[..., 7:10] = J.antenna_position[:, 0] @ (F[:, None] * R_wb)
    return H / s


@dataclass(frozen=True)
class _PingNoise:
    attitude: FloatArray  # (3,) variances of roll, pitch, heading [rad²]
    antenna: FloatArray  # (3,) variances of east, north, depth [m²]
    direct: FloatArray  # (3,) variances of the phases [rad²] and the travel time [s²]


def _ping_noise(records: CalibrationRecords) -> _PingNoise:
    n = records.setup.noise
    return _PingNoise(
        attitude=np.array([n.roll_pitch, n.roll_pitch, n.heading]) ** 2,
        antenna=np.array([n.gnss_horizontal, n.gnss_horizontal, n.gnss_vertical]) ** 2,
        direct=np.array([n.phase, n.phase, n.travel_time]) ** 2,
    )


def measurement_covariance(records: CalibrationRecords, state: CalibrationState) -> FloatArray:
    """R_i of every ping (module docstring), shape (N, 3, 3) [rad², rad s, s²]."""
    J = _blocks(records, state)
    s = state.sound_speed_scale
    noise = _ping_noise(records)
    G_att = J.attitude[:, 0] / s
    G_ant = J.antenna_position[:, 0] / s
    R = np.einsum("nik,k,njk->nij", G_att, noise.attitude, G_att)
    R += np.einsum("nik,k,njk->nij", G_ant, noise.antenna, G_ant)
    R += np.eye(3) * noise.direct
    return R


def whitening(covariance: FloatArray) -> FloatArray:
    """W_i = L_i⁻¹ with R_i = L_i L_iᵀ (Cholesky), so W_i R_i W_iᵀ = I; shape (N, 3, 3)."""
    L = np.linalg.cholesky(covariance)
    return np.linalg.inv(L)


def fisher_information(
    records: CalibrationRecords, state: CalibrationState, unknowns: Unknowns
) -> FloatArray:
    r"""Fisher information of the pattern for the unknowns, J = sum_i H_iᵀ R_i⁻¹ H_i, (p, p).

    Evaluated at ``state`` (the truth for a plan, the estimate for a solved run); units are
    those of :data:`PARAMETER_UNITS` (inverse squared).
    """
    H = jacobian(records, state)[..., unknowns.mask]
    WH = whitening(measurement_covariance(records, state)) @ H
    return np.einsum("nip,niq->pq", WH, WH)


class UnobservableError(ValueError):
    """The pattern cannot observe some parameters (rank-deficient Fisher information)."""

    def __init__(self, obs: Observability) -> None:
        self.observability = obs
        super().__init__(obs.message())


@dataclass(frozen=True)
class Observability:
    """Rank of the Fisher information and the parameter combinations it cannot see.

    Attributes
    ----------
    names : tuple of str
        The unknowns, in order.
    rank : int
        Numerical rank of the unit-diagonal-scaled information.
    eigenvalues : ndarray
        Its eigenvalues, ascending (largest = 1 ... p).
    null_vectors : ndarray, (p, p - rank)
        Unit eigenvectors of the unseen combinations (in the scaled parameters).
    rtol : float
        The rank tolerance relative to the largest eigenvalue.
    weight_tol : float
        A parameter is in an unseen combination when its weight in the null space (the root of
        the projector's diagonal, scaled parameters) exceeds this: 1e-4 sits far above the
        rounding of the eigenvectors (below 1e-6 here) and far below a parameter that takes part
        (roll in the one-way circle's combination: 5e-3).
    """

    names: tuple[str, ...]
    rank: int
    eigenvalues: FloatArray
    null_vectors: FloatArray
    rtol: float = field(default=1e-6)
    weight_tol: float = field(default=1e-4)

    @property
    def full_rank(self) -> bool:
        """Whether every unknown is observed."""
        return self.rank == len(self.names)

    @property
    def unobservable(self) -> tuple[tuple[str, ...], ...]:
        """The unseen combinations, each the parameters in it (in order).

        The parameters with weight above :attr:`weight_tol` in the null space, grouped where
        the null-space projector P = N Nᵀ couples them (abs(P_ij) > weight_tol²): two null
        directions over disjoint parameters are two combinations, whatever basis spans N.
        """
        N = self.null_vectors
        P = N @ N.T
        inside = np.flatnonzero(np.sqrt(np.clip(np.diag(P), 0.0, None)) > self.weight_tol)
        groups: list[list[int]] = []
        for i in inside:  # a handful of parameters: connected components by a short loop
            linked = [g for g in groups if any(abs(P[i, j]) > self.weight_tol**2 for j in g)]
            merged = [int(i)] + [j for g in linked for j in g]
            groups = [g for g in groups if g not in linked] + [sorted(merged)]
        return tuple(tuple(self.names[j] for j in g) for g in sorted(groups))

    @property
    def condition(self) -> float:
        """Largest over smallest eigenvalue of the scaled information (inf if singular)."""
        lo = float(self.eigenvalues[0])
        return math.inf if lo <= 0.0 else float(self.eigenvalues[-1]) / lo

    def message(self) -> str:
        """One line: rank, p and which parameters cannot be separated."""
        groups = "; ".join(" + ".join(g) for g in self.unobservable)
        return (
            f"the pattern cannot observe every parameter: Fisher information rank {self.rank} "
            f"of {len(self.names)} (unknowns {', '.join(self.names)}); not separable: {groups}"
        )


def observability(
    information: FloatArray, names: tuple[str, ...], *, rtol: float = 1e-6
) -> Observability:
    """Rank of a Fisher information after scaling it to unit diagonal.

    Parameters
    ----------
    information : ndarray, (p, p)
        Fisher information J.
    names : tuple of str
        Parameter names, length p.
    rtol : float
        Eigenvalues at or below ``rtol`` times the largest count as zero. The default 1e-6
        calls a combination unobservable when its standard deviation is more than 1000 times
        what each parameter's own information alone would give.
    """
    J = np.asarray(information, dtype=float)
    d = np.sqrt(np.clip(np.diag(J), 0.0, None))
    zero = d <= 0.0
    scale = np.where(zero, 1.0, 1.0 / np.where(zero, 1.0, d))
    Js = J * scale[:, None] * scale[None, :]
    w, V = np.linalg.eigh(0.5 * (Js + Js.T))
    ok = w > rtol * max(float(w[-1]), 0.0)
    null = V[:, ~ok]
    return Observability(
        names=tuple(names), rank=int(np.count_nonzero(ok)), eigenvalues=w, null_vectors=null,
        rtol=rtol,
    )  # fmt: skip


@dataclass(frozen=True)
class ObservableBounds:
    """The CRLB of every parameter a Fisher information bounds (:func:`observable_bounds`).

    Attributes
    ----------
    observability : Observability
        Rank, null space and the unseen combinations.
    sigma : ndarray, (p,)
        CRLB 1σ per parameter [units of :data:`PARAMETER_UNITS`]: sqrt of the diagonal of J⁺
        (J⁻¹ at full rank); infinite for a parameter in an unseen combination.
    """

    observability: Observability
    sigma: FloatArray

    @property
    def combinations(self) -> tuple[str, ...]:
        """The unseen combinations in words, e.g. ``"depth × roll × sound-speed scale"``."""
        return tuple(
            " × ".join(PARAMETER_LABELS.get(n, n) for n in group)
            for group in self.observability.unobservable
        )


def observable_bounds(
    information: FloatArray, names: tuple[str, ...], *, rtol: float = 1e-6
) -> ObservableBounds:
    """The CRLB 1σ of each parameter that ``information`` bounds, rank-deficient or not.

    A parameter outside every unseen combination (:attr:`Observability.unobservable`) is an
    estimable function of the parameters, its unit vector in the range of J, and its CRLB is
    e_iᵀ J⁺ e_i, J⁺ the pseudo-inverse over the eigenvalues above ``rtol`` (module docstring);
    it equals the CRLB of the problem with any one parameter of each combination held known.
    A parameter in a combination has no finite bound (infinity).

    Parameters
    ----------
    information : ndarray, (p, p)
        Fisher information J (units of :data:`PARAMETER_UNITS`, inverse squared).
    names : tuple of str
        Parameter names, length p.
    rtol : float
        The rank tolerance of :func:`observability`.
    """
    J = np.asarray(information, dtype=float)
    obs = observability(J, names, rtol=rtol)
    if obs.full_rank:
        return ObservableBounds(obs, np.sqrt(np.diag(np.linalg.inv(J))))
    d = np.sqrt(np.clip(np.diag(J), 0.0, None))
    scale = np.where(d > 0.0, 1.0 / np.where(d > 0.0, d, 1.0), 1.0)
    Js = J * scale[:, None] * scale[None, :]
    w, V = np.linalg.eigh(0.5 * (Js + Js.T))
    keep = w > rtol * max(float(w[-1]), 0.0)
    pinv = (V[:, keep] / w[keep]) @ V[:, keep].T
    sigma = np.sqrt(np.clip(np.diag(pinv), 0.0, None)) * scale
    unseen = {n for g in obs.unobservable for n in g}
    return ObservableBounds(
        obs, np.array([math.inf if n in unseen else s for n, s in zip(names, sigma, strict=True)])
    )
