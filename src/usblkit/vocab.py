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
        reads the at-sea nuisances of a :class:`usblkit.fisher.SeaNoise` and a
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
    """

    parser: Any
    marker: str = ""


#: The CSV layouts a profile file may have, tried in order (those without a marker last): the
#: first whose marker is in the file reads it.
PROFILE_FILES: Registry[ProfileFile] = Registry("sound-speed profile file")
PROFILE_FILES.add(
    "ctd",
    ProfileFile(Ref("usblkit.profiles:parse_ctd_csv"), marker="temperature_degC"),
    description="a CTD cast of temperature and salinity",
)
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
    ),
    description="NMEA 0183: GGA/RMC, HDT/THS and $PSIMSSB fixes",
)
LOG_FORMATS.add(
    "evologics",
    LogFormat(
        reader=Ref("usblkit.formats.fieldlog:read_evologics"),
        writer=Ref("usblkit.formats.logwriter:evologics_fix_line"),
        file_name="mission_evologics.log",
    ),
    description="EvoLogics S2C USBLLONG fixes mixed with NMEA GNSS and heading",
)
LOG_FORMATS.add(
    "csv",
    LogFormat(reader=Ref("usblkit.formats.fieldlog:read_csv")),
    description="a table of fixes, one per row",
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


def export_suffixes() -> dict[str, str]:
    """File suffix -> route export format, in registry order."""
    return {suffix: e.name for e in EXPORT_FORMATS.entries() for suffix in _value(e).suffixes}


def check_choice(name: str, value: Any, choices: Sequence[str]) -> None:
    """Raise ``ValueError`` naming ``name``, ``value`` and the allowed ``choices``."""
    if value not in choices:
        raise ValueError(f"{name} must be one of {', '.join(map(repr, choices))}; got {value!r}")
