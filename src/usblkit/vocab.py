"""The package's vocabulary: every enumerated choice, defined once.

Scenario rules, CLI options (``click.Choice``) and the models import these instead of keeping
their own copies of the lists. Each ``Literal`` type has its tuple of values next to it, in the
order shown to users; :func:`check_choice` gives the one error message all layers use.

The extension points that read files are registries (:class:`usblkit.registry.Registry`):
:data:`PROFILE_SOURCES` (and the file layouts :data:`PROFILE_FILES`), :data:`LOG_FORMATS` and
:data:`EXPORT_FORMATS`; so are the models of the Monte Carlo, :data:`ESTIMATOR_MODELS`
(:data:`ESTIMATORS` and :data:`TRIAL_MODELS` are live views of its names). Their entries name
the implementing functions by :class:`~usblkit.registry.Ref` (imported on first use), so the
CLI derives its choices and help texts from them at start-up without importing NumPy; the
readers and writers dispatch through them. A new entry is one ``add`` call (docs/architecture.md,
"How to add a ...").

The calibration patterns are a registry too, :data:`CALIBRATION_PATTERNS` (the vessel's
tracks around a seabed transponder, :mod:`usblkit.calibration.patterns`).

The guidance and formation policies are open registries (:mod:`usblkit.policy_registry`):
:data:`GUIDANCES` and :data:`FORMATION_POLICIES` are live views of their names.

Imports only the standard library (import-linter: models, scenario and CLI all depend on it).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal, get_args

from usblkit.policy_registry import FORMATION_POLICY_REGISTRY, GUIDANCE_REGISTRY
from usblkit.registry import Ref, Registry

__all__ = [
    "ARRIVALS",
    "Arrival",
    "CALIBRATION_PATTERNS",
    "CALIBRATION_PATTERN_ALIASES",
    "DEPTH_MODES",
    "ESTIMATORS",
    "ESTIMATOR_MODELS",
    "EXPORT_FORMATS",
    "LOG_FORMATS",
    "PROFILE_FILES",
    "PROFILE_SOURCES",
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
    "PlannerMode",
    "PlannerSearch",
    "RayModel",
    "RmPolicy",
    "SigmaModel",
    "TrialModel",
    "ExportFormat",
    "LogFormat",
    "MonteCarloModel",
    "ProfileFile",
    "ProfileSource",
    "check_choice",
    "export_suffixes",
    "profile_help",
    "profile_spellings",
    "line_log_formats",
    "readable_log_formats",
    "stream_log_formats",
    "writable_log_formats",
]


@dataclass(frozen=True)
class MonteCarloModel:
    """A model of the Monte Carlo driver (:func:`usblkit.montecarlo.run_trials`).

    Attributes
    ----------
    model : EstimatorModel or Ref
        What it draws, its compiled kernels and its bound
        (:class:`usblkit.montecarlo.EstimatorModel`).
    at_sea : bool
        False: an estimator of phase (and timing) noise only, a choice of the scenario's
        ``[montecarlo] estimator`` and of ``--estimator`` (:data:`ESTIMATORS`). True: it also
        reads the at-sea nuisances of a :class:`usblkit.usbl.MeasurementNoise` and a
        :class:`usblkit.montecarlo.SeaSetup` (a model of ``run_trials`` only).
    """

    model: Any
    at_sea: bool = False


#: The models of the Monte Carlo by name (``run_trials(estimator=...)``): the paper's position
#: estimators (§4.2) and the at-sea fix (attitude, installation, refraction; beyond the paper)
#: with a ray-traced or a straight-ray processor. A new model is one ``add`` call
#: (docs/architecture.md, "How to add an estimator").
ESTIMATOR_MODELS: Registry[MonteCarloModel] = Registry("estimator")
ESTIMATOR_MODELS.add(
    "known-depth",
    MonteCarloModel(Ref("usblkit.montecarlo.estimators:KNOWN_DEPTH")),
    description="horizontal fix from the phases and the known depth",
)
ESTIMATOR_MODELS.add(
    "range",
    MonteCarloModel(Ref("usblkit.montecarlo.estimators:RANGE")),
    description="fix from the phases and the measured slant range",
)
ESTIMATOR_MODELS.add(
    "shared-offset",
    MonteCarloModel(Ref("usblkit.montecarlo.estimators:SHARED_OFFSET")),
    description="Gauss-Newton ML fix of the offset shared by all AUVs",
)
ESTIMATOR_MODELS.add(
    "sea-ray-traced",
    MonteCarloModel(Ref("usblkit.montecarlo.estimators:SEA_RAY_TRACED"), at_sea=True),
    description="3-D fix at sea, rays traced through the sound-speed profile",
)
ESTIMATOR_MODELS.add(
    "sea-straight",
    MonteCarloModel(Ref("usblkit.montecarlo.estimators:SEA_STRAIGHT"), at_sea=True),
    description="3-D fix at sea, straight rays at the array's sound speed",
)

#: A name of :data:`ESTIMATOR_MODELS` (every model of the Monte Carlo driver).
TrialModel = str
#: The names of :data:`ESTIMATOR_MODELS`, read live.
TRIAL_MODELS: Sequence[str] = ESTIMATOR_MODELS.view()

#: A position estimator: a model of :data:`ESTIMATOR_MODELS` that is not at sea.
Estimator = str
#: The estimators of :data:`ESTIMATOR_MODELS` (the scenario's and the CLI's choices), read live.
ESTIMATORS: Sequence[str] = ESTIMATOR_MODELS.view(where=lambda e: not _value(e).at_sea)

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

#: USV guidance of a mission (docs/guidance.md): the names of the guidance registry (the
#: paper's tours, station keeping at the summed-FIM optimum, information seeking, and any
#: policy registered since), read live.
GUIDANCES: Sequence[str] = GUIDANCE_REGISTRY.view()

#: The formation's side of the loop: the names of the formation-policy registry (fixed
#: task-point bearings, or rotated toward the optimal formation for the USV's position).
FORMATION_POLICIES: Sequence[str] = FORMATION_POLICY_REGISTRY.view()

#: AUV depth in the Fisher information: known (depth sensor) or estimated.
DepthMode = Literal["known", "unknown"]
DEPTH_MODES: tuple[DepthMode, ...] = get_args(DepthMode)

#: Ray model of a processor at sea: rays traced through the sound-speed profile, or straight
#: lines at the sound speed of the array (the paper's model).
RayModel = Literal["ray-traced", "straight"]
RAY_MODELS: tuple[RayModel, ...] = get_args(RayModel)


@dataclass(frozen=True)
class Arrival:
    """Which eigenray a USBL processor measures (``SoundSpeedProfile.arrival``).

    Attributes
    ----------
    ray : callable or Ref
        ``ray(profile, *, source_depth, receiver_depth, horizontal_distance, speed_offset)
        -> usblkit.ocean.Eigenray``: the forward model's ray (status SHADOW where none).
    follows_turns : bool
        Whether the inverse (:func:`usblkit.ocean.ray_endpoint_at_time`) follows the ray
        through turning points and reflections (True), or stops at the first (False).
    """

    ray: Any
    follows_turns: bool


#: The arrival a USBL detector locks onto (``[environment] arrival``): the earliest eigenray,
#: or the direct ray only (the model before turned and reflected rays were traced). A new
#: choice is one ``add`` call (docs/architecture.md).
ARRIVALS: Registry[Arrival] = Registry("arrival")
ARRIVALS.add(
    "first",
    Arrival(Ref("usblkit.ocean:first_arrival"), follows_turns=True),
    description="the earliest eigenray: direct, turned or reflected",
)
ARRIVALS.add(
    "direct",
    Arrival(Ref("usblkit.ocean:eigenray"), follows_turns=False),
    description="the direct ray only, a shadow zone where it does not reach",
)


@dataclass(frozen=True)
class ProfileSource:
    """A named sound-speed profile of :func:`usblkit.profiles.load_profile`.

    Attributes
    ----------
    loader : callable or Ref
        ``loader(argument: str) -> SoundSpeedProfile``; ``argument`` is ``""`` for a source
        without one, else the text after ``"<name>-"`` (``isovelocity-1500``: ``"1500"``).
    argument : str
        What the argument is, for help texts (``"speed m/s"``); ``""``: the name alone.
    """

    loader: Any
    argument: str = ""

    def spelling(self, name: str) -> str:
        """How a user writes it: ``munk``, ``isovelocity-<speed m/s>``."""
        return f"{name}-<{self.argument}>" if self.argument else name


#: Sound-speed profiles by name (``[environment].sound_speed_profile``,
#: ``--sound-speed-profile``); a value that is none of them is read as a CSV file.
PROFILE_SOURCES: Registry[ProfileSource] = Registry("sound-speed profile")
PROFILE_SOURCES.add(
    "munk",
    ProfileSource(Ref("usblkit.profiles:munk_source")),
    description="Munk's canonical deep-water profile, 0-5000 m",
)
PROFILE_SOURCES.add(
    "baltic-ctd",
    ProfileSource(Ref("usblkit.profiles:baltic_ctd_source")),
    description="a shallow Baltic CTD cast shipped with usblkit",
)
PROFILE_SOURCES.add(
    "isovelocity",
    ProfileSource(Ref("usblkit.profiles:isovelocity_source"), argument="speed m/s"),
    description="one sound speed at every depth",
)


@dataclass(frozen=True)
class ProfileFile:
    """A CSV layout of sound-speed profile files (:func:`usblkit.profiles.load_profile`).

    Attributes
    ----------
    parser : callable or Ref
        ``parser(text, *, source, name) -> SoundSpeedProfile``.
    marker : str
        Text that identifies the layout (a column name); ``""``: any file (the last resort).
    describe : callable, Ref or None
        ``describe(text, *, source) -> [(label, value), ...]``: what was read and done, for
        ``usblkit profile show`` (None: the profile's depth and speed range only).
    """

    parser: Any
    marker: str = ""
    describe: Any = None


#: The CSV layouts a profile file may have, tried in order (those without a marker last): the
#: first whose marker is in the file reads it.
PROFILE_FILES: Registry[ProfileFile] = Registry("sound-speed profile file")
PROFILE_FILES.add(
    "ctd",
    ProfileFile(Ref("usblkit.profiles:parse_ctd_csv"), marker="temperature_degC"),
    description="a CTD cast of temperature and salinity",
)
PROFILE_FILES.add(
    "cnv",
    ProfileFile(
        Ref("usblkit.profiles:parse_cnv"), marker="*END*",
        describe=Ref("usblkit.profiles:describe_cnv"),
    ),
    description="a Sea-Bird .cnv cast (downcast, reversals removed, 1 dbar bins)",
)  # fmt: skip
PROFILE_FILES.add(
    "table",
    ProfileFile(Ref("usblkit.profiles:parse_profile_csv")),
    description="a depth/speed table",
)


def profile_spellings() -> tuple[str, ...]:
    """How the registered sources are written (``munk``, ``isovelocity-<speed m/s>``, ...)."""
    return tuple(PROFILE_SOURCES.get(n).spelling(n) for n in PROFILE_SOURCES)


def profile_help() -> str:
    """``munk, baltic-ctd, isovelocity-<speed m/s> or a CSV file (a CTD cast ..., or ...)``."""
    files = ", or ".join(PROFILE_FILES.entry(n).description for n in PROFILE_FILES)
    return f"{', '.join(profile_spellings())} or a CSV file ({files})"


@dataclass(frozen=True)
class LogFormat:
    """A field-log format: how it is read (``usblkit track``) and written (``simulate``).

    Attributes
    ----------
    reader : callable, Ref or None
        ``reader(lines, *, clock_offset) -> usblkit.formats.fieldlog.FieldLog``; None: not read.
    writer : callable, Ref or None
        ``writer(fix, context) -> (time, line)``: the line of one
        :class:`usblkit.formats.logwriter.LoggedFix` and when it is logged [s]
        (:class:`~usblkit.formats.logwriter.LogContext`: clock and names); None: not written.
    file_name : str
        The file a simulated log is written to (``""`` when not written).
    target : str
        The transponder's name in the log, a format string of ``address`` (``B{address:02d}``).
    line : callable, Ref or None
        A line reader (:mod:`usblkit.formats.sentences`): ``line(fields, source) -> record``
        for an NMEA sentence (the fields after the address), ``line(text, source)`` for a
        device's own line; None: not a line format.
    sentence : str
        The keys the line reader is dispatched on, ``|``-separated: the sentence formatter
        after any talker (``GGA``), a proprietary address (``PSIMSSB``) or a device line's
        first word (``USBLLONG``).
    nmea : bool
        Whether the line is an NMEA 0183 sentence (``$``, fields, checksum).
    checksum : str
        ``"required"`` or ``"optional"`` (accepted when absent or empty, rejected when wrong).
    source : str
        The document the format is read from.
    stream : bool
        A log of lines that ``usblkit live`` also reads as a stream, line by line
        (:class:`usblkit.formats.fieldlog.LineReader`).
    """

    reader: Any = None
    writer: Any = None
    file_name: str = ""
    target: str = "{address}"
    line: Any = None
    sentence: str = ""
    nmea: bool = True
    checksum: str = "required"
    source: str = ""
    stream: bool = False


#: Field-log formats: ``usblkit track --format`` reads those with a reader, ``usblkit simulate
#: --log-format`` writes those with a writer.
LOG_FORMATS: Registry[LogFormat] = Registry("log format")
LOG_FORMATS.add(
    "nmea",
    LogFormat(
        reader=Ref("usblkit.formats.fieldlog:read_nmea"),
        writer=Ref("usblkit.formats.logwriter:nmea_fix_line"),
        file_name="mission.nmea",
        target="B{address:02d}",
        stream=True,
    ),
    description="NMEA 0183: GGA/RMC, HDT/THS and $PSIMSSB fixes",
)
LOG_FORMATS.add(
    "evologics",
    LogFormat(
        reader=Ref("usblkit.formats.fieldlog:read_evologics"),
        writer=Ref("usblkit.formats.logwriter:evologics_fix_line"),
        file_name="mission_evologics.log",
        stream=True,
    ),
    description="EvoLogics S2C USBLLONG fixes mixed with NMEA GNSS and heading",
)
LOG_FORMATS.add(
    "csv",
    LogFormat(reader=Ref("usblkit.formats.fieldlog:read_csv")),
    description="a table of fixes, one per row",
)
LOG_FORMATS.add(
    "recording",
    LogFormat(reader=Ref("usblkit.formats.recording:read_recording")),
    description="a raw recording of usblkit live: each line with its receive time and input",
)


_NMEA_DOC = "NMEA 0183 v4.10"
for _key, _desc in (
    ("GGA", "GNSS fix: time of day, latitude, longitude, quality (any talker)"),
    ("RMC", "GNSS fix with status and date (any talker)"),
    ("HDT", "true heading (any talker)"),
    ("THS", "true heading and mode (any talker)"),
    ("VTG", "course and speed over ground (any talker; read, not used by track)"),
):
    LOG_FORMATS.add(
        _key.lower(),
        LogFormat(line=Ref(f"usblkit.formats.sentences:{_key.lower()}"), sentence=_key,
                  source=_NMEA_DOC),
        description=f"$--{_key}: {_desc}",
    )  # fmt: skip
LOG_FORMATS.add(
    "psimssb",
    LogFormat(
        line=Ref("usblkit.formats.sentences:psimssb"),
        sentence="PSIMSSB",
        checksum="optional",
        source="Kongsberg HiPAP/HPR NMEA 0183 sentences, doc. 850-160045",
    ),
    description="$PSIMSSB: Kongsberg HiPAP/HPR USBL fix, C/U/P coordinates, M/F filter",
)
LOG_FORMATS.add(
    "psonlld",
    LogFormat(
        line=Ref("usblkit.formats.sentences:psonlld"),
        sentence="PSONLLD",
        source="Sonardyne Ranger 2 LLD telegram",
    ),
    description="$PSONLLD: Sonardyne Ranger 2 beacon latitude, longitude, depth, error ellipse",
)
LOG_FORMATS.add(
    "ptsag",
    LogFormat(
        line=Ref("usblkit.formats.sentences:ptsag"),
        sentence="PTSAG",
        source="iXblue GAPS User Guide MU-GAPS-AN-005-H, DATA STANDARD protocol",
    ),
    description="$PTSAG: iXblue GAPS transponder latitude, longitude, depth (0: the ship)",
)
LOG_FORMATS.add(
    "usbllong",
    LogFormat(
        line=Ref("usblkit.formats.sentences:usbl_notification"),
        sentence="USBLLONG|USBLANGLES",
        nmea=False,
        source="EvoLogics S2C Communication Protocol Guide (AT notifications)",
    ),
    description="USBLLONG/USBLANGLES: EvoLogics S2C USBL notifications, bare or +++AT framed",
)


def line_log_formats() -> tuple[str, ...]:
    """The log formats with a line reader (the sentences every text log is read with)."""
    return tuple(e.name for e in LOG_FORMATS.entries() if _value(e).line is not None)


def stream_log_formats() -> tuple[str, ...]:
    """The log formats ``usblkit live`` reads as streams (``--format``, ``#format=``)."""
    return tuple(e.name for e in LOG_FORMATS.entries() if _value(e).stream)


def readable_log_formats() -> tuple[str, ...]:
    """The log formats with a reader, in order."""
    return tuple(e.name for e in LOG_FORMATS.entries() if _value(e).reader is not None)


def writable_log_formats() -> tuple[str, ...]:
    """The log formats with a writer, in order."""
    return tuple(e.name for e in LOG_FORMATS.entries() if _value(e).writer is not None)


def _value(entry: Any) -> Any:
    return entry.value.load() if isinstance(entry.value, Ref) else entry.value


@dataclass(frozen=True)
class ExportFormat:
    """A file format of a planned route (``usblkit plan --export FILE``).

    Attributes
    ----------
    writer : callable or Ref
        ``writer(export: usblkit.formats.exports.RouteExport) -> str``.
    suffixes : tuple of str
        File suffixes that select it (lower case, with the dot).
    """

    writer: Any
    suffixes: tuple[str, ...]


#: Route export formats, chosen by the file suffix of ``usblkit plan --export``.
EXPORT_FORMATS: Registry[ExportFormat] = Registry("route export format")
EXPORT_FORMATS.add(
    "qgc-plan",
    ExportFormat(Ref("usblkit.formats.exports:qgc_plan_text"), (".plan",)),
    description="QGroundControl mission",
)
EXPORT_FORMATS.add(
    "qgc-wpl",
    ExportFormat(Ref("usblkit.formats.exports:qgc_wpl_text"), (".waypoints", ".txt")),
    description="QGC WPL 110 waypoint list",
)
EXPORT_FORMATS.add(
    "geojson",
    ExportFormat(Ref("usblkit.formats.exports:geojson_text"), (".geojson",)),
    description="GeoJSON layers, RFC 7946",
)
EXPORT_FORMATS.add(
    "kml",
    ExportFormat(Ref("usblkit.formats.exports:kml_text"), (".kml",)),
    description="KML 2.2 layers",
)


#: Calibration patterns (``usblkit.calibration.pattern_track``, ``usblkit calibrate --plan``):
#: name -> ``legs(radius [m], turning_radius [m])``, the vessel's legs (Dubins paths and spins)
#: around a transponder at the origin. A new pattern is one ``add`` call.
CALIBRATION_PATTERNS: Registry[Any] = Registry("calibration pattern")
CALIBRATION_PATTERNS.add(
    "circle-both-ways",
    Ref("usblkit.calibration.patterns:circle_both_ways"),
    description="circle of radius R counter-clockwise, then clockwise",
)
CALIBRATION_PATTERNS.add(
    "circle-one-way",
    Ref("usblkit.calibration.patterns:circle_one_way"),
    description="circle of radius R counter-clockwise only",
)
CALIBRATION_PATTERNS.add(
    "box-both-ways",
    Ref("usblkit.calibration.patterns:box_both_ways"),
    description="square of side 2R counter-clockwise, then clockwise",
)
CALIBRATION_PATTERNS.add(
    "cross",
    Ref("usblkit.calibration.patterns:cross"),
    description="two lines through the transponder (east, north), each both ways",
)
CALIBRATION_PATTERNS.add(
    "star",
    Ref("usblkit.calibration.patterns:star"),
    description="four lines through the transponder at 45° steps, each both ways",
)
CALIBRATION_PATTERNS.add(
    "line-one-way",
    Ref("usblkit.calibration.patterns:line"),
    description="one pass over the transponder, always eastwards",
)
CALIBRATION_PATTERNS.add(
    "cloverleaf",
    Ref("usblkit.calibration.patterns:cloverleaf"),
    description="four passes over the transponder, heading N, W, S and E, joined by loops",
)
CALIBRATION_PATTERNS.add(
    "box-and-cross",
    Ref("usblkit.calibration.patterns:box_and_cross"),
    description="square of side 2R counter-clockwise, then the two crossing lines both ways",
)
CALIBRATION_PATTERNS.add(
    "spin",
    Ref("usblkit.calibration.patterns:spin"),
    description="holding station R east of the transponder, a full turn each way",
)

#: The calibration patterns' former names, still accepted by ``pattern_track`` and
#: ``calibrate --plan`` and shown nowhere (the patterns are named by what they are).
CALIBRATION_PATTERN_ALIASES = {
    "circle": "circle-both-ways",
    "circle-ccw": "circle-one-way",
    "box": "box-both-ways",
    "line": "line-one-way",
}


def export_suffixes() -> dict[str, str]:
    """File suffix -> route export format, in registry order."""
    return {suffix: e.name for e in EXPORT_FORMATS.entries() for suffix in _value(e).suffixes}


def check_choice(name: str, value: Any, choices: Sequence[str]) -> None:
    """Raise ``ValueError`` naming ``name``, ``value`` and the allowed ``choices``."""
    if value not in choices:
        raise ValueError(f"{name} must be one of {', '.join(map(repr, choices))}; got {value!r}")
