"""The report writer: number formatting, MathML, sections from any stage list, tables."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import pytest  # noqa: E402

from usblkit.figures._common import new_figure, save_figure  # noqa: E402
from usblkit.report import (  # noqa: E402
    FigureEntry,
    Note,
    Quantity,
    Report,
    Table,
    fmt,
    inline_html,
    write_html,
    write_markdown,
)


def test_fmt_significant_figures() -> None:
    assert fmt(6.7523723711782955) == "6.752"
    assert fmt(279.73188989262735) == "279.7"
    assert fmt(111777.33936926693) == "$1.118 \\times 10^{5}$"
    assert fmt(-2.220446049250313e-15, 2) == "$-2.2 \\times 10^{-15}$"
    assert fmt(3) == "3"
    assert fmt([1.0, 2.25, 4.0]) == "1, 2.25, 4"
    assert fmt(float("nan")) == "—"
    assert fmt("exact") == "exact"


def test_inline_maths_becomes_mathml() -> None:
    out = inline_html(r"bound $\sqrt{\mathrm{tr}\,J_m^{-1}}$ < 5 & more")
    assert "<math" in out
    assert "<msub>" in out or "<msubsup>" in out
    assert "&lt; 5 &amp; more" in out
    assert "$" not in out


def _entry(tmp: Path, key: str, section: str, verdict: str) -> FigureEntry:
    fig = new_figure(width=2.0, height=2.0)
    fig.subplots().plot([0, 1], [0, 1])
    save_figure(fig, tmp / f"{key}.png")
    return FigureEntry(
        key=key,
        title=f"{key}: $J_m$",
        caption="a caption with $r_c$",
        files=(f"{key}.png",),
        paper_claim="claim",
        finding="finding",
        verdict=verdict,
        headline="one line",
        quantities=(Quantity("length", 67.28174609222108, "m", "derived", 5),),
        tables=(
            Table("t", ("a", "b", "c"), (("1", "2", "3"),), groups=(("p", 1), ("$m$ = 2", 2))),
        ),
        section=section,
    )


def test_extra_sections_plug_in_without_report_changes(tmp_path: Path) -> None:
    entries = [
        _entry(tmp_path, "fig1", "The paper's figures", "confirmed"),
        _entry(tmp_path, "budget", "Beyond the paper", "new"),
    ]
    rep = Report(
        title="T",
        summary="S",
        figures=entries,
        provenance={"version": "0", "seed": 1},
        notes=(Note("Assumption", "σ = 0.01 rad", callout=True),),
    )
    page = write_html(rep, tmp_path).read_text()
    assert page.index("The paper&#x27;s figures") < page.index("Beyond the paper")
    assert 'href="#budget"' in page  # in the verdict table and the contents
    assert 'class="v-new"' in page
    assert 'class="callout"' in page
    assert '<th colspan="2">' in page
    assert "67.282" in page
    md = write_markdown(rep, tmp_path / "r.md").read_text()
    assert "## Beyond the paper" in md
    assert "| $m$ = 2 b | $m$ = 2 c |" in md.replace("|  a", "| a")
    with pytest.raises(ValueError, match="verdict"):
        FigureEntry(key="k", title="t", caption="c", files=("x.png",), verdict="maybe")


def test_a_claim_with_parts_gets_a_verdict_row_per_part(tmp_path: Path) -> None:
    from usblkit.report import Claim

    entry = replace(
        _entry(tmp_path, "fig5", "The paper's figures", "refuted"),
        claims=(
            Claim("part one", "confirmed", "one holds"),
            Claim("part two", "refuted", "two does not"),
        ),
        results_key="fig5",
    )
    rep = Report(title="T", summary="S", figures=[entry], provenance={"version": "0"})
    page = write_html(rep, tmp_path).read_text()
    verdicts = page[
        page.index('id="verdicts"') : page.index("</table>", page.index('id="verdicts"'))
    ]
    assert verdicts.count('<tr data-figure="fig5">') == 2
    assert "one holds" in verdicts
    assert "two does not" in verdicts
    assert 'class="v-confirmed"' in verdicts
    assert 'class="v-refuted"' in verdicts
    assert '<h3 id="fig5" data-results="fig5">' in page
    md = write_markdown(rep, tmp_path / "r.md").read_text()
    assert "| part one | confirmed | one holds |" in md
    assert "we find (confirmed; refuted)" in md


def test_no_empty_cells() -> None:
    from usblkit.report import Claim

    with pytest.raises(ValueError, match="empty cell"):
        Table("t", ("a", "b"), (("1", ""),))
    with pytest.raises(ValueError, match="headline"):
        Claim("a claim", "confirmed", "")
    with pytest.raises(ValueError, match="headline"):
        FigureEntry(key="k", title="t", caption="c", files=("x.png",), paper_claim="p",
                    verdict="new")  # fmt: skip
    e = FigureEntry(key="k", title="t", caption="c", files=("x.png",),
                    quantities=(Quantity("visiting order", "A → B"),))  # fmt: skip
    from usblkit.report import _quantity_rows

    assert _quantity_rows(e) == [("visiting order", "A → B", "—", "—")]


def test_errata_source_level_arithmetic() -> None:
    from usblkit.report import ERRATA

    text = next(e.check for e in ERRATA if e.where == "§4")
    excess = 500.0 - 190.0  # dB between the printed and a realistic source level
    assert f"{excess:g} dB above a realistic 190 dB source" in text
    assert f"$10^{{{excess / 10:g}}}$ in intensity" in text  # 10 lg(I1/I2) = 310
    assert f"$10^{{{excess / 20:g}}}$ in pressure" in text  # 20 lg(p1/p2) = 310
