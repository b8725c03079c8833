"""The operator's report: one self-contained HTML page (no network, opens from a USB stick).

Header with the verdict in its colour, the notes, an interactive WebGL view of the cloud,
skeleton, pruning points and models, the tables of numbers and pruning points, the static
PNG (also the 3D view's stand-in without WebGL) and the configuration. Geometry is
embedded as base64 uint16 quantised on the bounding box (about 0.03 mm steps on a 2 m
tree): a 60 000-point cloud costs about 0.7 MB of the page.
"""

from __future__ import annotations

import base64
import html
import json
from typing import Any

import numpy as np

from station.report.report_data import LABELS, ReportData, flatten_config, format_value
from station.report.static_views import render_static_png
from station.report.viewer_script import script

# The models take hues no skeleton label or marker uses, so they stand out from both.
COLORS = {"trunk": "#2b59c3", "primary": "#f28e00", "lateral": "#3aa655",
          "pruning": "#e3001b", "model": "#12a4b4", "pruned": "#7d55c7"}
LINE_WIDTHS_PX = {"trunk": 4.0, "primary": 4.0, "lateral": 2.0}
LEVEL_TEXT = {"ok": "OK", "check": "CHECK", "fail": "FAIL"}
_Q = 65535


def _b64(a: np.ndarray) -> str:
    return base64.b64encode(np.ascontiguousarray(a).tobytes()).decode("ascii")


class _Quantiser:
    """Positions as uint16 steps over the report's bounding box, per axis."""

    def __init__(self, lo: np.ndarray, hi: np.ndarray) -> None:
        self.lo = np.asarray(lo, dtype=float)
        self.step = np.maximum(np.asarray(hi, dtype=float) - self.lo, 1e-6) / _Q

    def encode(self, pts: np.ndarray) -> str:
        q = np.rint((np.asarray(pts, dtype=float) - self.lo) / self.step)
        return _b64(np.clip(q, 0, _Q).astype("<u2"))


def _mesh_json(quant: _Quantiser, verts: np.ndarray, tris: np.ndarray) -> dict[str, Any]:
    small = len(verts) <= 65535
    return {"nv": len(verts), "nt": len(tris), "q": quant.encode(verts),
            "idx": "u16" if small else "u32",
            "tri": _b64(tris.astype("<u2" if small else "<u4"))}


def _round(values: Any, digits: int = 5) -> list[float]:
    return [round(float(v), digits) for v in values]


def viewer_payload(data: ReportData) -> dict[str, Any]:
    """Everything the 3D viewer draws, as a JSON-able dict."""
    lo, hi = data.bounds()
    quant = _Quantiser(lo, hi)
    return {
        "lo": _round(quant.lo, 7), "step": [float(s) for s in quant.step],
        "labels": list(LABELS), "colors": COLORS, "widths": LINE_WIDTHS_PX,
        "cloud": {"n": len(data.cloud_points), "q": quant.encode(data.cloud_points),
                  "rgb": _b64(data.cloud_colors.astype(np.uint8))},
        "skeleton": {"n": len(data.skeleton_nodes), "q": quant.encode(data.skeleton_nodes),
                     "parent": _b64(data.skeleton_parent.astype("<i4")),
                     "label": _b64(data.label_codes)},
        "model": _mesh_json(quant, data.model_vertices, data.model_triangles),
        "pruned": _mesh_json(quant, data.pruned_vertices, data.pruned_triangles),
        "pruning": [{"id": p["id"], "position": _round(p["position"])}
                    for p in data.pruning_points],
    }


def _script_json(obj: Any) -> str:
    """JSON safe inside a <script> element (no '</script>' can appear)."""
    text = json.dumps(obj, separators=(",", ":"), ensure_ascii=True)
    return text.replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026")


def _e(value: Any) -> str:
    return html.escape(str(value), quote=True)


def _m(value: Any, digits: int = 3) -> str:
    return "n/a" if value is None else f"{float(value):.{digits}f}"


def _pruning_table(data: ReportData) -> str:
    """One row per point, ids as in pruning_points.json; lengths in m (3 decimals, i.e.
    millimetres), radii in mm (1 decimal); each point's flags (hover: the reasons) and
    confidence."""
    if not data.pruning_points:
        return "<p class='empty'>No pruning points: no primary branch was found.</p>"
    rows = []
    for p in data.pruning_points:
        x, y, z = p["position"]
        radius = p.get("branch_radius")
        flags = p.get("flags") or []
        rows.append(
            f"<tr data-pid='{p['id']}' title='Click to look at point {p['id']}'>"
            f"<td class='pid'>{p['id']}</td><td>{_e(p.get('branch_id', 'n/a'))}</td>"
            f"<td>{x:.3f}</td><td>{y:.3f}</td><td>{z:.3f}</td>"
            f"<td>{_m(p.get('distance_from_branch_start'))}</td>"
            f"<td>{_m(p.get('branch_length'))}</td>"
            f"<td>{'n/a' if radius is None else f'{1000 * radius:.1f}'}</td>"
            f"<td class='{'flagged' if flags else 'clear'}' "
            f"title='{_e('; '.join(p.get('flag_reasons', [])))}'>"
            f"{_e(', '.join(flags)) if flags else 'none'}</td>"
            f"<td>{_m(p.get('confidence'), 2)}</td></tr>")
    return ("<table class='pruning'><thead><tr><th>id</th><th>primary</th>"
            "<th>x (m)</th><th>y (m)</th><th>z (m)</th><th>along branch (m)</th>"
            "<th>branch length (m)</th><th>branch radius (mm)</th><th>flags</th>"
            "<th>confidence</th></tr></thead><tbody>" + "".join(rows) + "</tbody></table>"
            "<p class='help'>id: the point's <code>id</code> in pruning_points.json; primary: "
            "its <code>branch_id</code>. Station frame, z up from the ground. A robot cuts "
            "unattended only at points without flags.</p>")


def _header_facts(data: ReportData) -> str:
    """What tells two reports apart: session, capture time, software, calibration."""
    facts = [("session", data.session_id or data.title), ("captured", data.captured_utc),
             ("software", data.software_version and f"jujube-station {data.software_version}"),
             ("view-0 pose", data.calibration)]
    items = "".join(f"<div><dt>{k}</dt><dd>{_e(v)}</dd></div>" for k, v in facts if v)
    return f"<dl class='facts'>{items}</dl>"


def _numbers_table(data: ReportData) -> str:
    if not data.numbers:
        return "<p class='empty'>No numbers recorded.</p>"
    rows = "".join(f"<tr><th>{_e(k)}</th><td>{_e(format_value(v))}</td></tr>"
                   for k, v in data.numbers)
    return f"<table class='numbers'><tbody>{rows}</tbody></table>"


def _config_table(data: ReportData) -> str:
    rows = flatten_config(data.config_summary)
    if not rows:
        return "<p class='empty'>No configuration recorded.</p>"
    body = "".join(f"<tr><th>{_e(k)}</th><td>{_e(v)}</td></tr>" for k, v in rows)
    return f"<table class='config'><tbody>{body}</tbody></table>"


def _notes(data: ReportData) -> str:
    if not data.notes:
        return ""
    items = "".join(f"<li>{_e(n)}</li>" for n in data.notes)
    return f"<section class='notes'><h2>Notes</h2><ul>{items}</ul></section>"


def _layer(name: str, label: str, count: int, unit: str, checked: bool, swatch: str) -> str:
    disabled = count == 0
    state = " disabled" if disabled else (" checked" if checked else "")
    what = "none" if disabled else f"{count:,} {unit}"
    return (f"<label class='layer{' off' if disabled else ''}'>"
            f"<input type='checkbox' data-layer='{name}'{state}> {swatch}"
            f"<span>{label} <small>({what})</small></span></label>")


def _swatch(colour: str, kind: str = "line") -> str:
    return f"<i class='sw sw-{kind}' style='--c:{colour}'></i>"


def _controls(data: ReportData) -> str:
    n_model, n_pruned = len(data.model_triangles), len(data.pruned_triangles)
    n_edges = int((data.skeleton_parent >= 0).sum())
    legend = "".join(f"<li>{_swatch(COLORS[k])} {k}</li>" for k in LABELS)
    cloud_text = f"{len(data.cloud_points):,} of {data.cloud_points_total:,} points shown"
    disabled = "" if n_model or n_pruned else " disabled"
    return f"""
<aside class="controls">
  <h2>Layers</h2>
  {_layer("cloud", "Cloud", len(data.cloud_points), "points", True, _swatch("#8a8a8a", "dot"))}
  {_layer("skeleton", "Skeleton", n_edges, "edges", True, _swatch(COLORS["trunk"]))}
  <ul class="legend">{legend}</ul>
  {_layer("pruning", "Pruning points", len(data.pruning_points), "points", True,
          _swatch(COLORS["pruning"], "marker"))}
  {_layer("pruned", "Model after the cuts", n_pruned, "triangles", False,
          _swatch(COLORS["pruned"], "box"))}
  {_layer("model", "What the cuts remove (ghost)", n_model, "triangles", False,
          _swatch(COLORS["model"], "box"))}
  <div class="buttons"><button type="button" id="models-toggle"{disabled}>Show the models</button>
  </div>
  <h2>View</h2>
  <div class="buttons">
    <button type="button" data-view="reset">Reset</button>
    <button type="button" data-view="front">Front</button>
    <button type="button" data-view="side">Side</button>
    <button type="button" data-view="top">Top</button>
  </div>
  <label class="slider">Point size
    <input type="range" id="point-size" min="1" max="6" step="0.5" value="2"></label>
  <p class="help">Drag: rotate. Shift-drag or right-drag: pan. Wheel: zoom.
  Double-click: reset. Click a row of the pruning table to look at that point.</p>
  <p class="help">{_e(cloud_text)}. Station frame: z up, metres.</p>
</aside>"""


STYLE = """
*{box-sizing:border-box}[hidden]{display:none!important}
body{margin:0;font:15px/1.4 system-ui,-apple-system,"Segoe UI",Roboto,sans-serif;
 color:#222;background:#eceef1}
header.verdict{display:flex;align-items:center;gap:18px;padding:12px 20px;color:#fff}
.level-ok header.verdict{background:#1e8c3c}.level-check header.verdict{background:#d98200}
.level-fail header.verdict{background:#c81e28}
.badge{font-size:30px;font-weight:800;letter-spacing:1px;padding:4px 16px;
 border:3px solid #fff;border-radius:8px}
header h1{margin:0;font-size:22px}header p{margin:2px 0 0;font-size:17px}
.facts{margin:0 0 0 auto;display:grid;grid-template-columns:auto auto;gap:0 10px;
 font-size:13px}.facts div{display:contents}.facts dt{opacity:.8;text-align:right}
.facts dd{margin:0;font-weight:600;max-width:520px;overflow-wrap:anywhere}
main{padding:12px 20px 30px}
section{background:#fff;border-radius:8px;padding:10px 16px;margin:0 0 12px;
 box-shadow:0 1px 2px rgba(0,0,0,.08)}
h2{font-size:16px;margin:6px 0 8px}
.notes ul{margin:0;padding-left:20px}.level-check .notes,.level-fail .notes{
 border-left:6px solid currentColor}
.level-check .notes{color:#8a5300}.level-fail .notes{color:#9c1219}
.notes li{color:#222}
.viewer{display:flex;gap:12px;padding:10px}
#viewer-wrap{position:relative;flex:1;min-width:0;height:clamp(380px,calc(100vh - 250px),760px);
 border:1px solid #ccd;border-radius:6px;overflow:hidden;background:#f6f7f9}
#viewer{width:100%;height:100%;display:block;cursor:grab;touch-action:none}
#viewer:active{cursor:grabbing}
#labels{position:absolute;inset:0;pointer-events:none;overflow:hidden}
.pp-label{position:absolute;font:700 15px/1 system-ui,sans-serif;color:#fff;
 background:#e3001b;padding:3px 6px;border-radius:4px;border:2px solid #fff;
 box-shadow:0 0 0 1px #333}
#fallback-img{width:100%;height:100%;object-fit:contain}
#viewer-wrap.fallback{display:flex;flex-direction:column}
.fallback #fallback-img{flex:1;min-height:0;height:auto}
.fallback #viewer-status{position:static;order:-1;border-radius:0;background:#fff3cd}
#viewer-status{position:absolute;left:10px;bottom:10px;background:rgba(255,255,255,.9);
 padding:4px 8px;border-radius:4px;font-size:13px}
.controls{width:285px;flex:none}
.layer{display:flex;align-items:center;gap:6px;margin:4px 0;cursor:pointer}
.layer.off{opacity:.45}
.legend{list-style:none;margin:0 0 4px 26px;padding:0;font-size:13px}
.sw{display:inline-block;width:22px;height:4px;background:var(--c);vertical-align:middle}
.sw-dot{width:8px;height:8px;border-radius:50%}
.sw-marker{width:16px;height:16px;border-radius:50%;border:3px solid #fff;
 box-shadow:0 0 0 1px #222}
.sw-box{width:18px;height:12px}
.buttons{display:flex;gap:6px;flex-wrap:wrap}
button{font:inherit;padding:4px 12px;border:1px solid #99a;border-radius:4px;background:#f8f8fb;
 cursor:pointer}button:hover{background:#e6e8f0}
.slider{display:block;margin:8px 0;font-size:13px}.slider input{width:100%}
.help{font-size:12.5px;color:#555;margin:8px 0}
.tables{display:flex;gap:12px;flex-wrap:wrap;background:none;box-shadow:none;padding:0}
.tables>div{background:#fff;border-radius:8px;padding:10px 16px;flex:1 1 340px;
 box-shadow:0 1px 2px rgba(0,0,0,.08)}.tables>div.pp{flex:2 1 620px}
table{border-collapse:collapse;width:100%;font-size:14px}
th,td{text-align:left;padding:4px 8px;border-bottom:1px solid #e4e4ea}
table.pruning td{font-variant-numeric:tabular-nums;white-space:nowrap}
table.pruning tbody tr{cursor:pointer}table.pruning tbody tr:hover{background:#fff1f1}
td.pid{font-weight:700;color:#e3001b}td.flagged{color:#9c1219;font-weight:600}
table.numbers th,table.config th{font-weight:500;color:#444;width:55%}
.static img{max-width:100%;height:auto;border:1px solid #ddd}
.empty{color:#666}
details summary{cursor:pointer;font-weight:600}
"""


def render_report_html(data: ReportData, png: bytes | None = None) -> str:
    """The report page. `png`: the static picture if already rendered (else drawn here)."""
    png = render_static_png(data) if png is None else png
    png_uri = "data:image/png;base64," + base64.b64encode(png).decode("ascii")
    level = data.verdict_level
    tree = f"Tree {data.tree_id}" if data.tree_id is not None else "Tree (no id)"
    n_points = len(data.pruning_points)
    headline = f"{tree}: {n_points} pruning point{'s' if n_points != 1 else ''}"
    page_title = f"{LEVEL_TEXT[level]} {tree} - {data.title}"
    return f"""<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>{_e(page_title)}</title>
<style>{STYLE}</style>
<script>{script("error_capture.js")}</script>
</head>
<body class="level-{level}" data-viewer-ready="0">
<header class="verdict">
  <div class="badge" id="verdict-level">{LEVEL_TEXT[level]}</div>
  <div><h1>{_e(headline)}</h1><p id="verdict">{_e(data.verdict)}</p></div>
  {_header_facts(data)}
</header>
<main>
{_notes(data)}
<section class="viewer">
  <div id="viewer-wrap">
    <canvas id="viewer" aria-label="3D view of the tree"></canvas>
    <div id="labels"></div>
    <img id="fallback-img" alt="Static views of the tree" hidden>
    <div id="viewer-status">Loading the 3D view...</div>
    <noscript><p>JavaScript is off: see the static views below.</p></noscript>
  </div>
  {_controls(data)}
</section>
<section class="tables">
  <div class="pp"><h2>Pruning points ({n_points})</h2>{_pruning_table(data)}</div>
  <div><h2>Numbers</h2>{_numbers_table(data)}</div>
</section>
<section class="static"><h2>Static views</h2>
  <img id="static-img" alt="Front, side and top views of the tree" src="{png_uri}">
</section>
<section><details><summary>Configuration</summary>{_config_table(data)}</details></section>
</main>
<pre id="report-errors" hidden>[]</pre>
<script type="application/json" id="report-data">{_script_json(viewer_payload(data))}</script>
<script>{script("viewer.js")}</script>
</body>
</html>
"""
