"""Calibration patterns as USV tracks, simulated calibration runs and the bound of a pattern.

Patterns are the entries of :data:`usblkit.vocab.CALIBRATION_PATTERNS` (a registry: a new
pattern is one ``add`` call naming its legs function), each centred on the transponder's
horizontal position, ``radius`` R, Dubins turns of radius rho <= R between the legs
(:mod:`usblkit.dubins`):

* ``circle-both-ways``: the circle of radius R sailed counter-clockwise, then clockwise;
* ``circle-one-way``: the counter-clockwise circle only;
* ``box-both-ways``: the square of side 2R (corners rounded by rho), counter-clockwise then
  clockwise;
* ``cross``: the two lines through the transponder along x and y, each sailed both ways
  (length 2R each);
* ``star``: four lines at 45° steps, each sailed both ways;
* ``line-one-way``: one pass through the transponder along x (length 2R), always in the same
  direction: repeated passes, the run back to the start neither logged nor counted;
* ``cloverleaf``: four passes over the transponder heading north, west, south and east (2R
  each), joined by loops outside (the vendors' over-the-top lines);
* ``box-and-cross``: the square counter-clockwise, then the cross (a box with crossing
  lines);
* ``spin``: the vessel holds station R east of the transponder (dynamic positioning) and turns
  a full circle counter-clockwise, then one clockwise, at the motion's yaw rate (the spin test
  of the heading and the yaw misalignment).

The patterns are named by what they are; the first names (``circle``, ``circle-ccw``, ``box``,
``line``) are accepted as aliases (:data:`PATTERN_ALIASES`, :func:`pattern_name`) and listed
nowhere.

A closed pattern is sailed repeatedly (or cut) to fill the ship time; pings every
``ping_interval`` seconds at constant speed (and yaw rate, on the spot). A calibration run is
simulated with the at-sea model of :mod:`usblkit.usbl`: true antenna on the track, true roll
and pitch from wave motion (sinusoids), heading along the track, the true installation, the
true water (the profile's speeds times the true scale, ray-traced); the records get phase,
travel-time, attitude and GNSS noise drawn from an explicit generator.

Why not the mission simulator (:mod:`usblkit.mission`): it flies a USV that tracks a moving
AUV formation and feeds EKF fixes (its at-sea sensor draws the vessel motion at a random phase
per ping); a calibration run needs the raw per-ping phases and travel times of one fixed
transponder along a fixed pattern, in time order. The run is therefore simulated here with the
same at-sea model (:func:`usblkit.usbl.sea_measurements`) and the same Dubins car.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from usblkit import dubins, usbl
from usblkit._types import ArrayLike, FloatArray
from usblkit.calibration.model import (
    CalibrationState,
    Observability,
    ObservableBounds,
    Unknowns,
    fisher_information,
    observability,
    observable_bounds,
    transponder_named,
)
from usblkit.calibration.records import CalibrationRecords, RunSetup
from usblkit.ocean import SoundSpeedProfile
from usblkit.vocab import CALIBRATION_PATTERN_ALIASES, CALIBRATION_PATTERNS

__all__ = [
    "PATTERNS",
    "PATTERN_ALIASES",
    "CalibrationTruth",
    "PatternBound",
    "PatternTrack",
    "Spin",
    "VesselMotion",
    "compare_patterns",
    "pattern_bound",
    "pattern_name",
    "pattern_track",
    "simulate_run",
]

#: The names of :data:`usblkit.vocab.CALIBRATION_PATTERNS`, read live.
PATTERNS = CALIBRATION_PATTERNS.view()
#: The patterns' former names, still accepted (hidden: no list or help shows them).
PATTERN_ALIASES = CALIBRATION_PATTERN_ALIASES


def pattern_name(pattern: str) -> str:
    """The pattern's registered name (a former name, :data:`PATTERN_ALIASES`, mapped)."""
    name = PATTERN_ALIASES.get(pattern, pattern)
    CALIBRATION_PATTERNS.get(name)  # an unknown name: the registry's one line, the choices
    return name


@dataclass(frozen=True)
class Spin:
    """A leg on which the vessel turns on the spot (a spin test; dynamic positioning).

    Attributes
    ----------
    position : tuple of float
        (east, north) of the vessel [m].
    start_heading : float
        [rad], CCW from east.
    turn : float
        Signed heading change [rad] (positive counter-clockwise).
    """

    position: tuple[float, float]
    start_heading: float
    turn: float

    @property
    def length(self) -> float:
        """Distance sailed [m]: none."""
        return 0.0

    def moved(self, dx: float, dy: float) -> Spin:
        """The same leg ``(dx, dy)`` [m] away."""
        return Spin((self.position[0] + dx, self.position[1] + dy), self.start_heading, self.turn)


Leg = dubins.DubinsPath | Spin


@dataclass(frozen=True)
class PatternTrack:
    """A pattern as a chain of legs: Dubins paths and spins on the spot.

    Attributes
    ----------
    name : str
    paths : tuple of DubinsPath or Spin
        Consecutive legs (each ends where the next starts).
    closed : bool
        Whether the chain ends at its start pose (then it can be sailed repeatedly).
    """

    name: str
    paths: tuple[Leg, ...]
    closed: bool

    @property
    def length(self) -> float:
        """Distance sailed in one cycle [m] (a spin sails none)."""
        return float(sum(p.length for p in self.paths))

    def _durations(self, speed: float, yaw_rate: float) -> FloatArray:
        return np.array(
            [abs(p.turn) / yaw_rate if isinstance(p, Spin) else p.length / speed
             for p in self.paths]
        )  # fmt: skip

    def duration(self, *, speed: float, yaw_rate: float) -> float:
        """Time of one cycle [s] at ``speed`` [m/s] and, on the spot, ``yaw_rate`` [rad/s]."""
        return float(np.sum(self._durations(speed, yaw_rate)))

    def poses_at_time(self, time: ArrayLike, *, speed: float, yaw_rate: float) -> FloatArray:
        """Poses (x [m], y [m], heading [rad]) at times [s] from the start, shape (n, 3).

        A closed pattern wraps around (sailed again); an open one must not be exceeded.
        """
        t = np.atleast_1d(np.asarray(time, dtype=float))
        d = self._durations(speed, yaw_rate)
        total = float(d.sum())
        if self.closed:
            t = np.mod(t, total)
        elif np.any(t > total * (1.0 + 1e-12)):
            raise ValueError(
                f"ship time too long for the open pattern {self.name!r}: up to "
                f"{float(np.max(t)):g} s, one pass takes {total:g} s"
            )
        bounds = np.cumsum([0.0, *d])
        idx = np.clip(np.searchsorted(bounds, t, side="right") - 1, 0, len(self.paths) - 1)
        out = np.empty((t.size, 3))
        for k, p in enumerate(self.paths):  # a handful of legs, not pings
            sel = idx == k
            if not np.any(sel):
                continue
            dt = np.clip(t[sel] - bounds[k], 0.0, d[k])
            if isinstance(p, Spin):
                out[sel, 0], out[sel, 1] = p.position
                out[sel, 2] = p.start_heading + math.copysign(yaw_rate, p.turn) * dt
            else:
                out[sel] = p.pose_at(np.clip(speed * dt, 0.0, p.length))
        return out

    def poses_at(self, arclength: ArrayLike) -> FloatArray:
        """Poses (x [m], y [m], heading [rad]) at arc lengths [m], shape (n, 3), of a pattern
        without spins (:meth:`poses_at_time` for any)."""
        if any(isinstance(p, Spin) for p in self.paths):
            raise ValueError(f"pattern {self.name!r} turns on the spot: use poses_at_time")
        return self.poses_at_time(arclength, speed=1.0, yaw_rate=1.0)


def _chain(poses: list[tuple[float, float, float]], rho: float) -> list[dubins.DubinsPath]:
    return [
        dubins.shortest_path(a, b, turning_radius=rho)
        for a, b in zip(poses[:-1], poses[1:], strict=True)
    ]


def _box_loop(R: float, rho: float) -> list[tuple[float, float, float]]:
    """Counter-clockwise square of side 2R from (R, 0) heading north, corners of radius rho."""
    h = math.pi / 2
    corners = [(R, R), (-R, R), (-R, -R), (R, -R)]
    out = [(R, 0.0, h)]
    for k, (cx, cy) in enumerate(corners):
        head = h + k * h
        u = (math.cos(head), math.sin(head))
        nxt = (math.cos(head + h), math.sin(head + h))
        out.append((cx - rho * u[0], cy - rho * u[1], head))
        out.append((cx + rho * nxt[0], cy + rho * nxt[1], head + h))
    out.append((R, 0.0, h + 4 * h))
    return out


def _circle_loop(R: float, ccw: bool) -> list[dubins.DubinsPath]:
    sign = 1.0 if ccw else -1.0
    word = "LSL" if ccw else "RSR"
    a = (R, 0.0, sign * math.pi / 2)
    b = (-R, 0.0, -sign * math.pi / 2)
    return [
        dubins.path(a, b, turning_radius=R, word=word),
        dubins.path(b, a, turning_radius=R, word=word),
    ]


def _mirror(poses: list[tuple[float, float, float]]) -> list[tuple[float, float, float]]:
    return [(x, -y, -h) for x, y, h in poses]


def _lines(R: float, angles: list[float]) -> list[tuple[float, float, float]]:
    out = []
    for a in angles:
        for head in (a, a + math.pi):
            u = (math.cos(head), math.sin(head))
            out += [(-R * u[0], -R * u[1], head), (R * u[0], R * u[1], head)]
    return out


# -- the patterns' legs: the entries of usblkit.vocab.CALIBRATION_PATTERNS ------------------
def circle_one_way(radius: float, turning_radius: float) -> list[Leg]:
    """The counter-clockwise circle of radius R around the origin."""
    return list(_circle_loop(radius, True))


def circle_both_ways(radius: float, turning_radius: float) -> list[Leg]:
    """The circle counter-clockwise, a turn, the circle clockwise, a turn back."""
    R, rho = radius, turning_radius
    up, down = (R, 0.0, math.pi / 2), (R, 0.0, -math.pi / 2)
    return [*_circle_loop(R, True), *_chain([up, down], rho), *_circle_loop(R, False),
            *_chain([down, up], rho)]  # fmt: skip


def box_both_ways(radius: float, turning_radius: float) -> list[Leg]:
    """The square of side 2R counter-clockwise, then clockwise (corners rounded by rho)."""
    rho = turning_radius
    loop = _box_loop(radius, rho)
    paths = _chain(loop, rho) + _chain([loop[-1], _mirror(loop)[0]], rho)
    return [*paths, *_chain(_mirror(loop), rho), *_chain([_mirror(loop)[-1], loop[0]], rho)]


def line(radius: float, turning_radius: float) -> list[Leg]:
    """One pass over the origin along x, eastwards (repeated; the way back not logged)."""
    return list(_chain([(-radius, 0.0, 0.0), (radius, 0.0, 0.0)], turning_radius))


def _through(radius: float, turning_radius: float, angles: list[float]) -> list[Leg]:
    ends = _lines(radius, angles)
    return list(_chain([*ends, ends[0]], turning_radius))


def cross(radius: float, turning_radius: float) -> list[Leg]:
    """The lines through the origin along x and y, each sailed both ways."""
    return _through(radius, turning_radius, [0.0, math.pi / 2])


def star(radius: float, turning_radius: float) -> list[Leg]:
    """Four lines through the origin at 45° steps, each sailed both ways."""
    return _through(radius, turning_radius, [k * math.pi / 4 for k in range(4)])


def cloverleaf(radius: float, turning_radius: float) -> list[Leg]:
    """Passes over the origin heading north, west, south and east (2R each), joined by the
    shortest Dubins loops (each in one quadrant: the leaves)."""
    R = radius
    ends = []
    for head in (math.pi / 2, math.pi, -math.pi / 2, 0.0):  # N, W, S, E
        u = (math.cos(head), math.sin(head))
        ends += [(-R * u[0], -R * u[1], head), (R * u[0], R * u[1], head)]
    return list(_chain([*ends, ends[0]], turning_radius))


def box_and_cross(radius: float, turning_radius: float) -> list[Leg]:
    """The square counter-clockwise, then the cross through the origin (each line both ways)."""
    rho = turning_radius
    loop = _box_loop(radius, rho)
    return list(_chain([*loop, *_lines(radius, [0.0, math.pi / 2]), loop[0]], rho))


def spin(radius: float, turning_radius: float) -> list[Leg]:
    """Station R east of the origin, heading north: a full turn counter-clockwise, then one
    clockwise (on the spot: the turning radius does not apply)."""
    at = (radius, 0.0)
    return [Spin(at, math.pi / 2, 2 * math.pi), Spin(at, math.pi / 2 + 2 * math.pi, -2 * math.pi)]


def pattern_track(
    pattern: str,
    *,
    radius: float,
    turning_radius: float = 20.0,
    center: tuple[float, float] = (0.0, 0.0),
) -> PatternTrack:
    """The USV track of a calibration pattern (module docstring).

    Parameters
    ----------
    pattern : str
        A name of :data:`usblkit.vocab.CALIBRATION_PATTERNS` (:data:`PATTERNS`).
    radius : float
        R [m]: circle radius, half side of the box, half length of the lines; > 0.
    turning_radius : float
        The USV's minimum turning radius rho [m], 0 < rho <= R.
    center : tuple of float
        Horizontal centre (east, north) [m].
    """
    R, rho = float(radius), float(turning_radius)
    if not (math.isfinite(R) and R > 0.0):
        raise ValueError(f"radius must be in (0, inf) m; got {R:g}")
    if not (math.isfinite(rho) and 0.0 < rho <= R):
        raise ValueError(f"turning_radius must be in (0, radius = {R:g}] m; got {rho:g}")
    pattern = pattern_name(pattern)
    legs = CALIBRATION_PATTERNS.get(pattern)(R, rho)
    cx, cy = (float(c) for c in center)
    moved = tuple(
        p.moved(cx, cy) if isinstance(p, Spin)
        else dubins.DubinsPath(p.word, p.segment_lengths, p.turning_radius,
                               (p.start[0] + cx, p.start[1] + cy, p.start[2]))
        for p in legs
    )  # fmt: skip
    return PatternTrack(pattern, moved, closed=True)  # the line repeats its one pass


@dataclass(frozen=True)
class VesselMotion:
    """How the USV sails a pattern and moves in the waves.

    Attributes
    ----------
    speed : float
        Speed over ground [m/s], > 0.
    ping_interval : float
        Time between pings [s], > 0.
    antenna_depth : float
        Depth of the GNSS antenna [m] (negative above the water).
    roll_amplitude, pitch_amplitude : float
        Amplitudes of the sinusoidal wave motion [rad].
    roll_period, pitch_period : float
        Periods [s], > 0.
    roll_phase, pitch_phase : float
        Phases at t = 0 [rad].
    yaw_rate : float
        Rate of a turn on the spot (a spin) [rad/s], in (0, 0.175] (10°/s).
    """

    speed: float = 2.0
    ping_interval: float = 2.0
    antenna_depth: float = -1.0
    roll_amplitude: float = math.radians(2.0)
    pitch_amplitude: float = math.radians(1.0)
    roll_period: float = 8.0
    pitch_period: float = 6.3
    roll_phase: float = 0.0
    pitch_phase: float = 1.0
    yaw_rate: float = math.radians(1.0)

    def __post_init__(self) -> None:
        for name in ("speed", "ping_interval", "roll_period", "pitch_period"):
            v = float(getattr(self, name))
            if not (math.isfinite(v) and v > 0.0):
                raise ValueError(f"motion.{name} must be in (0, inf); got {v:g}")
        for name in ("roll_amplitude", "pitch_amplitude"):
            v = float(getattr(self, name))
            if not (math.isfinite(v) and 0.0 <= v <= math.radians(20.0)):
                raise ValueError(f"motion.{name} must be in [0, 0.349] rad; got {v:g}")
        v = float(self.yaw_rate)
        if not (math.isfinite(v) and 0.0 < v <= math.radians(10.0)):
            raise ValueError(f"motion.yaw_rate must be in (0, 0.174533] rad/s; got {v:g}")

    def attitude(self, time: FloatArray, heading: FloatArray) -> FloatArray:
        """True (roll, pitch, heading) [rad] at the ping times, (n, 3)."""
        roll = self.roll_amplitude * np.sin(2 * math.pi * time / self.roll_period + self.roll_phase)
        pitch = self.pitch_amplitude * np.sin(
            2 * math.pi * time / self.pitch_period + self.pitch_phase
        )
        return np.stack([roll, pitch, heading], axis=-1)


@dataclass(frozen=True)
class CalibrationTruth:
    """The installation and water a simulated run is made from.

    Attributes
    ----------
    state : CalibrationState
        True transponder, misalignment, sound-speed scale and lever-arm correction.
    profile : SoundSpeedProfile or None
        The true water; default: the set-up's profile times the true scale (ray-traced).
    """

    state: CalibrationState
    profile: SoundSpeedProfile | None = field(default=None)


def _ping_times(track: PatternTrack, motion: VesselMotion, ship_time: float | None) -> FloatArray:
    one = track.duration(speed=motion.speed, yaw_rate=motion.yaw_rate)
    T = one if ship_time is None else float(ship_time)
    if not (math.isfinite(T) and T > 0.0):
        raise ValueError(f"ship_time must be in (0, inf) s; got {T:g}")
    return np.arange(0.0, T - 1e-9, motion.ping_interval)


def simulate_run(
    track: PatternTrack,
    *,
    truth: CalibrationTruth,
    setup: RunSetup,
    motion: VesselMotion | None = None,
    ship_time: float | None = None,
    rng: np.random.Generator | None = None,
) -> CalibrationRecords:
    """Simulate the calibration records of sailing ``track`` (module docstring).

    Parameters
    ----------
    track : PatternTrack
    truth : CalibrationTruth
    setup : RunSetup
        What the processor believes (profile, nominal lever arm) and the noise levels drawn.
    motion : VesselMotion, optional
    ship_time : float, optional
        Duration [s] (default: one cycle of the pattern).
    rng : numpy.random.Generator, optional
        Source of the noise; ``None`` gives noise-free records (for a bound).

    Returns
    -------
    CalibrationRecords
        Reported antenna and attitude (noisy), measured phases and travel times.
    """
    mo = motion or VesselMotion()
    t = _ping_times(track, mo, ship_time)
    poses = track.poses_at_time(t, speed=mo.speed, yaw_rate=mo.yaw_rate)
    att = mo.attitude(t, np.unwrap(poses[:, 2]))
    ant = np.column_stack([poses[:, :2], np.full(t.size, mo.antenna_depth)])
    st = truth.state
    scale = st.sound_speed_scale
    water = truth.profile or SoundSpeedProfile(
        depth=setup.profile.depth, speed=setup.profile.speed * scale,
        name=setup.profile.name if scale == 1.0 else f"{setup.profile.name} x {scale:g}",
    )  # fmt: skip
    lever = np.asarray(setup.lever_arm) + np.asarray(st.lever_arm_correction)
    with transponder_named():
        m = usbl.sea_measurements(
            ant, np.array([st.transponder]), array=setup.array, profile=water,
            attitude=usbl.Attitude(roll=att[:, 0], pitch=att[:, 1], heading=att[:, 2]),
            installation=usbl.Installation(misalignment=st.misalignment, lever_arm=tuple(lever)),
        )  # fmt: skip
    dphi, T = m.phase_differences[:, 0], m.travel_time[:, 0]
    if rng is not None:
        n = setup.noise
        # draws in a fixed order: phases, times, attitude, antenna
        dphi = dphi + n.phase * rng.standard_normal(dphi.shape)
        T = T + n.travel_time * rng.standard_normal(T.shape)
        sd_att = np.array([n.roll_pitch, n.roll_pitch, n.heading])
        att = att + sd_att * rng.standard_normal(att.shape)
        sd_ant = np.array([n.gnss_horizontal, n.gnss_horizontal, n.gnss_vertical])
        ant = ant + sd_ant * rng.standard_normal(ant.shape)
    return CalibrationRecords(
        time=t, antenna=ant, attitude=att, phase_differences=dphi, travel_time=T, setup=setup
    )


@dataclass(frozen=True)
class PatternBound:
    """The CRLB a pattern gives (:func:`pattern_bound`).

    Attributes
    ----------
    pattern : str
    names : tuple of str
        The unknowns.
    crlb : ndarray, (p, p)
        Inverse Fisher information (NaN when rank-deficient).
    observability : Observability
    n_pings : int
    ship_time : float
        [s].
    track_length : float
        One cycle of the pattern [m].
    farthest : float
        Largest horizontal distance of the GNSS antenna from the transponder [m].
    information : ndarray, (p, p), optional
        The Fisher information whose inverse is ``crlb``.
    """

    pattern: str
    names: tuple[str, ...]
    crlb: FloatArray
    observability: Observability
    n_pings: int
    ship_time: float
    track_length: float
    farthest: float
    information: FloatArray | None = None

    @property
    def bounds(self) -> ObservableBounds:
        """What the pattern bounds: each parameter's CRLB 1σ, rank-deficient or not, and the
        unseen combinations in words (:func:`usblkit.calibration.model.observable_bounds`)."""
        if self.information is None:
            raise ValueError("this PatternBound carries no Fisher information")
        return observable_bounds(self.information, self.names, rtol=self.observability.rtol)

    @property
    def sigma(self) -> FloatArray:
        """CRLB 1σ per unknown; infinite for a parameter in an unseen combination (the others
        keep their bound when the pattern is rank-deficient: :attr:`bounds`)."""
        if self.information is not None:
            return self.bounds.sigma
        s = np.sqrt(np.abs(np.diag(self.crlb)))
        if not self.observability.full_rank:
            seen = {n for g in self.observability.unobservable for n in g}
            s = np.array([math.inf if n in seen else math.nan for n in self.names])
        return s


def pattern_bound(
    pattern: str,
    *,
    radius: float,
    truth: CalibrationState,
    setup: RunSetup,
    unknowns: Unknowns,
    motion: VesselMotion | None = None,
    ship_time: float | None = None,
    turning_radius: float = 20.0,
) -> PatternBound:
    """The CRLB of the calibration parameters for a pattern around the true transponder.

    Noise-free records of the pattern (:func:`simulate_run` with ``rng=None``), the Fisher
    information of :func:`usblkit.calibration.model.fisher_information` at the truth, its rank,
    and its inverse when full rank.
    """
    track = pattern_track(
        pattern, radius=radius, turning_radius=turning_radius, center=truth.transponder[:2]
    )
    mo = motion or VesselMotion()
    rec = simulate_run(
        track, truth=CalibrationTruth(truth), setup=setup, motion=mo, ship_time=ship_time
    )
    J = fisher_information(rec, truth, unknowns)
    obs = observability(J, unknowns.names)
    crlb = np.asarray(np.linalg.inv(J) if obs.full_rank else np.full(J.shape, np.nan), dtype=float)
    return PatternBound(
        pattern=track.name,
        names=unknowns.names,
        crlb=crlb,
        observability=obs,
        n_pings=rec.n_pings,
        ship_time=float(rec.time[-1] + mo.ping_interval),
        track_length=track.length,
        farthest=float(np.max(np.hypot(*(rec.antenna[:, :2] - truth.transponder[:2]).T))),
        information=np.asarray(J, dtype=float),
    )


def compare_patterns(
    patterns: tuple[str, ...],
    *,
    radius: float,
    truth: CalibrationState,
    setup: RunSetup,
    unknowns: Unknowns,
    ship_time: float,
    motion: VesselMotion | None = None,
    turning_radius: float = 20.0,
) -> list[PatternBound]:
    """:func:`pattern_bound` of each pattern for the same ship time [s]."""
    mo = motion or VesselMotion()
    return [
        pattern_bound(
            p,
            radius=radius,
            truth=truth,
            setup=setup,
            unknowns=unknowns,
            motion=mo,
            ship_time=ship_time,
            turning_radius=turning_radius,
        )  # fmt: skip
        for p in patterns
    ]
