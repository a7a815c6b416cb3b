"""Reports of a reproduction run: results.json, provenance.json, report.md and report.html.

A report is a list of :class:`FigureEntry` (files, caption, headline numbers, the paper's claim
next to what we find) plus the errata table. The HTML page is self-contained: one file with its
CSS inline and every PNG embedded as a data URI (the SVGs are linked, next to it).
"""

from __future__ import annotations

import base64
import html
import json
import platform
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from usblkit import __version__

if TYPE_CHECKING:
    from usblkit.scenario import Scenario

__all__ = [
    "ERRATA",
    "Erratum",
    "FigureEntry",
    "Report",
    "provenance",
    "write_html",
    "write_markdown",
]


def provenance(scenario: Scenario | None, *, seed: int | None, command: str) -> dict[str, Any]:
    """What made an output: package version, scenario content, seed, time, platform."""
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
    }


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
        "TL = ω(f) l/10³ + lg(l²)",
        "TL = 10 k log10(l) + α(f) l/1000, k = 2",
        "dB are 10 log: lg(l²) is a factor 10 short of spherical spreading",
    ),
    Erratum(
        "Eq. (9)",
        "r_c = argmax_l {EM(l, f) ≥ 0}",
        "r_c = sup{l : EM(l) ≥ 0} = W(a g e^{gT})/(a g)",
        "EM decreases strictly; closed form = brentq root to 1e-12",
    ),
    Erratum(
        "§4",
        "source level of the sonar is TL = 500 dB",
        "SL = 500 dB (kept to reproduce); 190 dB is realistic",
        "500 dB re 1 µPa exceeds any physical source by ~10¹⁵ in intensity",
    ),
    Erratum(
        "Eq. (12)", "S² = √(x² + y² + z²)", "S = √(x² + y² + z²)", "definition of the slant range"
    ),
    Erratum(
        "Eqs. (25)-(26)",
        "uv entries of ∂h/∂X with the wrong sign",
        "H_k = −(K/S³)(S² I − q qᵀ)",
        "central finite differences to 1e-9",
    ),
    Erratum(
        "Eq. (27)",
        "J_xy ∝ (S² + z²)² u v",
        "J_xy = −K²(S² + z²) u v/(σ² S⁶)",
        "finite differences, sympy",
    ),
    Erratum(
        "Eq. (28)",
        "line 1: diagonal without the (1 ± cos 2φ)/2 factor; both lines: off-diagonal sign",
        "J_m = Σ K²/(σ²S²)[I − (1 − s_k) û ûᵀ] (line 2's diagonal is right)",
        "finite differences; the sign does not change det J",
    ),
    Erratum(
        "Eq. (32) line 2",
        "(Σ s_k/S_k²) + Σ_{i<j}(…)sin²α + (…)cos²α outside the sum",
        "Σ s_k/S_k⁴ with the cos²α bracket inside Σ_{i<j} (two typos; line 1 is right)",
        "both lines evaluated against the det of the finite-difference FIM",
    ),
    Erratum(
        "Eq. (33)",
        "3m sin⁴γ/S⁴ + (sin⁴γ + 1)² F/S⁴",
        "det J_m = (K²/σ²)²/S₀⁴ [m² s + (1 − s)² F], s = sin⁴γ",
        "numerical det of the summed FIM (3m = m² only for m = 3)",
    ),
    Erratum(
        "§3.3, Fig. 5(c)/(d), Fig. 9",
        "m = 4 optimum depends on θ (best at 90°)",
        "with α₁₂ = α₃₄ = 90°, F ≡ 4 for every θ: det J_4 does not depend on θ",
        "F = m²/4 − |Σ e^{2iφ}|²/4; |e^{2iφ₁} + e^{2iφ₂}| = 0 for φ₂ = φ₁ + 90°",
    ),
    Erratum(
        "§3.4",
        "r_m = argmax det J_m over horizontal distance",
        "r_m = 0 for every m and depth",
        "det J_m decreases strictly with p; policies det_fraction / crlb_limit offered",
    ),
    Erratum(
        "Eqs. (36)-(37)",
        "sin(δ − β), cos(δ − β)",
        "sin(β − δ), cos(β − δ) as in Eq. (35); L = r₁φ₁ + r₂φ₂ + √(C² + D² − (r₁ + r₂)²)",
        "against the Dubins RSL word",
    ),
)


@dataclass(frozen=True)
class FigureEntry:
    """One figure of the report.

    ``files`` are paths relative to the report folder, the PNG first.
    """

    key: str
    title: str
    caption: str
    files: tuple[str, ...]
    numbers: Mapping[str, Any] = field(default_factory=dict)
    paper_claim: str = ""
    finding: str = ""


@dataclass(frozen=True)
class Report:
    """Everything a report page shows."""

    title: str
    summary: str
    figures: Sequence[FigureEntry]
    provenance: Mapping[str, Any]
    errata: Sequence[Erratum] = ERRATA


def _fmt(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.6g}"
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_fmt(v) for v in value) + "]"
    return str(value)


def _flat_numbers(numbers: Mapping[str, Any], prefix: str = "") -> list[tuple[str, str]]:
    rows: list[tuple[str, str]] = []
    for k, v in numbers.items():
        if isinstance(v, Mapping):
            rows.extend(_flat_numbers(v, f"{prefix}{k}."))
        else:
            rows.append((f"{prefix}{k}", _fmt(v)))
    return rows


def write_markdown(report: Report, path: Path) -> Path:
    """Write ``report.md`` (figures as relative image links)."""
    lines = [f"# {report.title}", "", report.summary, ""]
    p = report.provenance
    lines += [
        f"_usblkit {p.get('version')}, scenario `{p.get('scenario_name')}`, seed {p.get('seed')}, "
        f"{p.get('created_utc')}._",
        "",
    ]
    for fig in report.figures:
        lines += [f"## {fig.title}", "", f"![{fig.title}]({fig.files[0]})", "", fig.caption, ""]
        if len(fig.files) > 1:
            lines += ["Files: " + ", ".join(f"[{f}]({f})" for f in fig.files), ""]
        if fig.paper_claim or fig.finding:
            lines += [
                "| the paper says | we find |",
                "|---|---|",
                f"| {fig.paper_claim or '—'} | {fig.finding or '—'} |",
                "",
            ]
        rows = _flat_numbers(fig.numbers)
        if rows:
            lines += ["| quantity | value |", "|---|---:|"]
            lines += [f"| `{k}` | {v} |" for k, v in rows]
            lines.append("")
    lines += ["## Errata", "", "| where | printed | corrected | check |", "|---|---|---|---|"]
    lines += [f"| {e.where} | {e.printed} | {e.corrected} | {e.check} |" for e in report.errata]
    lines.append("")
    path.write_text("\n".join(lines), encoding="utf-8")
    return path


_CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,sans-serif;max-width:1100px;margin:2em auto;
padding:0 1em;color:#1b1b1b;line-height:1.45}
h1{border-bottom:2px solid #2a6fb0;padding-bottom:.2em}
h2{margin-top:2em;color:#2a6fb0}
figure{margin:1em 0}
figure img{max-width:100%;border:1px solid #ddd}
figcaption{font-size:.95em;color:#333;margin-top:.4em}
table{border-collapse:collapse;margin:.8em 0;font-size:.92em}
td,th{border:1px solid #ccc;padding:.25em .6em;vertical-align:top}
th{background:#eef3f9}
td.num{text-align:right;font-variant-numeric:tabular-nums}
.claims td{width:50%}
.prov{font-size:.85em;color:#555}
"""


def write_html(report: Report, folder: Path, name: str = "report.html") -> Path:
    """Write a self-contained HTML page into ``folder`` (PNGs embedded, SVGs linked)."""
    esc = html.escape
    parts = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        f"<title>{esc(report.title)}</title><style>{_CSS}</style></head><body>",
        f"<h1>{esc(report.title)}</h1>",
        f"<p>{esc(report.summary)}</p>",
    ]
    p = report.provenance
    parts.append(
        f'<p class="prov">usblkit {esc(str(p.get("version")))} · scenario '
        f"<code>{esc(str(p.get('scenario_name')))}</code> · seed {esc(str(p.get('seed')))} · "
        f"{esc(str(p.get('created_utc')))} · see provenance.json and results.json</p>"
    )
    parts.append("<h2>Contents</h2><ol>")
    parts += [f'<li><a href="#{esc(f.key)}">{esc(f.title)}</a></li>' for f in report.figures]
    parts.append('<li><a href="#errata">Errata</a></li></ol>')
    for fig in report.figures:
        png = folder / fig.files[0]
        data = base64.b64encode(png.read_bytes()).decode("ascii")
        parts.append(f'<h2 id="{esc(fig.key)}">{esc(fig.title)}</h2>')
        parts.append(
            f'<figure><img alt="{esc(fig.title)}" src="data:image/png;base64,{data}">'
            f"<figcaption>{esc(fig.caption)}</figcaption></figure>"
        )
        links = " · ".join(f'<a href="{esc(f)}">{esc(f)}</a>' for f in fig.files)
        parts.append(f"<p>Files: {links}</p>")
        if fig.paper_claim or fig.finding:
            parts.append(
                '<table class="claims"><tr><th>the paper says</th><th>we find</th></tr>'
                f"<tr><td>{esc(fig.paper_claim or '—')}</td><td>{esc(fig.finding or '—')}</td>"
                "</tr></table>"
            )
        rows = _flat_numbers(fig.numbers)
        if rows:
            parts.append("<table><tr><th>quantity</th><th>value</th></tr>")
            parts += [
                f'<tr><td><code>{esc(k)}</code></td><td class="num">{esc(v)}</td></tr>'
                for k, v in rows
            ]
            parts.append("</table>")
    parts.append('<h2 id="errata">Errata</h2>')
    parts.append("<table><tr><th>where</th><th>printed</th><th>corrected</th><th>check</th></tr>")
    parts += [
        f"<tr><td>{esc(e.where)}</td><td>{esc(e.printed)}</td><td>{esc(e.corrected)}</td>"
        f"<td>{esc(e.check)}</td></tr>"
        for e in report.errata
    ]
    parts.append("</table>")
    parts.append(
        f'<h2>Provenance</h2><pre class="prov">{esc(json.dumps(dict(p), indent=2, default=str))}'
        "</pre></body></html>"
    )
    out = folder / name
    out.write_text("\n".join(parts), encoding="utf-8")
    return out
