"""The 3-D browser view: an HTML page, with plotly.js shared, from its CDN, or inlined.

The page holds a plotly figure, a 3-D scene with one crane per run and time plots of the
swing angles and inputs, and the frames of every run as JSON.  Where the scenario makes the
trolley or rope limits end-stop buffers (``[events]``: ``"buffer"``) the scene marks them:
on the jib at ``x_min`` and ``x_max``, and on the rope's line at ``l_min`` and ``l_max``
from the trolley.  Where the trajectory's ``rope_tension`` is 0 or below (slack) the rope
is drawn as a sagging dashed curve (:func:`~jibsway.view.data.slack_rope_curve`).  A few
lines of script move the cranes and the time cursor with ``Plotly.update``; plotly does all
the drawing.

plotly.js is about 4.8 MB, the data of a page a few hundred kB.  Where the page gets it
(:data:`PLOTLY_MODES`):

``shared`` (what the commands write by default)
    One copy, :func:`plotly_file_name` (``plotly-<version>.min.js``), at the top of the
    output folder, which every page of the folder loads by a relative path: a
    ``reproduce`` folder holds one copy for its three pages.  The page opens offline, from
    the folder; moved away alone it says what is missing.
``cdn``
    From plotly's CDN (``cdn.plot.ly``, the version of the installed plotly, checked by a
    subresource-integrity hash): the smallest page, which needs the network to open.
``inline``
    plotly.js inside the page: one self-contained file, about 5 MB, that opens anywhere.
"""

from __future__ import annotations

import html
import json
import math
import sys
from collections.abc import Mapping, Sequence
from functools import lru_cache
from typing import Any

import numpy as np

from ..errors import InputError
from .data import (
    COLORS,
    COUNTER_JIB,
    DEFAULT_FPS,
    TOWER_TOP,
    ViewRun,
    scene_geometry,
    slack_rope_curve,
)

PLOTLY_MODES = ("shared", "cdn", "inline")
"""Where a page gets plotly.js (the module docstring); ``shared`` is the commands' default."""
TOP_MARGIN = 36
"""Pixels above the plots: plotly's mode bar (about 25 px high) sits there, over no plot.
(The page's own button style is scoped to its controls: applied to the mode bar's buttons
too, it spread the bar over the whole width of the time plots.)"""

# Rows of the time plots: (label, column of q or u, scale).  Swing angles in degrees.
PLOTS: tuple[tuple[str, str, int, float], ...] = (
    ("θ1 [deg]", "q", 3, 180.0 / math.pi),
    ("θ2 [deg]", "q", 4, 180.0 / math.pi),
    ("T [N m]", "u", 0, 1.0),
    ("Fx [N]", "u", 1, 1.0),
    ("Fl [N]", "u", 2, 1.0),
)


def _nums(a: np.ndarray, digits: int = 6) -> list[float | None]:
    """Rounded floats for JSON (micrometres are plenty), NaN and infinities as null."""
    r = np.round(np.asarray(a, dtype=np.float64), digits)
    return [float(v) if math.isfinite(v) else None for v in r.tolist()]


def _frames(run: ViewRun, jib: float) -> dict[str, Any]:
    """Everything the script needs to draw one run at each frame (no maths in the page)."""
    a = run.q[:, 0]
    ca, sa = np.cos(a), np.sin(a)
    trolley = run.trolley()
    p = run.payload()
    out: dict[str, Any] = {
        "name": run.name,
        "t": _nums(run.t),
        "jx": _nums(jib * ca),
        "jy": _nums(jib * sa),
        "cx": _nums(-COUNTER_JIB * jib * ca),
        "cy": _nums(-COUNTER_JIB * jib * sa),
        "tx": _nums(trolley[:, 0]),
        "ty": _nums(trolley[:, 1]),
        "px": _nums(p[:, 0]),
        "py": _nums(p[:, 1]),
        "pz": _nums(p[:, 2]),
        # frame index -> the slack rope's curve [xs, ys, zs]; taut frames are not listed
        "slack": {
            str(i): [_nums(c) for c in slack_rope_curve(trolley[i], p[i], run.q[i, 2], r).T]
            for i, r in zip(
                np.flatnonzero(run.slack()),
                np.column_stack([ca, sa, np.zeros_like(ca)])[run.slack()],
                strict=True,
            )
        },
    }
    if run.trolley_stops is not None:  # [[x at x_min, x at x_max], [y ...]] per frame
        lo, hi = run.trolley_stops
        out["tbx"] = [_nums(lo * ca), _nums(hi * ca)]
        out["tby"] = [_nums(lo * sa), _nums(hi * sa)]
    stops = run.rope_stop_positions()
    if stops is not None:  # (N, 2, 3): l_min, l_max along the rope
        out["rbx"] = [_nums(stops[:, 0, 0]), _nums(stops[:, 1, 0])]
        out["rby"] = [_nums(stops[:, 0, 1]), _nums(stops[:, 1, 1])]
        out["rbz"] = [_nums(stops[:, 0, 2]), _nums(stops[:, 1, 2])]
    return out


HORIZONTAL_SPACING = 0.07
VERTICAL_SPACING = 0.025
COLUMN_WIDTHS = (0.6, 0.4)
"""The grid of the page's figure: the 3-D scene on the left over every row, one time plot
per row of :data:`PLOTS` on the right (fractions of the page's width and height)."""


def _grid() -> tuple[dict[str, list[float]], list[tuple[list[float], list[float]]]]:
    """The scene's domain and each time plot's (x, y) domain, top row first.

    The arithmetic of plotly's ``make_subplots`` for this grid (``start_cell`` top-left,
    no insets), step by step, so that the page's figure is the one plotly would lay out to
    the last bit.
    """
    rows = len(PLOTS)
    total = float(sum(COLUMN_WIDTHS))
    widths = [(1.0 - HORIZONTAL_SPACING * (2 - 1)) * (w / total) for w in COLUMN_WIDTHS]
    heights = [(1.0 - VERTICAL_SPACING * (rows - 1)) / rows] * rows
    grid = [
        [(sum(widths[:c]) + c * HORIZONTAL_SPACING, sum(heights[:r]) + r * VERTICAL_SPACING)
         for c in range(2)]
        for r in range(rows)[::-1]
    ]  # fmt: skip

    def clamp(v: float) -> float:  # plotly's rounding of values within 0.01 of [0, 1]
        return 0.0 if -0.01 < v < 0.0 else 1.0 if 1.0 < v < 1.01 else v

    def domain(r: int, c: int, span: int) -> tuple[list[float], list[float]]:
        x = [grid[r][c][0] + 0.0, grid[r][c][0] + widths[c] - 0.0]
        y = [clamp(grid[r + span - 1][c][1] + 0.0), clamp(grid[r][c][1] + heights[-1 - r] - 0.0)]
        return x, y

    sx, sy = domain(0, 0, rows)
    return {"x": sx, "y": sy}, [domain(r, 1, 1) for r in range(rows)]


def _typed(values: np.ndarray) -> Any:
    """A numpy array as plotly writes it into a figure's JSON (``to_typed_array_spec``):
    ``{"dtype": "f8", "bdata": base64}`` of its bytes; an empty one as ``[]``."""
    import base64

    v = np.array(values, order="C")
    if v.size == 0:
        return []
    kind = {"float64": "f8", "float32": "f4"}[str(v.dtype)]  # the view's arrays are floats
    return {"dtype": kind, "bdata": base64.b64encode(v.tobytes()).decode("ascii")}


def _trace(kind: str, on: dict[str, str], **props: Any) -> dict[str, Any]:
    """One trace as plotly's ``to_json`` gives it: the properties in alphabetical order
    (as plotly's trace classes set them), nested ones too, then ``type`` and the subplot."""
    out = {
        k: dict(sorted(v.items())) if isinstance(v, dict) and "bdata" not in v else v
        for k, v in sorted(props.items())
    }
    return {**out, "type": kind, **on}


def _template() -> dict[str, Any] | None:
    """The layout's ``template`` as plotly's ``to_json`` writes it: plotly's default
    template, ``plotly``, read from its file (:func:`_plotly_template`); another one (a
    program that imported ``plotly.io`` set another default) through plotly's objects, and
    None for no template."""
    pio = sys.modules.get("plotly.io")
    if pio is not None and getattr(pio.templates, "default", "plotly") != "plotly":
        import plotly.graph_objects as go

        found: dict[str, Any] | None = go.Figure().to_dict()["layout"].get("template")
        return found
    return _plotly_template()


@lru_cache(maxsize=1)
def _plotly_template() -> dict[str, Any]:
    """plotly's template ``plotly`` as a figure's JSON holds it: its file's ``data``, then
    its ``layout``."""
    import os

    import plotly

    folder = os.path.join(os.path.dirname(plotly.__file__), "package_data", "templates")
    with open(os.path.join(folder, "plotly.json"), encoding="utf-8") as fh:
        raw = json.load(fh)
    return {"data": raw["data"], "layout": raw["layout"]}


def _plotly_json(figure: dict[str, Any]) -> str:
    """``figure`` as JSON text the way plotly writes a figure with its ``json`` engine:
    compact, NaN and infinities as ``null``, and ``<``, ``>``, ``/`` escaped so that the
    text can sit inside a script element."""
    text = json.dumps(figure, separators=(",", ":"))
    if "NaN" in text or "Infinity" in text:
        text = json.dumps(json.loads(text, parse_constant=lambda _: None), separators=(",", ":"))
    for unsafe, safe in (("<", "\\u003c"), (">", "\\u003e"), ("/", "\\u002f")):
        text = text.replace(unsafe, safe)
    return text


def _figure(runs: Sequence[ViewRun], geo: dict[str, float]) -> tuple[str, list[dict[str, int]]]:
    """The figure at t = 0 as JSON text (what plotly's ``make_subplots`` and graph objects
    give for it, byte for byte, without building them: they cost a warm ``simulate`` about
    0.2 s), and per run the indices of the traces that move."""
    rows = len(PLOTS)
    scene_domain, domains = _grid()
    scene = {"scene": "scene"}
    depth, top = geo["depth"], TOWER_TOP
    # the tower: a mast from the ground to the top, shared by every run (all slew about z)
    data: list[dict[str, Any]] = [
        _trace(
            "scatter3d",
            scene,
            x=[0, 0],
            y=[0, 0],
            z=[-depth, top],
            mode="lines",
            line={"color": "#555555", "width": 9},
            name="mast",
            showlegend=False,
            hoverinfo="skip",
        )
    ]
    targets: list[np.ndarray] = []
    for run in runs:
        tp = run.target_position()
        if tp is not None and not any(np.allclose(tp, o, atol=1e-6) for o in targets):
            targets.append(tp)
    for i, tp in enumerate(targets):
        data.append(
            _trace(
                "scatter3d",
                scene,
                x=[float(tp[0])],
                y=[float(tp[1])],
                z=[float(tp[2])],
                mode="markers",
                marker={"symbol": "diamond-open", "size": 9, "color": "#000000"},
                name="target",
                legendgroup="target",
                showlegend=i == 0,
                hovertemplate="target<extra></extra>",
            )
        )
    moving: list[dict[str, int]] = []
    for k, run in enumerate(runs):
        color = COLORS[k % len(COLORS)]
        group = f"run{k}"
        idx: dict[str, int] = {}
        p = run.payload()
        idx["trail"] = len(data)
        data.append(
            _trace(
                "scatter3d",
                scene,
                x=_typed(p[:1, 0]),
                y=_typed(p[:1, 1]),
                z=_typed(p[:1, 2]),
                mode="lines",
                line={"color": color, "width": 2, "dash": "dot"},
                opacity=0.7,
                name=f"{run.name} payload path",
                legendgroup=group,
                showlegend=False,
                hoverinfo="skip",
            )
        )
        idx["jib"] = len(data)
        # counter-jib end -> jib tip -> tower top -> counter-jib end: the jib and its ties
        data.append(
            _trace(
                "scatter3d",
                scene,
                x=[0.0] * 4,
                y=[0.0] * 4,
                z=[0.0, 0.0, top, 0.0],
                mode="lines",
                line={"color": color, "width": 5},
                name=f"{run.name} jib",
                legendgroup=group,
                showlegend=False,
                hoverinfo="skip",
            )
        )
        idx["rope"] = len(data)
        # trolley (small square) -> payload (big ball), joined by the hoisting rope
        data.append(
            _trace(
                "scatter3d",
                scene,
                x=[0.0, float(p[0, 0])],
                y=[0.0, float(p[0, 1])],
                z=[0.0, float(p[0, 2])],
                mode="lines+markers",
                line={"color": "#333333", "width": 3},
                marker={"size": [5, 11], "color": color, "symbol": ["square", "circle"]},
                name=run.name,
                legendgroup=group,
                showlegend=True,
                hoverinfo="skip",
            )
        )
        idx["slack"] = len(data)
        # the rope where it is slack: a sagging dashed curve, empty while the rope is taut
        data.append(
            _trace(
                "scatter3d",
                scene,
                x=[],
                y=[],
                z=[],
                mode="lines",
                line={"color": "#333333", "width": 3, "dash": "dash"},
                name=f"{run.name} slack rope",
                legendgroup=group,
                showlegend=False,
                hoverinfo="skip",
            )
        )
        for key, stops, symbol, what in (
            ("trolley_stops", run.trolley_stops, "square-open", "trolley buffers"),
            ("rope_stops", run.rope_stops, "x", "rope end stops"),
        ):
            if stops is None:
                continue
            idx[key] = len(data)
            data.append(
                _trace(
                    "scatter3d",
                    scene,
                    x=[0.0, 0.0],
                    y=[0.0, 0.0],
                    z=[0.0, 0.0],
                    mode="markers",
                    marker={"size": 6, "color": "#000000", "symbol": symbol},
                    name=f"{run.name} {what} at {stops[0]:g} m, {stops[1]:g} m",
                    legendgroup=group,
                    showlegend=True,
                    hovertemplate=f"{what}<extra></extra>",
                )
            )
        for row, (_, which, col, scale) in enumerate(PLOTS, start=1):
            series = (run.q if which == "q" else run.u)[:, col] * scale
            n = "" if row == 1 else str(row)
            data.append(
                _trace(
                    "scatter",
                    {"xaxis": f"x{n}", "yaxis": f"y{n}"},
                    x=_typed(np.round(run.t, 6)),
                    y=_typed(np.round(series, 6)),
                    mode="lines",
                    line={"color": color, "width": 1.5},
                    name=run.name,
                    legendgroup=group,
                    showlegend=False,
                    hovertemplate=f"{html.escape(run.name)}: %{{y:.4g}} at t = %{{x:.2f}} s"
                    "<extra></extra>",
                )
            )
        moving.append(idx)
    duration = max(r.duration for r in runs)
    t0 = min(float(r.t[0]) for r in runs)
    template = _template()
    layout: dict[str, Any] = {} if template is None else {"template": template}
    layout["scene"] = {"domain": scene_domain}
    for row, ((label, *_), (x, y)) in enumerate(zip(PLOTS, domains, strict=True), start=1):
        n = "" if row == 1 else str(row)
        # shared time axes: each matches the bottom one, whose tick labels alone are shown
        xaxis: dict[str, Any] = {"anchor": f"y{n}", "domain": x}
        if row < rows:
            xaxis.update(matches=f"x{rows}", showticklabels=False)
        xaxis["range"] = [t0, duration]
        if row == rows:
            xaxis["title"] = {"text": "time t [s]"}
        layout[f"xaxis{n}"] = xaxis
        layout[f"yaxis{n}"] = {"anchor": f"x{n}", "domain": y, "title": {"text": label}}
    span = {k: geo[f"{k}1"] - geo[f"{k}0"] for k in "xyz"}
    big = max(span.values())
    mid = 0.5 * (geo["x0"] + geo["x1"]), 0.5 * (geo["y0"] + geo["y1"])
    view = math.atan2(mid[1], mid[0]) if math.hypot(*mid) > 1e-9 else 0.0
    # look from a quarter turn behind the jib's mean direction, from above, so slew is sideways
    eye_dir = view - 1.1
    # an axis's title first, as plotly sets a nested property before the plain ones
    axis = {"showspikes": False, "gridcolor": "#dddddd", "zerolinecolor": "#bbbbbb"}
    layout["scene"].update(
        xaxis={"title": {"text": "x [m]"}, **axis, "range": [geo["x0"], geo["x1"]]},
        yaxis={"title": {"text": "y [m]"}, **axis, "range": [geo["y0"], geo["y1"]]},
        zaxis={
            "title": {"text": "z [m] (0 at the jib)"},
            **axis,
            "range": [geo["z0"], geo["z1"]],
            "showbackground": True,
            "backgroundcolor": "#eef3e8",
        },
        aspectratio={k: span[k] / big for k in "xyz"},
        camera={
            "eye": {"x": 1.9 * math.cos(eye_dir), "y": 1.9 * math.sin(eye_dir), "z": 0.6},
            "center": {"x": 0, "y": 0, "z": -0.12},
        },
        aspectmode="manual",
        uirevision="keep",
    )
    layout.update(
        legend={"x": 0.01, "y": 0.99, "bgcolor": "rgba(255,255,255,0.7)"},
        margin={"l": 10, "r": 20, "t": TOP_MARGIN, "b": 45},
        paper_bgcolor="white",
        plot_bgcolor="white",
        uirevision="keep",
        hovermode="closest",
    )
    return _plotly_json({"data": data, "layout": layout}), moving


CURSOR_AXES = {"x": "xaxis", "top": "yaxis", "bottom": f"yaxis{len(PLOTS)}"}
"""Layout names of the time plots' axes that bound the time cursor: the top plot's x and
y axes and the bottom plot's y axis."""


_STYLE = """
html, body { margin: 0; height: 100%; font-family: system-ui, sans-serif; color: #222; }
body { display: flex; flex-direction: column; }
header { display: flex; flex-wrap: wrap; align-items: center; gap: 0.6em 1.2em;
         padding: 0.5em 1em; border-bottom: 1px solid #ddd; background: #fafafa; }
h1 { font-size: 1.05em; margin: 0; font-weight: 600; }
#controls { display: flex; align-items: center; gap: 0.6em; flex: 1; min-width: 320px; }
#time { flex: 1; min-width: 160px; }
#readout { font-variant-numeric: tabular-nums; min-width: 10em; }
#controls button { min-width: 5.5em; padding: 0.25em 0.8em; font-size: 0.95em; }
#stage { flex: 1; min-height: 520px; position: relative; }
#plot { position: absolute; inset: 0; }
#cursor { position: absolute; width: 0; border-left: 2px solid #c00000; pointer-events: none;
          display: none; }
"""

_SCRIPT = r"""
(function () {
  "use strict";
  const D = JSON.parse(document.getElementById("jibsway-data").textContent);
  const gd = document.getElementById("plot");
  const slider = document.getElementById("time");
  const readout = document.getElementById("readout");
  const playButton = document.getElementById("play");
  const speedSelect = document.getElementById("speed");
  const cursor = document.getElementById("cursor");
  let time = D.t0, playing = false, speed = 1, lastWall = null, drawn = null;

  function frameIndex(t, time) {  // the frame nearest to time, clamped to the run
    const n = t.length;
    if (time <= t[0]) return 0;
    if (time >= t[n - 1]) return n - 1;
    let lo = 0, hi = n - 1;
    while (hi - lo > 1) { const mid = (lo + hi) >> 1; if (t[mid] <= time) lo = mid; else hi = mid; }
    return (time - t[lo] <= t[hi] - time) ? lo : hi;
  }

  // The time cursor is a line over the time plots, not a plotly shape: moving a shape makes
  // plotly recompute every trace, which costs more than drawing the 3-D scene.
  let cursorAt = null;
  function placeCursor() {
    const L = gd._fullLayout;
    if (!L || !L._size || !L[D.axes.x]) return;
    const s = L._size, ax = L[D.axes.x], r = ax.range;
    const top = L[D.axes.top].domain[1], bottom = L[D.axes.bottom].domain[0];
    const f = (time - r[0]) / (r[1] - r[0]);
    cursor.style.left = (s.l + (ax.domain[0] + f * (ax.domain[1] - ax.domain[0])) * s.w) + "px";
    cursor.style.top = (s.t + (1 - top) * s.h) + "px";
    cursor.style.height = ((top - bottom) * s.h) + "px";
    cursor.style.display = (f < 0 || f > 1) ? "none" : "block";
    cursorAt = time;
  }

  function draw() {
    const upd = {x: [], y: [], z: [], mode: []}, traces = [];
    D.runs.forEach(function (r, k) {
      const i = frameIndex(r.t, time), m = D.moving[k];
      const slack = r.slack[String(i)] || [[], [], []];
      traces.push(m.trail, m.jib, m.rope, m.slack);
      upd.x.push(r.px.slice(0, i + 1), [r.cx[i], r.jx[i], 0, r.cx[i]], [r.tx[i], r.px[i]],
                 slack[0]);
      upd.y.push(r.py.slice(0, i + 1), [r.cy[i], r.jy[i], 0, r.cy[i]], [r.ty[i], r.py[i]],
                 slack[1]);
      upd.z.push(r.pz.slice(0, i + 1), [0, 0, D.top, 0], [0, r.pz[i]], slack[2]);
      // a slack rope: the straight rope keeps its trolley and payload markers only
      upd.mode.push("lines", "lines", slack[0].length ? "markers" : "lines+markers", "lines");
      if (m.trolley_stops !== undefined) {
        traces.push(m.trolley_stops);
        upd.x.push([r.tbx[0][i], r.tbx[1][i]]);
        upd.y.push([r.tby[0][i], r.tby[1][i]]);
        upd.z.push([0, 0]);
        upd.mode.push("markers");
      }
      if (m.rope_stops !== undefined) {
        traces.push(m.rope_stops);
        upd.x.push([r.rbx[0][i], r.rbx[1][i]]);
        upd.y.push([r.rby[0][i], r.rby[1][i]]);
        upd.z.push([r.rbz[0][i], r.rbz[1][i]]);
        upd.mode.push("markers");
      }
    });
    slider.value = time;
    readout.textContent = "t = " + time.toFixed(2) + " s / " + D.duration.toFixed(2) + " s";
    drawn = time;
    placeCursor();
    return Plotly.restyle(gd, upd, traces);
  }

  function setTime(t) {
    time = Math.min(Math.max(Number(t), D.t0), D.duration);
    return draw();
  }

  function tick(now) {
    if (playing) {
      if (lastWall !== null) time += (now - lastWall) / 1000 * speed;
      lastWall = now;
      if (time >= D.duration) { time = D.duration; pause(); }
      if (time !== drawn) draw();
    }
    window.requestAnimationFrame(tick);
  }

  function play() {
    if (time >= D.duration) time = D.t0;  // play at the end starts again
    playing = true; lastWall = null; playButton.textContent = "Pause";
  }
  function pause() { playing = false; lastWall = null; playButton.textContent = "Play"; }
  function setSpeed(s) { speed = Number(s); speedSelect.value = String(speed); }

  playButton.addEventListener("click", function () { if (playing) pause(); else play(); });
  slider.addEventListener("input", function () { setTime(slider.value); });
  speedSelect.addEventListener("change", function () { speed = Number(speedSelect.value); });
  document.addEventListener("keydown", function (e) {
    if (e.key === " " && e.target.tagName !== "SELECT") {
      e.preventDefault(); if (playing) pause(); else play();
    }
  });

  // For tests and scripts: the state of the page and the payload positions as drawn.
  window.jibswayView = {
    setTime: setTime,
    time: function () { return time; },
    duration: D.duration,
    runs: D.runs.map(function (r) { return r.name; }),
    payload: function (k) {
      const tr = gd.data[D.moving[k].rope];
      return [tr.x[1], tr.y[1], tr.z[1]];
    },
    rope: function (k) {  // how the rope is drawn now: taut (a line) or slack (a curve)
      const m = D.moving[k], curve = gd.data[m.slack];
      return {mode: gd.data[m.rope].mode, slackPoints: curve.x.length,
              slackDash: curve.line.dash};
    },
    stops: function (k, which) {  // "trolley_stops" or "rope_stops": the markers as drawn
      const j = D.moving[k][which];
      if (j === undefined) return null;
      const tr = gd.data[j];
      return [[tr.x[0], tr.y[0], tr.z[0]], [tr.x[1], tr.y[1], tr.z[1]]];
    },
    play: play, pause: pause, playing: function () { return playing; },
    setSpeed: setSpeed, speed: function () { return speed; },
    cursor: function () {  // the time the cursor shows, and where it is [px]
      return {time: cursorAt, left: parseFloat(cursor.style.left), shown: cursor.style.display};
    },
    ready: false
  };
  if (typeof Plotly === "undefined") {  // a page of the shared mode moved from its folder
    gd.textContent = "This page needs " + D.plotly + " beside it, as it was written; " +
      "or write it again with --plotly inline (one self-contained file) or --plotly cdn.";
    gd.style.padding = "2em";
    return;
  }
  Plotly.newPlot(gd, D.figure.data, D.figure.layout,
                 {responsive: true, displaylogo: false, scrollZoom: true})
    .then(draw)
    .then(function () {
      gd.on("plotly_afterplot", placeCursor);  // after zooms and resizes
      gd.on("plotly_relayout", placeCursor);
      window.jibswayView.ready = true;
      window.requestAnimationFrame(tick);
    });
})();
"""

SPEEDS = (0.1, 0.25, 0.5, 1.0, 2.0, 4.0)


def plotly_file_name() -> str:
    """The shared copy's file name, ``plotly-<version>.min.js`` (the installed plotly's
    plotly.js): pages written by another version load their own copy."""
    import plotly.offline

    return f"plotly-{plotly.offline.get_plotlyjs_version()}.min.js"


def plotly_file() -> str:
    """The text of the shared copy (:func:`plotly_file_name`): plotly's bundled plotly.js."""
    import plotly.offline

    return str(plotly.offline.get_plotlyjs())


def plotly_file_bytes() -> bytes:
    """:func:`plotly_file` as the bytes of its file (UTF-8), read as they are: what the
    ``shared`` mode writes, without decoding 4.8 MB to text and encoding it back."""
    import os
    import pkgutil

    data = pkgutil.get_data("plotly", os.path.join("package_data", "plotly.min.js"))
    return data if data is not None else plotly_file().encode("utf-8")


def check_mode(mode: str) -> str:
    """``mode`` if it is one of :data:`PLOTLY_MODES`; an :class:`InputError` otherwise."""
    if mode not in PLOTLY_MODES:
        raise InputError("--plotly", f"must be one of {', '.join(PLOTLY_MODES)}, got {mode!r}")
    return mode


def _plotly_tag(mode: str, shared_at: str) -> str:
    """The ``<script>`` element that loads plotly.js in ``mode`` (:data:`PLOTLY_MODES`)."""
    import base64
    import hashlib

    import plotly.offline

    if mode == "inline":
        return f"<script>{plotly_file()}</script>"
    if mode == "shared":
        return f'<script charset="utf-8" src="{html.escape(shared_at)}"></script>'
    if mode == "cdn":
        version = plotly.offline.get_plotlyjs_version()
        digest = hashlib.sha256(plotly_file().encode("utf-8")).digest()
        sri = "sha256-" + base64.b64encode(digest).decode()
        return (
            f'<script charset="utf-8" src="https://cdn.plot.ly/plotly-{version}.min.js" '
            f'integrity="{sri}" crossorigin="anonymous"></script>'
        )
    raise AssertionError(check_mode(mode))


def shared_path(page: str) -> str:
    """The relative URL from the page at ``page`` (a path inside an output folder, with
    ``/``: ``runs/fig2/view.html``) to the shared copy at the folder's top."""
    depth = page.count("/")
    return "../" * depth + plotly_file_name()


def view_pages(
    pages: Mapping[str, tuple[Sequence[ViewRun], str]], plotly: str = "shared"
) -> dict[str, str | bytes]:
    """The files of the views of one output folder: each page, and in the ``shared`` mode
    the one copy of plotly.js at the folder's top that they all load.

    Parameters
    ----------
    pages
        Path inside the output folder (``kept/view.html``) -> (runs, title).
    plotly
        One of :data:`PLOTLY_MODES`.

    Returns
    -------
    dict
        Path inside the output folder -> the page's text, and plotly.js's bytes (the
        ``shared`` mode), for :meth:`jibsway.output.OutputFolder.write`.
    """
    check_mode(plotly)  # before any page is drawn
    files: dict[str, str | bytes] = {
        name: view_html(runs, title, plotly=plotly, shared_at=shared_path(name))
        for name, (runs, title) in pages.items()
    }
    if plotly == "shared" and files:
        files[plotly_file_name()] = plotly_file_bytes()
    return files


def view_html(
    runs: Sequence[ViewRun],
    title: str = "jibsway view",
    fps: float = DEFAULT_FPS,
    *,
    plotly: str = "inline",
    shared_at: str | None = None,
) -> str:
    """The page showing ``runs`` overlaid in one scene, as an HTML string.

    Parameters
    ----------
    runs
        The runs to draw, each downsampled to ``fps`` frames per second of simulated time.
    title
        Shown in the page's header and tab.
    fps
        Frames per second of simulated time kept from each trajectory.
    plotly
        Where the page gets plotly.js, one of :data:`PLOTLY_MODES` (see the module
        docstring); ``inline`` (the default here) makes one self-contained file.
    shared_at
        In the ``shared`` mode, the relative URL of the shared copy (default: the file
        :func:`plotly_file_name` beside the page); :func:`view_pages` sets it.

    Returns
    -------
    str
        HTML with the data inlined; with plotly.js inlined, it opens offline from a file.

    Raises
    ------
    InputError
        Without runs, or for an unknown ``plotly`` mode.
    """
    if not runs:
        raise InputError("runs", "give at least one run to view")
    where = shared_at if shared_at is not None else plotly_file_name()
    script = _plotly_tag(plotly, where)
    small = [r.downsample(fps) for r in runs]
    geo = scene_geometry(small)
    figure, moving = _figure(small, geo)
    t0 = min(float(r.t[0]) for r in small)
    duration = max(r.duration for r in small)
    data = (
        '{"figure":'
        + figure
        + ',"runs":'
        + json.dumps([_frames(r, geo["jib"]) for r in small], allow_nan=False)
        + f',"moving":{json.dumps(moving)},"axes":{json.dumps(CURSOR_AXES)},'
        + f'"top":{TOWER_TOP},"t0":{t0!r},"plotly":{json.dumps(where)},'
        + f'"duration":{duration!r}}}'
    )
    # "</" inside a script element would end it; "<\/" is the same JSON string
    data = data.replace("</", "<\\/")
    step = 1.0 / fps
    options = "".join(
        f'<option value="{s:g}"{" selected" if s == 1.0 else ""}>{s:g}×</option>' for s in SPEEDS
    )
    safe_title = html.escape(title)
    return f"""<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>{safe_title}</title>
<style>{_STYLE}</style>
{script}
</head>
<body>
<header>
<h1>{safe_title}</h1>
<div id="controls">
<button id="play" type="button" title="play / pause (space)">Play</button>
<input id="time" type="range" min="{t0!r}" max="{duration!r}" step="{step!r}" value="{t0!r}"
 aria-label="time">
<span id="readout">t = {t0:.2f} s</span>
<label>speed <select id="speed">{options}</select></label>
</div>
</header>
<div id="stage"><div id="plot"></div><div id="cursor"></div></div>
<script type="application/json" id="jibsway-data">{data}</script>
<script>{_SCRIPT}</script>
</body>
</html>
"""
