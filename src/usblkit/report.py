"""Reports of a reproduction run: results.json, provenance.json, report.md and report.html.

A report is a sequence of :class:`FigureEntry` (files, caption, the paper's claim next to what
we find, a verdict, named quantities and tables), grouped into sections by
:attr:`FigureEntry.section`, plus notes at the top and the errata table. Any stage list (the
paper's figures in :mod:`usblkit.reproduce`, later ones) plugs in by returning entries; nothing
here knows a figure by name.

Text may contain inline maths between dollar signs (``$\\lg\\det J_m$``, LaTeX): the HTML page
renders it as MathML (``latex2mathml``; Chromium and Firefox render MathML natively, so the
page stays one offline file), the Markdown keeps the dollars (GitHub renders them). The HTML
page is self-contained: CSS inline, every PNG embedded as a data URI (the SVGs are linked).
"""

from __future__ import annotations

import base64
import html
import json
import math
import platform
import re
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from usblkit import __version__
from usblkit._lock import dependency_versions, lock_record

if TYPE_CHECKING:
    from usblkit.scenario import Scenario

__all__ = [
    "ERRATA",
    "Claim",
    "Erratum",
    "FigureEntry",
    "Note",
    "Quantity",
    "Report",
    "Table",
    "fmt",
    "provenance",
    "write_html",
    "write_markdown",
]

#: A verdict on a claim of the paper: "degenerate" is a claim about an optimum over a quantity
#: that has no effect at all (every value is optimal).
VERDICTS = ("confirmed", "corrected", "refuted", "degenerate", "new")


def provenance(scenario: Scenario | None, *, seed: int | None, command: str) -> dict[str, Any]:
    """What made an output: package version, scenario content, seed, time, platform, libraries.

    ``versions`` holds the installed version of each declared dependency; ``lock`` says which
    dependency lock (``requirements/lock.txt`` of the checkout, by SHA-256) the installation
    matches, or ``"none"`` for an install from a wheel (see :func:`usblkit._lock.lock_record`).
    """
    return {
        "package": "usblkit",
        "version": __version__,
        "command": command,
        "argv": sys.argv[1:],
        "seed": seed,
        "scenario_name": scenario.name if scenario else None,
        "scenario_source": scenario.source if scenario else None,
        "scenario": scenario.to_dict() if scenario else None,
        "created_utc": datetime.now(UTC).isoformat(timespec="seconds"),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "versions": dependency_versions(),
        "lock": lock_record(),
    }


# ------------------------------------------------------------------------------------------
# Numbers as text
# ------------------------------------------------------------------------------------------


def fmt(value: Any, sig: int = 4) -> str:
    """A number with ``sig`` significant figures, as report text.

    Integers print in full; a float prints in ``g`` format, with an exponent written as
    ``$a \\times 10^{b}$`` (inline maths); NaN as an em dash. Sequences are joined by commas.
    """
    if isinstance(value, bool | str):
        return str(value)
    if isinstance(value, int | np.integer):
        return str(int(value))
    if isinstance(value, Sequence | np.ndarray):
        return ", ".join(fmt(v, sig) for v in value)
    x = float(value)
    if math.isnan(x):
        return "—"
    text = f"{x:.{sig}g}"
    if "e" in text:
        mant, exp = text.split("e")
        return f"${mant} \\times 10^{{{int(exp)}}}$"
    return text


# ------------------------------------------------------------------------------------------
# Content
# ------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Erratum:
    """One departure from the printed paper and how it was checked."""

    where: str
    printed: str
    corrected: str
    check: str


ERRATA: tuple[Erratum, ...] = (
    Erratum(
        "Eq. (2)",
        r"$\mathrm{TL} = \omega(f)\, l/10^3 + \lg(l^2)$",
        r"$\mathrm{TL} = 10 k \lg l + \alpha(f)\, l/1000$, $k = 2$",
        r"dB are $10\lg$: $\lg(l^2)$ is a factor 10 short of spherical spreading",
    ),
    Erratum(
        "Eq. (9)",
        r"$r_c = \mathrm{arg\,max}_l \{\mathrm{EM}(l, f) \ge 0\}$",
        r"$r_c = \sup\{l : \mathrm{EM}(l) \ge 0\} = W(a g e^{g T})/(a g)$",
        r"EM decreases strictly; the closed form equals a brentq root to $10^{-12}$",
    ),
    Erratum(
        "§4",
        "source level of the sonar is TL = 500 dB",
        "SL = 500 dB (kept to reproduce); 190 dB is realistic",
        r"500 dB re 1 µPa is 310 dB above a realistic 190 dB source: $10^{31}$ in intensity "
        r"($10^{15.5}$ in pressure)",
    ),
    Erratum(
        "Eq. (12)",
        r"$S^2 = \sqrt{x^2 + y^2 + z^2}$",
        r"$S = \sqrt{x^2 + y^2 + z^2}$",
        "definition of the slant range",
    ),
    Erratum(
        "Eqs. (25)-(26)",
        r"$uv$ entries of $\partial h/\partial X$ with the wrong sign",
        r"$H_k = -(K/S^3)(S^2 I - q q^\mathsf{T})$",
        r"central finite differences to $10^{-9}$",
    ),
    Erratum(
        "Eq. (27)",
        r"$J_{xy} \propto (S^2 + z^2)^2 u v$",
        r"$J_{xy} = -K^2 (S^2 + z^2) u v / (\sigma^2 S^6)$",
        "finite differences, sympy",
    ),
    Erratum(
        "Eq. (28)",
        r"line 1: diagonal without the $(1 \pm \cos 2\varphi)/2$ factor; both lines: "
        "off-diagonal sign",
        r"$J_m = \sum_k \frac{K^2}{\sigma^2 S_k^2}[I - (1 - s_k)\hat u_k \hat u_k^\mathsf{T}]$ "
        "(line 2's diagonal is right)",
        r"finite differences; the sign does not change $\det J$",
    ),
    Erratum(
        "Eq. (32) line 2",
        r"$(\sum s_k/S_k^2) + \sum_{i<j}(\dots)\sin^2\alpha + (\dots)\cos^2\alpha$ outside the sum",
        r"$\sum s_k/S_k^4$ with the $\cos^2\alpha$ bracket inside $\sum_{i<j}$ (two typos; "
        "line 1 is right)",
        "both lines evaluated against the det of the finite-difference FIM",
    ),
    Erratum(
        "Eq. (33)",
        r"$3m \sin^4\gamma/S^4 + (\sin^4\gamma + 1)^2 F/S^4$",
        r"$\det J_m = (K^2/\sigma^2)^2 S_0^{-4}[m^2 s + (1 - s)^2 F]$, $s = \sin^4\gamma$",
        r"numerical det of the summed FIM ($3m = m^2$ only for $m = 3$)",
    ),
    Erratum(
        "§3.3, Fig. 5(c)/(d), Fig. 9",
        r"$m = 4$ optimum depends on $\theta$ (best at 90°)",
        r"with $\alpha_{12} = \alpha_{34} = 90°$, $F \equiv 4$ for every $\theta$: "
        r"$\det J_4$ does not depend on $\theta$",
        r"$F = m^2/4 - |\sum_k e^{2i\varphi_k}|^2/4$; $e^{2i\varphi_1} + e^{2i\varphi_2} = 0$ "
        r"for $\varphi_2 = \varphi_1 + 90°$",
    ),
    Erratum(
        "§3.4",
        r"$r_m = \mathrm{arg\,max} \det J_m$ over horizontal distance",
        r"$r_m = 0$ for every $m$ and depth",
        r"$\det J_m$ decreases strictly with $p$; policies det_fraction / crlb_limit offered",
    ),
    Erratum(
        "Eqs. (36)-(37)",
        r"$\sin(\delta - \beta)$, $\cos(\delta - \beta)$",
        r"$\sin(\beta - \delta)$, $\cos(\beta - \delta)$ as in Eq. (35); "
        r"$L = r_1\varphi_1 + r_2\varphi_2 + \sqrt{C^2 + D^2 - (r_1 + r_2)^2}$",
        "against the Dubins RSL word",
    ),
)


@dataclass(frozen=True)
class Quantity:
    """One named number of a figure: ``name`` [``unit``], and whether it is a bound or measured.

    ``kind`` is free text shown in its own column, by convention ``"input"``, ``"bound"``
    (a Cramér-Rao bound or another model prediction), ``"measured"`` (Monte Carlo or
    simulation) or ``"derived"``. ``value`` may be a number, a sequence of numbers or text.
    """

    name: str
    value: Any
    unit: str = ""
    kind: str = ""
    sig: int = 4


@dataclass(frozen=True)
class Table:
    """A table of already formatted cells (text may hold ``$maths$``); no cell may be empty
    (write "—" where nothing applies)."""

    caption: str
    header: tuple[str, ...]
    rows: tuple[tuple[str, ...], ...]
    #: optional row above ``header``: (label, number of columns it spans)
    groups: tuple[tuple[str, int], ...] = ()

    def __post_init__(self) -> None:
        cells = [*self.header, *(c for row in self.rows for c in row), *(g for g, _ in self.groups)]
        if any(not str(c).strip() for c in cells):
            raise ValueError(f"table {self.caption!r} has an empty cell (write '—')")


@dataclass(frozen=True)
class Claim:
    """One row of the verdict table: a part of the paper's claim, its verdict, one line.

    A claim of the paper whose parts get different verdicts is split into several (each
    :class:`FigureEntry` lists its own in :attr:`FigureEntry.claims`).
    """

    claim: str
    verdict: str
    headline: str

    def __post_init__(self) -> None:
        if self.verdict not in VERDICTS:
            raise ValueError(f"verdict must be one of {VERDICTS}; got {self.verdict!r}")
        if not (self.claim.strip() and self.headline.strip()):
            raise ValueError("a claim needs its text and a one-line headline (no empty cells)")


@dataclass(frozen=True)
class Note:
    """A paragraph at the top of the report (``callout`` draws it as a highlighted box);
    ``results_key`` is the dotted path of its numbers in ``results.json``, as a figure's."""

    title: str
    text: str
    callout: bool = False
    results_key: str = ""


@dataclass(frozen=True)
class FigureEntry:
    """One figure of the report.

    ``files`` are paths relative to the report folder, the PNG first. ``paper_claim`` and
    ``finding`` are shown side by side; ``verdict`` (one of :data:`VERDICTS`) and ``headline``
    (one line) make its row of the verdict table, or ``claims`` its rows when the claim has
    parts with different verdicts. ``results_key`` is the dotted path of the stage's numbers
    in ``results.json`` (e.g. ``"error_budget.munk"``), written on the HTML section so that a
    reader (and ``tests/test_reproduce.py``) can trace every number of it there.
    ``numbers`` is kept for callers of the first version and not shown.
    """

    key: str
    title: str
    caption: str
    files: tuple[str, ...]
    numbers: Mapping[str, Any] = field(default_factory=dict)
    paper_claim: str = ""
    finding: str = ""
    verdict: str = ""
    headline: str = ""
    quantities: tuple[Quantity, ...] = ()
    tables: tuple[Table, ...] = ()
    section: str = "The paper's figures"
    claims: tuple[Claim, ...] = ()
    results_key: str = ""

    def __post_init__(self) -> None:
        if self.verdict and self.verdict not in VERDICTS:
            raise ValueError(f"verdict must be one of {VERDICTS}; got {self.verdict!r}")
        if self.verdict and not self.claims:
            Claim(self.paper_claim, self.verdict, self.headline)  # the same checks

    def verdict_rows(self) -> tuple[Claim, ...]:
        """The rows of the verdict table: :attr:`claims`, or the one claim of the entry."""
        if self.claims:
            return self.claims
        return (Claim(self.paper_claim, self.verdict, self.headline),) if self.verdict else ()

    @property
    def verdict_label(self) -> str:
        """The verdict(s) shown next to "we find": one, or each part's in order."""
        return "; ".join(dict.fromkeys(c.verdict for c in self.verdict_rows()))


@dataclass(frozen=True)
class Report:
    """Everything a report page shows."""

    title: str
    summary: str
    figures: Sequence[FigureEntry]
    provenance: Mapping[str, Any]
    errata: Sequence[Erratum] = ERRATA
    notes: Sequence[Note] = ()


def _sections(figures: Sequence[FigureEntry]) -> list[tuple[str, list[FigureEntry]]]:
    """Entries grouped by section, sections in order of first appearance."""
    out: dict[str, list[FigureEntry]] = {}
    for fig in figures:
        out.setdefault(fig.section, []).append(fig)
    return list(out.items())


def _quantity_rows(fig: FigureEntry) -> list[tuple[str, str, str, str]]:
    """Name, value, unit, kind; a number without a unit or kind shows "—" (no empty cell)."""
    return [(q.name, fmt(q.value, q.sig), q.unit or "—", q.kind or "—") for q in fig.quantities]


# ------------------------------------------------------------------------------------------
# Markdown
# ------------------------------------------------------------------------------------------


def _md_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    def cell(t: str) -> str:
        return t.replace("|", "\\|").replace("\n", " ")

    out = ["| " + " | ".join(cell(h) for h in header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(cell(c) for c in row) + " |" for row in rows]
    return out + [""]


def _md_figure(fig: FigureEntry) -> list[str]:
    lines = [
        f'<a id="{fig.key}"></a>',
        "",
        f"### {fig.title}",
        "",
        f"![{fig.title}]({fig.files[0]})",
    ]
    lines += ["", fig.caption, ""]
    if len(fig.files) > 1:
        lines += ["Files: " + ", ".join(f"[{f}]({f})" for f in fig.files), ""]
    if fig.paper_claim or fig.finding:
        verdict = f" ({fig.verdict_label})" if fig.verdict_label else ""
        lines += _md_table(
            ("the paper says", f"we find{verdict}"),
            [(fig.paper_claim or "—", fig.finding or "—")],
        )
    if fig.quantities:
        lines += _md_table(("quantity", "value", "unit", "kind"), _quantity_rows(fig))
    for t in fig.tables:
        header = t.header
        if t.groups:  # Markdown has one header row: prefix each column with its group
            names = [g for g, n in t.groups for _ in range(n)]
            header = tuple(f"{g} {h}".strip() for g, h in zip(names, t.header, strict=True))
        lines += [f"_{t.caption}_", ""] + _md_table(header, t.rows)
    return lines


def write_markdown(report: Report, path: Path) -> Path:
    """Write ``report.md`` (figures as relative image links, maths as ``$…$``)."""
    lines = [f"# {report.title}", "", report.summary, ""]
    verdicts = [
        (c.claim, c.verdict, c.headline, f"[{f.title}](#{f.key})")
        for f in report.figures
        for c in f.verdict_rows()
    ]
    if verdicts:
        lines += ["## Verdicts", ""]
        lines += _md_table(("the paper's claim", "verdict", "in one line", "figure"), verdicts)
    for note in report.notes:
        lines += [f"**{note.title}.** {note.text}", ""]
    for name, figs in _sections(report.figures):
        lines += [f"## {name}", ""]
        for fig in figs:
            lines += _md_figure(fig)
    lines += ["## Errata", ""]
    lines += _md_table(
        ("where", "printed", "corrected", "check"),
        [(e.where, e.printed, e.corrected, e.check) for e in report.errata],
    )
    p = report.provenance
    lines += [
        f"_usblkit {p.get('version')}, scenario `{p.get('scenario_name')}`, seed {p.get('seed')}, "
        f"{p.get('created_utc')}; see provenance.json and results.json._",
        "",
    ]
    path.write_text("\n".join(lines), encoding="utf-8")
    return path


# ------------------------------------------------------------------------------------------
# HTML
# ------------------------------------------------------------------------------------------

_MATH = re.compile(r"\$([^$]+)\$")


@lru_cache(maxsize=4096)
def _mathml(latex: str) -> str:
    from latex2mathml.converter import convert

    return str(convert(latex))


def inline_html(text: str) -> str:
    """Escape ``text`` for HTML and render each ``$…$`` span as inline MathML."""
    out: list[str] = []
    pos = 0
    for m in _MATH.finditer(text):
        out.append(html.escape(text[pos : m.start()]))
        out.append(_mathml(m.group(1)))
        pos = m.end()
    out.append(html.escape(text[pos:]))
    return "".join(out)


_CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,sans-serif;max-width:1100px;margin:2em auto;
padding:0 1em;color:#1b1b1b;line-height:1.5}
h1{border-bottom:2px solid #2a6fb0;padding-bottom:.2em;font-size:1.7em}
h2{margin-top:2.2em;color:#2a6fb0;border-bottom:1px solid #cfdcea}
h3{margin-top:1.8em;color:#1d4f80}
figure{margin:1em 0}
figure img{max-width:100%;border:1px solid #ddd}
figcaption{font-size:.95em;color:#333;margin-top:.4em}
table{border-collapse:collapse;margin:.8em 0;font-size:.86em;max-width:100%;overflow-x:auto;
display:block}
table.claims{display:table}
table.wide{font-size:.76em}
caption{caption-side:top;text-align:left;font-style:italic;padding:.2em 0}
td,th{border:1px solid #ccc;padding:.2em .45em;vertical-align:top}
th{background:#eef3f9;font-weight:600}
td.num{text-align:right;font-variant-numeric:tabular-nums;white-space:nowrap}
.claims td{width:50%}
.callout{border-left:4px solid #d08a00;background:#fff7e6;padding:.6em 1em;margin:1em 0}
.note{margin:.8em 0}
.v-confirmed{background:#e3f4e1}.v-corrected{background:#fff1cc}.v-refuted{background:#fbe0e0}
.v-new{background:#e6eefb}.v-degenerate{background:#ececec}
details{margin-top:2em}summary{cursor:pointer;color:#2a6fb0;font-weight:600}
.prov{font-size:.85em;color:#555}
pre{white-space:pre-wrap;word-break:break-all}
math{font-size:1.05em}
"""

_NUM = re.compile(r"^[\s\d.,+\-−—±]*$")


def _is_number(text: str) -> bool:
    """A cell that holds only numbers (``fmt``'s ``$a \\times 10^{b}$`` included)."""
    bare = re.sub(r"\\times|[${}^]", "", text)
    return bool(_NUM.match(bare)) and any(c.isdigit() for c in bare)


def _cell(text: str, *, head: bool = False) -> str:
    tag = "th" if head else "td"
    cls = ' class="num"' if not head and _is_number(text) else ""
    return f"<{tag}{cls}>{inline_html(text)}</{tag}>"


def _html_table(
    header: Sequence[str],
    rows: Sequence[Sequence[str]],
    *,
    caption: str = "",
    cls: str = "",
    groups: Sequence[tuple[str, int]] = (),
) -> str:
    if len(header) > 8 and not cls:
        cls = "wide"  # many columns: smaller type, so the table fits the page
    parts = [f'<table class="{cls}">' if cls else "<table>"]
    if caption:
        parts.append(f"<caption>{inline_html(caption)}</caption>")
    if groups:
        parts.append(
            "<tr>"
            + "".join(f'<th colspan="{int(n)}">{inline_html(g)}</th>' for g, n in groups)
            + "</tr>"
        )
    parts.append("<tr>" + "".join(_cell(h, head=True) for h in header) + "</tr>")
    parts += ["<tr>" + "".join(_cell(c) for c in row) + "</tr>" for row in rows]
    parts.append("</table>")
    return "".join(parts)


def _html_verdicts(figures: Sequence[FigureEntry]) -> str:
    rows = [(f, c) for f in figures for c in f.verdict_rows()]
    if not rows:
        return ""
    parts = [
        '<h2 id="verdicts">Verdicts</h2><table><tr><th>the paper\'s claim</th><th>verdict</th>'
        "<th>in one line</th><th>figure</th></tr>"
    ]
    parts += [
        f'<tr data-figure="{html.escape(f.key)}"><td>{inline_html(c.claim)}</td>'
        f'<td class="v-{html.escape(c.verdict)}">{html.escape(c.verdict)}</td>'
        f"<td>{inline_html(c.headline)}</td>"
        f'<td><a href="#{html.escape(f.key)}">{inline_html(f.title.split(":")[0])}</a></td></tr>'
        for f, c in rows
    ]
    parts.append("</table>")
    return "".join(parts)


def _html_figure(fig: FigureEntry, folder: Path) -> list[str]:
    esc = html.escape
    data = base64.b64encode((folder / fig.files[0]).read_bytes()).decode("ascii")
    alt = esc(_MATH.sub(lambda m: m.group(1), fig.title))
    traced = f' data-results="{esc(fig.results_key)}"' if fig.results_key else ""
    parts = [
        f'<h3 id="{esc(fig.key)}"{traced}>{inline_html(fig.title)}</h3>',
        f'<figure><img alt="{alt}" '
        f'src="data:image/png;base64,{data}">'
        f"<figcaption>{inline_html(fig.caption)}</figcaption></figure>",
        "<p>Files: " + " · ".join(f'<a href="{esc(f)}">{esc(f)}</a>' for f in fig.files) + "</p>",
    ]
    if fig.paper_claim or fig.finding:
        verdict = "".join(
            f' <span class="v-{esc(v)}">({esc(v)})</span>' for v in fig.verdict_label.split("; ")
        ) if fig.verdict_label else ""  # fmt: skip
        parts.append(
            '<table class="claims"><tr><th>the paper says</th>'
            f"<th>we find{verdict}</th></tr>"
            f"<tr><td>{inline_html(fig.paper_claim or '—')}</td>"
            f"<td>{inline_html(fig.finding or '—')}</td></tr></table>"
        )
    if fig.quantities:
        parts.append(_html_table(("quantity", "value", "unit", "kind"), _quantity_rows(fig)))
    parts += [_html_table(t.header, t.rows, caption=t.caption, groups=t.groups) for t in fig.tables]
    return parts


def write_html(report: Report, folder: Path, name: str = "report.html") -> Path:
    """Write a self-contained HTML page into ``folder`` (PNGs embedded, SVGs linked)."""
    esc = html.escape
    sections = _sections(report.figures)
    parts = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        f"<title>{esc(report.title)}</title><style>{_CSS}</style></head><body>",
        f"<h1>{inline_html(report.title)}</h1>",
        f"<p>{inline_html(report.summary)}</p>",
        _html_verdicts(report.figures),
    ]
    for note in report.notes:
        cls = "callout" if note.callout else "note"
        traced = f' data-results="{esc(note.results_key)}"' if note.results_key else ""
        parts.append(
            f'<div class="{cls}"{traced}><b>{inline_html(note.title)}.</b> '
            f"{inline_html(note.text)}</div>"
        )
    parts.append("<h2>Contents</h2><ol>")
    for i, (sec, figs) in enumerate(sections):
        items = "".join(
            f'<li><a href="#{esc(f.key)}">{inline_html(f.title)}</a></li>' for f in figs
        )
        parts.append(f'<li><a href="#section-{i}">{esc(sec)}</a><ol>{items}</ol></li>')
    parts.append('<li><a href="#errata">Errata</a></li></ol>')
    for i, (sec, figs) in enumerate(sections):
        parts.append(f'<h2 id="section-{i}">{esc(sec)}</h2>')
        for fig in figs:
            parts += _html_figure(fig, folder)
    parts.append('<h2 id="errata">Errata</h2>')
    parts.append(
        _html_table(
            ("where", "printed", "corrected", "check"),
            [(e.where, e.printed, e.corrected, e.check) for e in report.errata],
        )
    )
    p = report.provenance
    parts.append(
        f"<details><summary>Provenance: usblkit {esc(str(p.get('version')))}, scenario "
        f"{esc(str(p.get('scenario_name')))}, seed {esc(str(p.get('seed')))}, "
        f"{esc(str(p.get('created_utc')))}</summary>"
        f'<p class="prov">Also in provenance.json (and every number in results.json).</p>'
        f'<pre class="prov">{esc(json.dumps(dict(p), indent=2, default=str))}</pre></details>'
        "</body></html>"
    )
    out = folder / name
    out.write_text("\n".join(parts), encoding="utf-8")
    return out
