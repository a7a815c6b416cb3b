"""Every number of report.html's sentences, traced to results.json.

:func:`report_sentences` reads the page (the standard library's HTML parser) into the text of
every sentence-bearing element, tagged with the part of ``results.json`` its figure names
(``data-results`` on the figure's heading; the verdict table's rows name their figure, the
notes their own): the notes, the verdict table, and per figure its title, caption, the
paper's claim and our finding, the quantities and the tables. Left out: the errata (the
paper's printed equations and the checks' tolerances), the list of files, the contents and
the provenance block. Inline maths (MathML) is read as text, a power as ``base^exponent``.

:func:`untraced` lists the numbers of a sentence that no number of its part of the results
gives at the precision shown (its digits, after the report's unit conversions: m → km, ratio
→ %, s → ms or µs, 1 → ppm, rad → deg, s → h; the sign may be dropped, as in "4.1° flatter").
Skipped as labels, not values: figure, equation and section numbers, panel letters, "2-D" and
"3-D", "1σ", subscripts and formula constants inside maths (only a whole-number span and a
power of ten are read there).
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterator, Mapping
from html.parser import HTMLParser
from typing import Any

#: Unit conversions the report applies to a results.json value before printing it.
SCALES = (1.0, 1e-3, 1e3, 1e2, 1e6, 1e-6, 180.0 / math.pi, 1.0 / 3600.0)

_LABELS = re.compile(
    r"(?:Figs?\.|Eqs?\.|§)\s*[\d.()a-z]+(?:\s*(?:[-–,]|and)\s*[\d.()a-z]+)*"
    r"|\b[23]-D\b|\b1σ\b|\bm\^2/4\b|\bt_0\.8\b"
)
_NUMBER = re.compile(r"(?<![\w.^])([-−+]?\d+(?:\.\d+)?)(?:×10\^([-−]?\d+))?(?![\w^])")


class _Page(HTMLParser):
    """Collects (results key, text) of each sentence-bearing element."""

    def __init__(self) -> None:
        super().__init__(convert_charrefs=True)
        self.out: list[tuple[str, str]] = []
        self.key = ""
        self.figure_keys: dict[str, str] = {}
        self.row_figure: str | None = None
        self.stop = False
        self.skip = 0  # depth inside an element whose text is left out
        self.math = 0
        self.math_text: list[str] = []
        self.buf: list[str] | None = None
        self.tag_stack: list[str] = []

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        a = dict(attrs)
        if tag == "h2" and a.get("id") == "errata":
            self.stop = True
        if self.stop:
            return
        if tag == "h3":
            self.key = a.get("data-results") or ""
            self.figure_keys[a.get("id") or ""] = self.key
        if tag == "tr" and a.get("data-figure"):
            self.row_figure = a["data-figure"]
        if tag == "div" and a.get("data-results"):
            self.key = a["data-results"] or ""
        if tag in ("details", "ol", "ul") or (tag == "p" and self.buf is None and self.math == 0):
            self.skip += 1
        if tag == "math":
            self.math += 1
            self.math_text = []
            return
        if self.math:
            self.tag_stack.append(tag)
            if tag == "msup" or tag == "msub":
                self.math_text.append(f"<{tag}>")
            return
        if tag in ("figcaption", "td", "th", "caption", "h3", "div") and not self.skip:
            self.buf = []

    def handle_endtag(self, tag: str) -> None:
        if self.stop:
            return
        if tag == "math":
            self.math -= 1
            text = _math_text("".join(self.math_text))
            if self.buf is not None:
                self.buf.append(f" {text} ")
            return
        if self.math:
            if self.tag_stack:
                self.tag_stack.pop()
            if tag in ("msup", "msub"):
                self.math_text.append(f"</{tag}>")
            elif self.tag_stack and self.tag_stack[-1] in ("msup", "msub"):
                self.math_text.append("|")
            return
        if tag in ("details", "ol", "ul") or (tag == "p" and self.buf is None):
            self.skip = max(0, self.skip - 1)
        if tag in ("figcaption", "td", "th", "caption", "h3", "div") and self.buf is not None:
            key = self.key
            if self.row_figure is not None:
                key = self.figure_keys.get(self.row_figure, "?" + self.row_figure)
            self.out.append((key, "".join(self.buf)))
            self.buf = None
        if tag == "tr":
            self.row_figure = None

    def handle_data(self, data: str) -> None:
        if self.stop:
            return
        if self.math:
            self.math_text.append(data)
        elif self.buf is not None:
            self.buf.append(data)


def _math_text(raw: str) -> str:
    """MathML text as one token stream: ``<msup>a|b</msup>`` → ``a^b``, subscripts dropped."""
    raw = re.sub(r"<msub>([^<|]*)\|[^<]*</msub>", r"\1_", raw)
    raw = re.sub(r"<msup>([^<|]*)\|([^<]*)</msup>", r"\1^\2", raw)
    raw = re.sub(r"</?ms(?:ub|up)>|\|", "", raw)
    whole = re.fullmatch(r"\s*[-−]?\d+(?:\.\d+)?\s*", raw)
    power = re.search(r"(\d+(?:\.\d+)?)\s*×\s*10\^([-−]?\d+)", raw)
    if whole:
        return raw.strip()
    if power:
        return f"{power.group(1)}×10^{power.group(2)}"
    ten = re.fullmatch(r"\s*10\^([-−]?\d+(?:\.\d+)?)\s*", raw)
    if ten:
        return f"10^{ten.group(1)}"
    return "[formula]"


def report_sentences(html: str) -> list[tuple[str, str]]:
    """(results key, text) of every sentence-bearing element of the page (module docstring)."""
    page = _Page()
    page.feed(html)
    # verdict rows come before their figure's heading: resolve their keys now
    out = []
    for key, text in page.out:
        if key.startswith("?"):
            key = page.figure_keys.get(key[1:], key)
        out.append((key, text))
    return out


def _numbers(tree: Any) -> Iterator[float]:
    if isinstance(tree, bool):
        return
    if isinstance(tree, int | float):
        if math.isfinite(float(tree)):
            yield float(tree)
    elif isinstance(tree, Mapping):
        for v in tree.values():
            yield from _numbers(v)
    elif isinstance(tree, list | tuple):
        for v in tree:
            yield from _numbers(v)


def subtree(results: Mapping[str, Any], key: str) -> Any:
    node: Any = results
    for part in key.split("."):
        node = node[part]
    return node


def _shown(token: str, exponent: str | None) -> tuple[float, float]:
    """(value, half a unit of its last digit) of a number as printed."""
    text = token.replace("−", "-")
    decimals = len(text.split(".")[1]) if "." in text else 0
    scale = 10.0 ** int(exponent.replace("−", "-")) if exponent else 1.0
    return float(text) * scale, 0.5 * 10.0**-decimals * scale


def untraced(text: str, values: list[float]) -> list[str]:
    """The numbers of ``text`` no value of ``values`` gives as shown (module docstring)."""
    text = _LABELS.sub(" ", text)
    # a power of ten alone (10^31, as the report writes 310 dB): the exponent is the value
    text = re.sub(r"(?<!×)10\^([-−]?\d+(?:\.\d+)?)", r" \1 ", text)
    out = []
    pool = [abs(v) * k for v in values for k in SCALES]
    for m in _NUMBER.finditer(text):
        x, half = _shown(m.group(1), m.group(2))
        if not any(abs(v - abs(x)) <= half * (1 + 1e-9) + 1e-12 for v in pool):
            out.append(m.group(0))
    return out
