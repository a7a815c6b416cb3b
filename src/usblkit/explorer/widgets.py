"""Widgets and browser code of the explorer that Bokeh does not have, on Bokeh's own models.

* :class:`NumberField`: a text field whose value is parsed on the server; a refused value
  marks the field (red) and the panel's message line says why and what is allowed.
* :func:`install_page_scripts`: the page's pointer and keyboard handling, as one ``CustomJS``
  run when the document is ready. Dragging: a press within :data:`PICK_PX` of a vehicle moves
  that vehicle alone (the nearest one), from the first pixel of movement on (Bokeh's gesture
  recogniser turns a press held still for 300 ms into a "press" and ignores the slow drag that
  follows; its point-draw tool drags every selected or overlapping point together); a press
  anywhere else is left to Bokeh (pan). While dragging only the browser redraws (the vehicle,
  its label and, for an AUV, its circle); on release the sources as drawn go to the server's
  copies, and the final position to the server once, through a data source it listens to.
  Ctrl-Z / Ctrl-Shift-Z (or Ctrl-Y) send "undo" / "redo" the same way, except while a text
  field has the focus (where they edit the text).

No formula is computed in JavaScript: the browser only maps pixels to plot coordinates.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from bokeh.document import Document
from bokeh.models import ColumnDataSource, CustomJS, InlineStyleSheet, TextInput

__all__ = ["PICK_PX", "NumberField", "install_page_scripts", "legend_swatch", "number_text"]

#: A press within this many pixels of a vehicle grabs it; vehicles closer than this on the
#: screen would hide each other, so a drop that close is moved apart (or a typed one refused).
PICK_PX = 12

#: A refused field: red border, pink background (a Bokeh model: one per document).
_FIELD_CSS = ":host(.refused) .bk-input { border: 2px solid #b00020; background: #fdecea; }"


def number_text(value: float | int | None, digits: int = 10) -> str:
    """A number as the fields show it: up to ``digits`` significant figures, no exponent
    below 1e15."""
    if value is None:
        return ""
    if isinstance(value, int):
        return str(value)
    if not math.isfinite(value):
        return str(value)
    text = f"{value:.{digits}g}"
    if "e" in text and abs(value) < 1e15:
        text = f"{value:.{digits}f}".rstrip("0").rstrip(".")
    return text


class NumberField:
    """A :class:`~bokeh.models.TextInput` for one number, committed on Enter or leaving it.

    ``on_commit(text)`` gets the typed text; it parses and applies it and calls
    :meth:`refuse` or :meth:`accept`. :meth:`show` puts a value in without calling back.
    """

    def __init__(
        self,
        title: str,
        *,
        name: str,
        width: int,
        on_commit: Callable[[str], None],
        digits: int = 10,
    ) -> None:
        css = [InlineStyleSheet(css=_FIELD_CSS)]
        self.input = TextInput(title=title, name=name, width=width, stylesheets=css)
        self.name = name
        self.digits = digits
        self._on_commit = on_commit
        self._quiet = False
        self.input.on_change("value", self._changed)

    def _changed(self, _attr: str, _old: Any, new: Any) -> None:
        if not self._quiet:
            self._on_commit("" if new is None else str(new))

    def show(self, value: float | int | None) -> None:
        """Display ``value`` (the state's) and clear a refusal mark."""
        text = number_text(value, self.digits)
        self._quiet = True
        try:
            if self.input.value != text:
                self.input.value = text
        finally:
            self._quiet = False
        self.accept()

    def refuse(self) -> None:
        """Mark the field: its text was not accepted (the panel's message line says why)."""
        if self.input.css_classes != ["refused"]:
            self.input.css_classes = ["refused"]

    def accept(self) -> None:
        if self.input.css_classes:
            self.input.css_classes = []


_PAGE_JS = """
const PICK = pick_px;
function find_view(model) {
  function walk(v) {
    if (v.model === model) return v;
    for (const c of (v.child_views ?? [])) { const r = walk(c); if (r) return r; }
    return null;
  }
  const idx = Bokeh.index;
  const roots = typeof idx.roots === 'function' ? idx.roots() : (idx.roots ?? Object.values(idx));
  for (const r of roots) { const v = walk(r); if (v) return v; }
  return null;
}
let seq = 0;
function send(source, data) {
  seq += 1;
  data.seq = [seq];
  source.data = data;
}
// the browser's in-place edits of a source, sent to the server's copy (which then resends
// only what differs from them)
function sync(source) {
  source.setv({data: Object.assign({}, source.data)}, {check_eq: false});
}
function install_drag() {
  const view = find_view(plan);
  if (view == null || view.canvas_view == null) { setTimeout(install_drag, 100); return; }
  const el = view.canvas_view.events_el;
  if (el.dataset.usblkitDrag) return;
  el.dataset.usblkitDrag = '1';
  let drag = null;
  const local = (ev) => {
    const r = view.canvas_view.el.getBoundingClientRect();
    return [ev.clientX - r.left, ev.clientY - r.top];
  };
  const nearest = (sx, sy) => {
    const xs = view.frame.x_scale, ys = view.frame.y_scale;
    let best = null;
    for (const src of [auv, usv]) {
      const X = src.get_array('x'), Y = src.get_array('y'), K = src.get_array('key');
      for (let i = 0; i < X.length; i++) {
        const d = Math.hypot(xs.compute(X[i]) - sx, ys.compute(Y[i]) - sy);
        if (d <= PICK && (best == null || d < best.d)) best = {src: src, i: i, d: d, key: K[i]};
      }
    }
    return best;
  };
  const place = (d, x, y) => {
    const X = d.src.get_array('x'), Y = d.src.get_array('y');
    const ddx = x - X[d.i], ddy = y - Y[d.i];
    X[d.i] = x; Y[d.i] = y;
    d.at = [x, y];
    if (d.src === usv) {
      const HX = usv.get_array('hx'), HY = usv.get_array('hy');
      HX[d.i] += ddx; HY[d.i] += ddy;
    }
    if (d.src === auv) {
      const LX = auv.get_array('lx'), LY = auv.get_array('ly');
      LX[d.i] = x; LY[d.i] = y;
      if (circles.get_length() > d.i) {  // an AUV's circle is centred on it
        circles.get_array('x')[d.i] = x; circles.get_array('y')[d.i] = y;
        circles.change.emit();
      }
    }
    d.src.change.emit();
  };
  const target = (d, ev) => {
    const [sx, sy] = local(ev);
    const xs = view.frame.x_scale, ys = view.frame.y_scale;
    return [d.x0 + xs.invert(sx) - xs.invert(d.sx0), d.y0 + ys.invert(sy) - ys.invert(d.sy0),
            sx !== d.sx0 || sy !== d.sy0];
  };
  el.addEventListener('pointerdown', (ev) => {
    if (ev.button !== 0 || drag != null) return;
    const [sx, sy] = local(ev);
    if (!view.frame.bbox.contains(sx, sy)) return;
    const hit = nearest(sx, sy);
    if (hit == null) return;
    ev.stopImmediatePropagation(); ev.preventDefault();
    el.setPointerCapture(ev.pointerId);
    const X = hit.src.get_array('x'), Y = hit.src.get_array('y');
    drag = Object.assign(hit, {id: ev.pointerId, x0: X[hit.i], y0: Y[hit.i], sx0: sx, sy0: sy,
                               moved: false, at: [X[hit.i], Y[hit.i]]});
  }, {capture: true});
  el.addEventListener('pointermove', (ev) => {
    if (drag == null || ev.pointerId !== drag.id) return;
    ev.stopImmediatePropagation(); ev.preventDefault();
    const [x, y, moved] = target(drag, ev);
    drag.moved = drag.moved || moved;
    place(drag, x, y);
  }, {capture: true});
  const finish = (ev, keep) => {
    if (drag == null || ev.pointerId !== drag.id) return;
    ev.stopImmediatePropagation(); ev.preventDefault();
    if (el.hasPointerCapture(ev.pointerId)) el.releasePointerCapture(ev.pointerId);
    const d = drag;
    drag = null;
    const [x, y, moved] = target(d, ev);
    if (!keep || !(d.moved || moved)) { place(d, d.x0, d.y0); return; }
    if (x !== d.at[0] || y !== d.at[1]) place(d, x, y);  // else drawn by the last move
    sync(d.src);
    if (d.src === auv) sync(circles);
    const xs = view.frame.x_scale;
    const per_px = Math.abs(xs.invert(d.sx0 + 100) - xs.invert(d.sx0)) / 100;
    send(move, {key: [d.key], x: [x], y: [y], gap: [PICK * per_px]});
  };
  el.addEventListener('pointerup', (ev) => finish(ev, true), {capture: true});
  el.addEventListener('pointercancel', (ev) => finish(ev, false), {capture: true});
}
install_drag();
if (!window._usblkitKeys) {
  window._usblkitKeys = true;
  document.addEventListener('keydown', (ev) => {
    if (!(ev.ctrlKey || ev.metaKey) || ev.altKey) return;
    const k = ev.key.toLowerCase();
    if (k !== 'z' && k !== 'y') return;
    const t = ev.composedPath()[0];
    if (t && (t.tagName === 'INPUT' || t.tagName === 'TEXTAREA' || t.isContentEditable)) return;
    ev.preventDefault();
    send(command, {command: [(k === 'y' || ev.shiftKey) ? 'redo' : 'undo']});
  });
}
"""


def install_page_scripts(
    doc: Document,
    *,
    plan: Any,
    auv: ColumnDataSource,
    usv: ColumnDataSource,
    circles: ColumnDataSource,
    move: ColumnDataSource,
    command: ColumnDataSource,
) -> None:
    """Run the page's pointer and keyboard code (module docstring) once the page is ready.

    ``auv`` and ``usv`` carry columns ``x``, ``y`` and ``key`` (the vehicle's key as text;
    ``usv`` also the heading tick ends ``hx``, ``hy``, ``auv`` its label position ``lx``,
    ``ly``), ``circles`` the AUVs' circles (``x``, ``y``: one row per AUV, or none); a release
    sets ``move.data`` to ``key, x, y, gap`` (gap: :data:`PICK_PX` in
    metres at the current zoom) and a key ``command.data`` to ``command``, each with a
    sequence number ``seq``.
    """
    code = CustomJS(
        args={"plan": plan, "auv": auv, "usv": usv, "circles": circles, "move": move,
              "command": command, "pick_px": PICK_PX},
        code=_PAGE_JS,
    )  # fmt: skip
    doc.js_on_event("document_ready", code)


def legend_swatch(fig: Any, glyph: str, label: str, **style: Any) -> None:
    """A legend entry ``label`` drawn like ``glyph`` with ``style``, for a renderer whose source
    may be empty: Bokeh draws an entry's swatch from its renderer's first row, so an empty
    source (no route yet, no AUV beyond r_c, no Monte Carlo run, no goal on the live page)
    would show a bare label. The entry's own renderer holds one NaN point, which draws nothing
    in the plot."""
    getattr(fig, glyph)(x=[math.nan], y=[math.nan], legend_label=label, **style)
