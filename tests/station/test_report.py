"""The operator's report: self-contained HTML, static PNG, and a real headless browser run."""

from __future__ import annotations

import base64
import dataclasses
import html as html_lib
import json
import os
import re
import shutil
import subprocess
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest

from pipeline.cylinder_mesh import cone_mesh
from pipeline.space_colonization import Skeleton
from station.report import ReportData, ReportDataError, render_report_html, render_static_png
from station.report.html_report import viewer_payload
from station.report.report_data import subsample_indices
from station.report.viewer_script import SCRIPTS, script
from station.report.write_report import write_report

CHROMIUM = Path("/usr/bin/chromium")
BROWSER_TIMEOUT_S = 90


def _cylinder_points(a: np.ndarray, b: np.ndarray, radius: float, n: int,
                     rng: np.random.Generator) -> np.ndarray:
    axis = (b - a) / np.linalg.norm(b - a)
    u = np.cross(axis, [1.0, 0.0, 0.0] if abs(axis[0]) < 0.9 else [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    v = np.cross(axis, u)
    t, phi = rng.uniform(0, 1, n), rng.uniform(0, 2 * np.pi, n)
    return (a + t[:, None] * (b - a) + radius * (np.cos(phi)[:, None] * u
                                                + np.sin(phi)[:, None] * v))


def synthetic_report(n_points: int = 6000, seed: int = 0, level: str = "ok") -> ReportData:
    """A trunk and three primaries (one with a lateral), as cylinders of points."""
    rng = np.random.default_rng(seed)
    nodes = [[0, 0, 0], [0, 0, 0.25], [0, 0, 0.5],  # trunk 0-2
             [0.2, 0.05, 0.75], [0.4, 0.1, 1.0], [0.55, 0.12, 1.2],  # primary A 3-5
             [-0.2, 0.1, 0.8], [-0.35, 0.2, 1.05], [-0.45, 0.25, 1.25],  # primary B 6-8
             [0.0, -0.25, 0.8], [0.05, -0.45, 1.05], [0.1, -0.6, 1.3],  # primary C 9-11
             [0.55, 0.25, 0.95]]  # lateral off A 12
    parent = [-1, 0, 1, 2, 3, 4, 2, 6, 7, 2, 9, 10, 4]
    labels = ["trunk"] * 3 + ["primary"] * 9 + ["lateral"]
    nodes_a = np.asarray(nodes, dtype=float)
    radii = np.array([0.04, 0.037, 0.034] + [0.02, 0.016, 0.012] * 3 + [0.008])
    edges = [(p, c) for c, p in enumerate(parent) if p >= 0]
    per_edge = n_points // len(edges)
    cloud = np.vstack([_cylinder_points(nodes_a[p], nodes_a[c], radii[c], per_edge, rng)
                       for p, c in edges])
    colours = np.clip(np.array([115, 82, 58]) + rng.normal(0, 15, cloud.shape), 0, 255)
    pruning = []
    for pid, (a, b, branch) in enumerate([(4, 5, 1), (7, 8, 2), (10, 11, 3)]):
        pos = nodes_a[a] + 0.3 * (nodes_a[b] - nodes_a[a])
        d = nodes_a[b] - nodes_a[a]
        pruning.append({"id": pid, "branch_id": branch, "position": pos,
                        "direction": d / np.linalg.norm(d), "branch_radius": 0.015,
                        "distance_from_branch_start": 0.5 + 0.01 * pid,
                        "branch_length": 0.8 + 0.01 * pid})
    skel = Skeleton(nodes_a, np.asarray(parent))
    verts, tris = cone_mesh(skel, radii)
    keep = [0, 1, 2, 3, 4, 6, 7, 9, 10]  # the pruned model: the primaries' last edges go
    pv, pt = cone_mesh(Skeleton(nodes_a[keep], np.array([-1, 0, 1, 2, 3, 2, 5, 2, 7])),
                       radii[keep])
    return ReportData(
        title="synthetic test tree", tree_id=7, session_id="tree-0007/20240502T101500Z",
        captured_utc="2024-05-02T10:15:00Z", software_version="9.8.7",
        calibration="platform calibration /cal/SIM1/platform.json", cloud_points=cloud,
        cloud_colors=colours.astype(np.uint8), skeleton_nodes=nodes_a, skeleton_parent=parent,
        skeleton_labels=tuple(labels), pruning_points=tuple(pruning), model_vertices=verts,
        model_triangles=tris, pruned_vertices=pv, pruned_triangles=pt,
        numbers=(("primary branches found", 3), ("pruning points", 3),
                 ("registration residual (mm)", 1.84), ("processing time (s)", 2.5)),
        verdict="3 primaries, all cuts placed", verdict_level=level,
        notes=("Synthetic data for the report test.",),
        config_summary={"skeleton": {"step": 0.02}, "analysis": {"pruning_fraction": 2 / 3}})


@pytest.fixture(scope="module")
def data() -> ReportData:
    return synthetic_report()


@pytest.fixture(scope="module")
def page(data: ReportData) -> str:
    return render_report_html(data)


# ---- the data ----

def test_cloud_is_thinned_deterministically_to_the_cap() -> None:
    big = synthetic_report(n_points=80_000)
    assert big.cloud_points_total >= 79_000 and len(big.cloud_points) == 60_000
    assert len(big.cloud_colors) == 60_000
    again = synthetic_report(n_points=80_000)
    assert np.array_equal(big.cloud_points, again.cloud_points)
    idx = subsample_indices(10, 4)
    assert len(idx) == 4 and np.all(np.diff(idx) > 0)
    assert np.array_equal(subsample_indices(5, 10), np.arange(5))


def test_bad_inputs_are_rejected_with_a_typed_error(data: ReportData) -> None:
    with pytest.raises(ReportDataError, match="verdict_level"):
        ReportData(title="x", verdict_level="great")
    with pytest.raises(ReportDataError, match="labels"):
        ReportData(title="x", skeleton_nodes=np.zeros((2, 3)), skeleton_parent=[-1, 0],
                   skeleton_labels=("trunk", "twig"))
    with pytest.raises(ReportDataError, match="cloud_colors"):
        ReportData(title="x", cloud_points=np.zeros((3, 3)),
                   cloud_colors=np.zeros((2, 3), np.uint8))
    with pytest.raises(ReportDataError, match="unique"):
        ReportData(title="x", pruning_points=({"id": 1, "position": [0, 0, 0]},
                                              {"id": 1, "position": [0, 0, 1]}))


# ---- the HTML page ----

def test_page_loads_nothing_from_the_network(page: str) -> None:
    lowered = page.lower()
    for bad in ('src="http', "src='http", 'href="http', "href='http", "@import", "fetch(",
                "xmlhttprequest", "url(http", "<link", "<iframe"):
        assert bad not in lowered, bad
    assert not re.search(r"https?://", page)
    # Every script is inline.
    assert not re.search(r"<script[^>]*\bsrc=", page)


def test_page_embeds_the_static_png(data: ReportData, page: str) -> None:
    m = re.search(r'id="static-img"[^>]*src="data:image/png;base64,([A-Za-z0-9+/=]+)"', page)
    assert m
    assert base64.b64decode(m.group(1)) == render_static_png(data)


def test_page_lists_every_pruning_point(data: ReportData, page: str) -> None:
    for p in data.pruning_points:
        assert f"data-pid='{p['id']}'" in page
        assert f"<td class='pid'>{p['id']}</td><td>{p['branch_id']}</td>" in page
        assert f"<td>{p['position'][2]:.3f}</td>" in page  # its height
    assert "Pruning points (3)" in page


def test_header_tells_two_reports_of_one_tree_apart(data: ReportData, page: str) -> None:
    header = page[page.index("<header"):page.index("</header>")]
    for fact in ("tree-0007/20240502T101500Z", "2024-05-02T10:15:00Z", "jujube-station 9.8.7",
                 "platform calibration /cal/SIM1/platform.json"):
        assert f"<dd>{fact}</dd>" in header, fact
    later = render_report_html(dataclasses.replace(data, session_id="tree-0007/20240503T090000Z"))
    assert later != page and "tree-0007/20240503T090000Z" in later


def test_pruning_table_has_one_unit_per_quantity(data: ReportData, page: str) -> None:
    table = page[page.index("<table class='pruning'>"):page.index("</table>")]
    heads = re.findall(r"<th>([^<]*)</th>", table)
    assert heads == ["id", "primary", "x (m)", "y (m)", "z (m)", "along branch (m)",
                     "branch length (m)", "branch radius (mm)", "flags", "confidence"]
    first = re.search(r"<tr data-pid='0'[^>]*>(.*?)</tr>", table).group(1)
    cells = re.findall(r"<td[^>]*>([^<]*)</td>", first)
    assert [len(c.split(".")[1]) for c in cells[2:7]] == [3] * 5  # metres: 3 decimals
    assert cells[7] == "15.0"  # 0.015 m radius, in mm with 1 decimal


def test_flags_and_confidence_show_for_every_point(data: ReportData, page: str) -> None:
    assert page.count("<td class='clear' title=''>none</td>") == 3  # nothing in doubt
    points = [dict(p, flags=["far_end_unseen"] if p["id"] == 1 else [], confidence=0.5,
                   flag_reasons=["the tip was not seen"] if p["id"] == 1 else [])
              for p in data.pruning_points]
    flagged = render_report_html(dataclasses.replace(data, pruning_points=tuple(points)))
    assert ("<td class='flagged' title='the tip was not seen'>far_end_unseen</td>"
            "<td>0.50</td>") in flagged
    assert flagged.count("<td class='clear' title=''>none</td>") == 2
    with pytest.raises(ReportDataError, match="flags"):
        ReportData(title="x", pruning_points=({"id": 0, "position": [0, 0, 1], "flags": "a"},))


def test_page_shows_the_verdict_numbers_and_notes(data: ReportData, page: str) -> None:
    assert '<body class="level-ok"' in page
    assert '<div class="badge" id="verdict-level">OK</div>' in page
    assert html_lib.escape(data.verdict) in page
    assert "<th>registration residual (mm)</th><td>1.84</td>" in page
    assert "Synthetic data for the report test." in page
    assert "analysis.pruning_fraction" in page


def test_embedded_geometry_decodes_back_to_the_data(data: ReportData, page: str) -> None:
    m = re.search(r'<script type="application/json" id="report-data">(.*?)</script>', page,
                  re.S)
    assert m
    payload = json.loads(m.group(1))
    assert payload == json.loads(json.dumps(viewer_payload(data)))
    q = np.frombuffer(base64.b64decode(payload["cloud"]["q"]), "<u2").reshape(-1, 3)
    decoded = np.asarray(payload["lo"]) + q * np.asarray(payload["step"])
    assert np.abs(decoded - data.cloud_points).max() <= max(payload["step"])
    rgb = np.frombuffer(base64.b64decode(payload["cloud"]["rgb"]), np.uint8).reshape(-1, 3)
    assert np.array_equal(rgb, data.cloud_colors)
    tris = np.frombuffer(base64.b64decode(payload["model"]["tri"]), "<u2").reshape(-1, 3)
    assert np.array_equal(tris, data.model_triangles)
    assert [p["id"] for p in payload["pruning"]] == [0, 1, 2]


def test_text_cannot_break_out_of_the_page() -> None:
    nasty = ReportData(title="</script><script>alert(1)</script>", verdict="<b>x</b>",
                       notes=("a & b < c",), pruning_points=({"id": 0, "position": [0, 0, 1]},))
    page = render_report_html(nasty)
    assert "<script>alert(1)" not in page
    assert page.count("</script>") == page.count("<script")
    assert "a &amp; b &lt; c" in page


def test_page_for_60k_points_stays_under_3_mb() -> None:
    big = synthetic_report(n_points=90_000)
    size = len(render_report_html(big).encode("utf-8"))
    assert len(big.cloud_points) == 60_000
    assert size < 3_000_000, size


def test_output_is_deterministic(data: ReportData, page: str) -> None:
    again = synthetic_report()
    assert render_report_html(again) == page
    assert render_static_png(again) == render_static_png(data)


# ---- the static PNG ----

def test_png_holds_the_drawn_picture_losslessly(data: ReportData) -> None:
    from station.report.static_views import render_static_image

    png = render_static_png(data)
    decoded = cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_UNCHANGED)
    assert np.array_equal(decoded, render_static_image(data))



def test_png_has_the_size_and_shows_the_tree(data: ReportData) -> None:
    img = cv2.imdecode(np.frombuffer(render_static_png(data), np.uint8), cv2.IMREAD_COLOR)
    assert img is not None and img.shape == (800, 1400, 3)
    body = img[70:760]
    assert body.std() > 10
    red = (body[..., 2] > 200) & (body[..., 1] < 40) & (body[..., 0] < 60)
    assert red.sum() > 3 * 3 * 200  # three markers in each of the three views
    orange = (body[..., 2] > 220) & (np.abs(body[..., 1].astype(int) - 142) < 30) & (
        body[..., 0] < 50)
    assert orange.sum() > 500  # the primaries
    small = cv2.imdecode(np.frombuffer(render_static_png(data, size=(900, 500)), np.uint8),
                         cv2.IMREAD_COLOR)
    assert small.shape == (500, 900, 3)


def test_side_views_stand_on_the_ground_without_empty_space_below(data: ReportData) -> None:
    img = cv2.imdecode(np.frombuffer(render_static_png(data), np.uint8), cv2.IMREAD_COLOR)
    b, g, r = (img[..., k].astype(int) for k in range(3))
    blue = (b > 170) & (np.abs(g - 89) < 30) & (r < 70)  # the trunk, which stands on z = 0
    panel_bottom = 800 - 40 - 10  # the legend and the gap below the panels
    for x0, x1 in ((10, 463), (473, 926)):  # front and side
        rows = np.flatnonzero(blue[:, x0:x1].any(axis=1))
        assert rows.size and panel_bottom - rows.max() < 60, (x0, rows.max())


def test_title_band_takes_the_verdict_colour() -> None:
    for level, bgr in (("ok", (60, 140, 30)), ("fail", (40, 30, 200))):
        img = cv2.imdecode(np.frombuffer(render_static_png(synthetic_report(
            n_points=600, level=level)), np.uint8), cv2.IMREAD_COLOR)
        assert tuple(int(c) for c in img[5, 1390]) == bgr


def test_an_empty_report_still_renders() -> None:
    empty = ReportData(title="nothing found", verdict="no tree in the cloud",
                       verdict_level="fail")
    assert "No pruning points" in render_report_html(empty)
    img = cv2.imdecode(np.frombuffer(render_static_png(empty), np.uint8), cv2.IMREAD_COLOR)
    assert img.shape == (800, 1400, 3)


def test_write_report_writes_both_files(tmp_path: Path, data: ReportData) -> None:
    out = tmp_path / "results"
    html_path, png_path = write_report(out, data)
    assert html_path == out / "report.html" and png_path == out / "report.png"
    assert png_path.read_bytes() == render_static_png(data)
    assert html_path.read_text(encoding="utf-8") == render_report_html(data)
    assert sorted(p.name for p in out.iterdir()) == ["report.html", "report.png"]


# ---- a real headless browser ----

def _chromium(args: list[str], tmp: Path) -> subprocess.CompletedProcess[str]:
    """Chromium, headless, WebGL through SwiftShader (CPU): no GPU, no network chatter."""
    cmd = [str(CHROMIUM), "--headless", "--no-sandbox", "--disable-gpu",
           "--use-gl=swiftshader", "--enable-unsafe-swiftshader",
           "--disable-background-networking", "--disable-component-update", "--disable-sync",
           "--no-first-run", f"--user-data-dir={tmp / 'profile'}",
           "--virtual-time-budget=5000", "--window-size=1280,900", *args]
    env = dict(os.environ, HOME=str(tmp))  # keeps crash/config files out of the real home
    return subprocess.run(cmd, capture_output=True, text=True, timeout=BROWSER_TIMEOUT_S,
                          env=env, check=False)


needs_chromium = pytest.mark.skipif(
    not CHROMIUM.exists(),
    reason="needs Debian's chromium at /usr/bin/chromium (scripts/setup.sh --dev installs it)")

# One browser launch checks the page twice, side by side in frames of a harness page: as
# it is (WebGL through SwiftShader), then with WebGL refused. Each frame reports back by
# postMessage; the harness writes the reports into its DOM, which --dump-dom prints.
FRAME_W, FRAME_H = 1280, 900

# Replaces WebGL's context factory before the viewer runs: the page's fallback path.
NO_WEBGL_JS = ("<script>HTMLCanvasElement.prototype.getContext = function () "
               "{ return null; };</script>")

# After the viewer's first frame: keep it, drive the page's own controls as an operator
# would, keep the frame with the models shown, switch layers off, keep that frame too.
WEBGL_PROBE_JS = """<script>
(function () {
  var c = document.getElementById("viewer");
  function snap() { return c.toDataURL("image/png"); }
  function afterNextFrame(then) {
    var before = Number(document.body.dataset.viewerFrames);
    (function wait() {
      if (Number(document.body.dataset.viewerFrames) > before) { then(); }
      else { setTimeout(wait, 20); }
    })();
  }
  function ev(type, x, y, extra) {
    var o = Object.assign({clientX: x, clientY: y, bubbles: true, pointerId: 7, button: 0},
                          extra || {});
    c.dispatchEvent(new PointerEvent(type, o));
  }
  var report = {page: "webgl", ready: document.body.dataset.viewerReady, first: snap()};
  ev("pointerdown", 400, 400); ev("pointermove", 460, 380); ev("pointerup", 460, 380);
  ev("pointerdown", 400, 400, {shiftKey: true}); ev("pointermove", 420, 410);
  ev("pointerup", 420, 410);
  c.dispatchEvent(new WheelEvent("wheel", {deltaY: -200, bubbles: true, cancelable: true}));
  document.querySelector("[data-view=top]").click();
  document.querySelector("[data-view=side]").click();
  document.querySelector("tr[data-pid]").click();
  c.dispatchEvent(new MouseEvent("dblclick", {bubbles: true}));
  var size = document.getElementById("point-size");
  size.value = "4"; size.dispatchEvent(new Event("input"));
  document.getElementById("models-toggle").click();
  afterNextFrame(function () {
    report.models = snap();
    report.modelsButton = document.getElementById("models-toggle").textContent;
    [["skeleton", false], ["pruning", false]].forEach(function (l) {
      var box = document.querySelector("input[data-layer=" + l[0] + "]");
      box.checked = l[1]; box.dispatchEvent(new Event("change"));
    });
    afterNextFrame(function () {
      report.layersOff = snap();
      report.labelsHidden = document.getElementById("labels").hidden;
      report.errors = window.__reportErrors;
      parent.postMessage(report, "*");
    });
  });
})();
</script></body>"""

FALLBACK_PROBE_JS = """<script>
parent.postMessage({page: "fallback", ready: document.body.dataset.viewerReady,
  errors: window.__reportErrors, canvasHidden: document.getElementById("viewer").hidden,
  controlsHidden: document.querySelector(".controls").hidden,
  image: document.getElementById("fallback-img").src.slice(0, 22)}, "*");
</script></body>"""

HARNESS = f"""<!DOCTYPE html><html><body style="margin:0">
<iframe src="webgl.html" style="border:0;display:block;width:{FRAME_W}px;height:{FRAME_H}px">
</iframe>
<iframe src="fallback.html" style="border:0;display:block;width:{FRAME_W}px;height:{FRAME_H}px">
</iframe><pre id="reports">{{}}</pre>
<script>
var reports = {{}};
window.addEventListener("message", function (e) {{
  reports[e.data.page] = e.data;
  document.getElementById("reports").textContent = JSON.stringify(reports);
}});
</script></body></html>"""


def _png(data_url: str) -> np.ndarray:
    raw = base64.b64decode(data_url.split(",", 1)[1])
    img = cv2.imdecode(np.frombuffer(raw, np.uint8), cv2.IMREAD_COLOR)
    assert img is not None
    return img.astype(int)


def _colours(img: np.ndarray) -> dict[str, int]:
    """Pixels in the colours only WebGL draws (BGR): skeleton, markers and models."""
    b, g, r = img[..., 0], img[..., 1], img[..., 2]
    return {"orange": int(((r > 220) & (np.abs(g - 142) < 30) & (b < 50)).sum()),
            "blue": int(((b > 170) & (np.abs(g - 89) < 30) & (r < 70)).sum()),
            "red": int(((r > 200) & (g < 40) & (b < 60)).sum()),
            "purple": int(((b > r + 20) & (r > g + 25)).sum()),  # model after the cuts
            "teal": int(((g > r + 50) & (b > r + 50)).sum())}  # the ghost


@pytest.fixture(scope="module")
def browser(tmp_path_factory: pytest.TempPathFactory,
            data: ReportData) -> tuple[dict[str, Any], np.ndarray]:
    """The frames' reports and a screenshot of both frames, one above the other."""
    if not CHROMIUM.exists():
        pytest.skip("needs Debian's chromium at /usr/bin/chromium")
    tmp = tmp_path_factory.mktemp("browser")
    html_path, _ = write_report(tmp / "results", data)
    page = html_path.read_text(encoding="utf-8")
    (tmp / "webgl.html").write_text(page.replace("</body>", WEBGL_PROBE_JS), encoding="utf-8")
    fallback = page.replace("<head>", "<head>" + NO_WEBGL_JS, 1)
    (tmp / "fallback.html").write_text(fallback.replace("</body>", FALLBACK_PROBE_JS),
                                       encoding="utf-8")
    (tmp / "harness.html").write_text(HARNESS, encoding="utf-8")
    shot = tmp / "shot.png"
    run = _chromium([f"--window-size={FRAME_W},{2 * FRAME_H}", f"--screenshot={shot}",
                     "--dump-dom", (tmp / "harness.html").as_uri()], tmp)
    assert run.returncode == 0 and shot.exists(), run.stderr[-2000:]
    found = re.search(r'<pre id="reports">(.*?)</pre>', run.stdout, re.S)
    assert found, run.stdout[-2000:]
    reports = json.loads(html_lib.unescape(found.group(1)))
    img = cv2.imread(str(shot), cv2.IMREAD_COLOR)
    assert img is not None
    return reports, img


@needs_chromium
def test_browser_draws_the_3d_view_without_errors(
        browser: tuple[dict[str, Any], np.ndarray]) -> None:
    reports, _ = browser
    assert "webgl" in reports, f"the page never finished its checks: {sorted(reports)}"
    webgl = reports["webgl"]
    assert webgl["errors"] == [], webgl["errors"]
    assert webgl["ready"] == "1", f"viewer not ready ({webgl['ready']!r}): WebGL did not draw"


@needs_chromium
def test_browser_first_frame_shows_the_tree(
        browser: tuple[dict[str, Any], np.ndarray]) -> None:
    reports, shot = browser
    first = _png(reports["webgl"]["first"])
    assert first.shape[0] > 300 and first.shape[1] > 300
    assert first.std() > 8, "the 3D canvas is blank"
    background = np.median(first.reshape(-1, 3), axis=0)
    assert (np.abs(first - background).sum(axis=2) > 60).mean() > 0.01
    seen = _colours(first)
    assert seen["orange"] > 300 and seen["blue"] > 50, seen  # primaries and trunk
    assert seen["red"] > 3 * 150, seen  # the three pruning markers
    assert seen["purple"] < 50 and seen["teal"] < 50, seen  # models start hidden
    assert tuple(int(c) for c in shot[5, 640]) == (60, 140, 30)  # the verdict's green


@needs_chromium
def test_browser_controls_run_and_switch_layers(
        browser: tuple[dict[str, Any], np.ndarray]) -> None:
    reports, _ = browser
    webgl = reports["webgl"]
    assert webgl["modelsButton"] == "Show the scan"
    models = _colours(_png(webgl["models"]))
    # The model after the cuts and the ghost of what they remove, in their own hues.
    assert models["purple"] > 500 and models["teal"] > 100, models
    off = _colours(_png(webgl["layersOff"]))
    assert off["orange"] == 0 and off["red"] == 0, off  # skeleton and markers off
    assert off["purple"] > 500, off
    assert webgl["labelsHidden"] is True  # the ids go with the markers


@needs_chromium
def test_browser_without_webgl_shows_the_static_views(
        browser: tuple[dict[str, Any], np.ndarray]) -> None:
    reports, shot = browser
    fallback = reports["fallback"]
    assert fallback["errors"] == [] and fallback["ready"] == "fallback", fallback
    assert fallback["canvasHidden"] and fallback["controlsHidden"]
    assert fallback["image"] == "data:image/png;base64,"
    # The static picture stands in the viewer's place: its red markers show on screen.
    frame = shot[FRAME_H + 180:FRAME_H + 860].astype(int)
    red = (frame[..., 2] > 200) & (frame[..., 1] < 40) & (frame[..., 0] < 60)
    assert red.sum() > 500


def test_page_inlines_the_packaged_scripts(page: str) -> None:
    for name in SCRIPTS:
        text = script(name)
        assert text.strip() and text in page  # inlined whole, not linked
    with pytest.raises(ValueError, match="no report script"):
        script("missing.js")


@pytest.mark.skipif(shutil.which("node") is None, reason="needs node (.ci/run installs it)")
def test_packaged_scripts_are_valid_javascript(tmp_path: Path) -> None:
    for name in SCRIPTS:
        path = tmp_path / name
        path.write_text(script(name))
        run = subprocess.run(["node", "--check", str(path)], capture_output=True, text=True,
                             timeout=60, check=False)
        assert run.returncode == 0, run.stderr
    broken = tmp_path / "broken.js"
    broken.write_text("function (")
    assert subprocess.run(["node", "--check", str(broken)], capture_output=True,
                          timeout=60, check=False).returncode != 0


def test_points_the_skeleton_never_reached_are_not_drawn() -> None:
    from types import SimpleNamespace

    from station.report.report_builder import tree_points_mask

    nodes = np.array([[0.0, 0.0, z] for z in np.linspace(0.0, 1.0, 11)])
    tree = SimpleNamespace(skeleton=SimpleNamespace(nodes=nodes))
    near = np.array([[0.03, 0.0, 0.5], [0.0, 0.05, 0.95]])  # on the trunk's surface
    far = np.array([[1.5, 0.0, 0.5], [0.0, 0.2, 0.3]])  # a neighbour's branch, clutter
    mask = tree_points_mask(np.vstack([near, far]), tree, reach_m=0.082)  # type: ignore[arg-type]
    assert mask.tolist() == [True, True, False, False]


def test_the_header_says_where_the_camera_pose_came_from() -> None:
    from station.report.report_builder import calibration_text

    calibrated = {"calibration": {"view0_pose": "calibration", "file": "/c/SN1/platform.json",
                                  "created_utc": "2024-05-01T08:00:00Z"}}
    assert calibration_text(calibrated) == (
        "platform calibration /c/SN1/platform.json (made 2024-05-01T08:00:00Z)")
    configured = {"calibration": {"view0_pose": "configuration (rig.*)",
                                  "reason": "calibration.use is off"}}
    assert calibration_text(configured) == (
        "configuration rig.* (no calibration used: calibration.use is off)")
    assert calibration_text({"kind": "cloud"}).startswith("none")
