"""The report's static picture: front, side and top orthographic views drawn with OpenCV.

It is what a person sees where the 3D view cannot run (WebGL off, a printout, a chat
message): the cloud as faint dots, the skeleton coloured by label, the pruning points as
large red markers with their ids, a scale bar per view, the tree id and the verdict.
"""

from __future__ import annotations

import unicodedata
from dataclasses import dataclass

import cv2
import numpy as np

from station.report.report_data import LABELS, ReportData

# BGR. The same hues as the HTML page (trunk blue, primary orange, lateral green).
LABEL_BGR = {"trunk": (195, 89, 43), "primary": (0, 142, 242), "lateral": (85, 166, 58)}
LABEL_THICKNESS = {"trunk": 3, "primary": 3, "lateral": 1}
PRUNE_BGR = (27, 0, 227)
LEVEL_BGR = {"ok": (60, 140, 30), "check": (0, 140, 235), "fail": (40, 30, 200)}
BACKGROUND = (250, 248, 247)
TEXT = (40, 40, 40)
FONT = cv2.FONT_HERSHEY_SIMPLEX
TITLE_H = 64
LEGEND_H = 40
BOTTOM_MARGIN = 34  # px below a side view's lowest point: the scale bar's line
CLOUD_FADE = 0.45  # the cloud is context: pulled toward the background so lines stand out
NICE_BARS_M = (0.01, 0.02, 0.05, 0.1, 0.2, 0.25, 0.5, 1.0, 2.0)


@dataclass(frozen=True)
class _View:
    name: str
    axes: tuple[int, int]  # station axes drawn to the right and upward
    depth_axis: int
    near_is_low: bool  # the viewer stands on the low side of depth_axis


# Front: from -y like the view-0 camera (x right). Side: from +x (y right). Top: down -z.
VIEWS = (_View("Front (x-z, seen from -y)", (0, 2), 1, True),
         _View("Side (y-z, seen from +x)", (1, 2), 0, False),
         _View("Top (x-y, seen from above)", (0, 1), 2, False))


def ascii_text(text: str) -> str:
    """OpenCV's Hershey fonts draw ASCII only: fold accents, map dashes, drop the rest."""
    text = text.replace("\u2014", "-").replace("\u2013", "-").replace("\u00b1", "+/-")
    folded = unicodedata.normalize("NFKD", text)
    return folded.encode("ascii", "ignore").decode("ascii")


class _Panel:
    """One view's pixel box and the orthographic map from station metres into it."""

    def __init__(self, view: _View, box: tuple[int, int, int, int], lo: np.ndarray,
                 hi: np.ndarray, scale: float) -> None:
        self.view, self.box, self.scale = view, box, scale
        x0, y0, w, h = box
        a, b = view.axes
        self.centre = np.array([(lo[a] + hi[a]) / 2, (lo[b] + hi[b]) / 2])
        self.origin = np.array([x0 + w / 2, y0 + 28 + (h - 28) / 2])  # 28 px caption
        if b == 2:  # z up: the ground sits at the bottom (above the scale bar), no sky below
            self.origin[1] = y0 + h - BOTTOM_MARGIN + (lo[b] - self.centre[1]) * scale

    def project(self, pts: np.ndarray) -> np.ndarray:
        a, b = self.view.axes
        rel = np.column_stack([pts[:, a], pts[:, b]]) - self.centre
        return np.column_stack([self.origin[0] + rel[:, 0] * self.scale,
                                self.origin[1] - rel[:, 1] * self.scale])

    def order_far_to_near(self, pts: np.ndarray) -> np.ndarray:
        d = pts[:, self.view.depth_axis]
        return np.argsort(-d if self.view.near_is_low else d, kind="stable")


def _fit_scale(lo: np.ndarray, hi: np.ndarray, axes_list: list[tuple[int, int]],
               w: int, h: int) -> float:
    ext = np.maximum(hi - lo, 1e-3)
    return min(min((w - 40) / ext[a], (h - 28 - 60) / ext[b]) for a, b in axes_list)


def _faded_bgr(rgb: np.ndarray) -> np.ndarray:
    """The cloud's colours as drawn: BGR, faded toward the background (once for the
    three panels; per point, so the same values in any order)."""
    bgr = rgb[:, ::-1].astype(float)
    return (bgr * (1 - CLOUD_FADE) + np.array(BACKGROUND) * CLOUD_FADE).astype(np.uint8)


def _draw_cloud(img: np.ndarray, panel: _Panel, pts: np.ndarray, faded: np.ndarray) -> None:
    if len(pts) == 0:
        return
    order = panel.order_far_to_near(pts)
    uv = np.rint(panel.project(pts[order])).astype(np.int64)
    # Pixels as 3-byte items: one copy a pixel instead of numpy's loop over its 3 bytes.
    bgr = np.ascontiguousarray(faded[order]).view("V3").ravel()
    pixels = img.reshape(-1, 3).view("V3").ravel()  # a view: writes land in img
    x0, y0, w, h = panel.box
    width = img.shape[1]
    for du, dv in ((0, 0), (1, 0), (0, 1), (1, 1)):  # 2 x 2 px dots
        u, v = uv[:, 0] + du, uv[:, 1] + dv
        ok = (u >= x0) & (u < x0 + w) & (v >= y0 + 28) & (v < y0 + h)
        pixels[v[ok] * width + u[ok]] = bgr[ok]  # in order: nearer points drawn last


def _draw_skeleton(img: np.ndarray, panel: _Panel, data: ReportData) -> None:
    nodes, parent = data.skeleton_nodes, data.skeleton_parent
    if len(nodes) == 0:
        return
    uv = np.rint(panel.project(nodes) * 16).astype(np.int64)  # 4 fractional bits
    labels = data.skeleton_labels
    for label in ("lateral", "primary", "trunk"):  # main structure drawn last, on top
        for child in np.flatnonzero(parent >= 0):
            if labels[child] != label:
                continue
            a, b = uv[parent[child]], uv[child]
            cv2.line(img, (int(a[0]), int(a[1])), (int(b[0]), int(b[1])), LABEL_BGR[label],
                     LABEL_THICKNESS[label], cv2.LINE_AA, shift=4)


def _outlined_text(img: np.ndarray, text: str, org: tuple[int, int], scale: float,
                   colour: tuple[int, int, int], thickness: int = 2) -> None:
    cv2.putText(img, text, org, FONT, scale, (255, 255, 255), thickness + 3, cv2.LINE_AA)
    cv2.putText(img, text, org, FONT, scale, colour, thickness, cv2.LINE_AA)


def _draw_marker(img: np.ndarray, centre: tuple[int, int], radius: int = 10) -> None:
    cv2.circle(img, centre, radius + 3, (255, 255, 255), -1, cv2.LINE_AA)
    cv2.circle(img, centre, radius, PRUNE_BGR, -1, cv2.LINE_AA)
    cv2.circle(img, centre, radius + 3, (20, 20, 20), 1, cv2.LINE_AA)
    cv2.circle(img, centre, 3, (255, 255, 255), -1, cv2.LINE_AA)


def _overlaps(a: tuple[int, int, int, int], b: tuple[int, int, int, int]) -> bool:
    return a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]


def _label_origin(text: str, centre: tuple[int, int],
                  taken: list[tuple[int, int, int, int]]) -> tuple[int, int]:
    """Where a marker's id goes: the first of a few spots around it that hides no other
    marker or label (first spot if none is free). Boxes are (x0, y0, x1, y1)."""
    (tw, th), _ = cv2.getTextSize(text, FONT, 0.6, 2)
    u, v = centre
    for dx, dy in ((15, -8), (15, th + 12), (-15 - tw, -8), (-15 - tw, th + 12),
                   (-tw // 2, -18), (-tw // 2, th + 20)):
        box = (u + dx - 2, v + dy - th - 2, u + dx + tw + 2, v + dy + 4)
        if not any(_overlaps(box, t) for t in taken):
            taken.append(box)
            return u + dx, v + dy
    return u + 15, v - 8


def _draw_pruning(img: np.ndarray, panel: _Panel, data: ReportData) -> None:
    if not data.pruning_points:
        return
    pos = np.array([p["position"] for p in data.pruning_points], dtype=float)
    uv = [(int(u), int(v)) for u, v in np.rint(panel.project(pos)).astype(int)]
    for centre in uv:
        _draw_marker(img, centre)
    taken = [(u - 13, v - 13, u + 13, v + 13) for u, v in uv]
    for centre, p in zip(uv, data.pruning_points, strict=True):  # ids over all markers
        text = str(p['id'])  # the id of pruning_points.json
        _outlined_text(img, text, _label_origin(text, centre, taken), 0.6, PRUNE_BGR)


def _nice_bar(scale: float, width: int) -> float:
    fitting = [m for m in NICE_BARS_M if m * scale <= 0.3 * width]
    return fitting[-1] if fitting else NICE_BARS_M[0]


def _draw_frame(img: np.ndarray, panel: _Panel, ground: bool) -> None:
    x0, y0, w, h = panel.box
    cv2.rectangle(img, (x0, y0), (x0 + w - 1, y0 + h - 1), (205, 205, 205), 1)
    cv2.putText(img, panel.view.name, (x0 + 10, y0 + 20), FONT, 0.55, TEXT, 1, cv2.LINE_AA)
    if ground:  # z = 0 is the ground in the station frame
        v = round(float(panel.project(np.zeros((1, 3)))[0, 1]))
        if y0 + 28 <= v < y0 + h:
            cv2.line(img, (x0 + 1, v), (x0 + w - 2, v), (170, 170, 170), 1)
            cv2.putText(img, "ground z=0", (x0 + w - 100, v - 5), FONT, 0.4, (130, 130, 130),
                        1, cv2.LINE_AA)
    bar = _nice_bar(panel.scale, w)
    px = round(bar * panel.scale)
    bx, by = x0 + 14, y0 + h - 16
    cv2.rectangle(img, (bx, by - 5), (bx + px, by), TEXT, -1)
    label = f"{bar * 100:g} cm"
    cv2.putText(img, label, (bx + px + 8, by), FONT, 0.5, TEXT, 1, cv2.LINE_AA)
    a, b = panel.view.axes
    axes = f"{'xyz'[a]} right, {'xyz'[b]} up"
    cv2.putText(img, axes, (x0 + w - 120, y0 + h - 12), FONT, 0.4, (120, 120, 120), 1,
                cv2.LINE_AA)


def _draw_title(img: np.ndarray, data: ReportData) -> None:
    w = img.shape[1]
    colour = LEVEL_BGR[data.verdict_level]
    cv2.rectangle(img, (0, 0), (w - 1, TITLE_H - 1), colour, -1)
    tree = f"Tree {data.tree_id}" if data.tree_id is not None else "Tree (no id)"
    head = ascii_text(f"{data.verdict_level.upper()}  {tree}")
    cv2.putText(img, head, (16, 42), FONT, 1.1, (255, 255, 255), 2, cv2.LINE_AA)
    (tw, _), _ = cv2.getTextSize(head, FONT, 1.1, 2)
    rest = ascii_text(data.verdict or data.title)
    cv2.putText(img, rest[:110], (16 + tw + 24, 40), FONT, 0.7, (255, 255, 255), 2,
                cv2.LINE_AA)


def _draw_legend(img: np.ndarray, data: ReportData) -> None:
    h, w = img.shape[:2]
    y = h - LEGEND_H // 2
    x = 16
    for label in LABELS:
        cv2.line(img, (x, y), (x + 34, y), LABEL_BGR[label], max(2, LABEL_THICKNESS[label]),
                 cv2.LINE_AA)
        cv2.putText(img, label, (x + 42, y + 5), FONT, 0.5, TEXT, 1, cv2.LINE_AA)
        x += 42 + cv2.getTextSize(label, FONT, 0.5, 1)[0][0] + 26
    _draw_marker(img, (x + 10, y), 8)
    text = f"pruning point, its id ({len(data.pruning_points)})"
    cv2.putText(img, text, (x + 28, y + 5), FONT, 0.5, TEXT, 1, cv2.LINE_AA)
    x += 28 + cv2.getTextSize(text, FONT, 0.5, 1)[0][0] + 26
    cv2.circle(img, (x + 4, y), 3, (150, 150, 150), -1)
    shown = len(data.cloud_points)
    text = f"cloud ({shown:,} of {data.cloud_points_total:,} points shown)"
    if data.leaf_points:
        text = f"cloud ({shown:,} of {data.cloud_points_total:,}); orange: dead leaves"
    cv2.putText(img, text, (x + 14, y + 5), FONT, 0.5, TEXT, 1, cv2.LINE_AA)
    x += 14 + cv2.getTextSize(text, FONT, 0.5, 1)[0][0] + 20
    # Which result this is, as in the page's header: session, capture time, software
    # (the last ones left out where the legend leaves no room for them).
    facts = [f for f in (data.session_id or data.title,
                         data.captured_utc[:19].replace("T", " "),
                         data.software_version and f"jujube-station {data.software_version}")
             if f]
    footer = ascii_text("  ".join(facts))[:80]
    tw = cv2.getTextSize(footer, FONT, 0.45, 1)[0][0]
    while len(facts) > 1 and w - tw - 16 < x:
        facts.pop()
        footer = ascii_text("  ".join(facts))[:80]
        tw = cv2.getTextSize(footer, FONT, 0.45, 1)[0][0]
    cv2.putText(img, footer, (w - tw - 16, y + 5), FONT, 0.45, (120, 120, 120), 1,
                cv2.LINE_AA)


def render_static_image(data: ReportData, size: tuple[int, int] = (1400, 800)) -> np.ndarray:
    """The picture as a BGR image (height, width, 3) of the given (width, height)."""
    width, height = int(size[0]), int(size[1])
    if width < 600 or height < 300:
        raise ValueError(f"static view size {size} is too small (at least 600 x 300)")
    img = np.empty((height, width, 3), dtype=np.uint8)
    # One row, then every row from it: broadcasting the 3-byte colour itself runs numpy's
    # inner loop 3 bytes at a time (8 ms for 1400 x 800 against 0.1 ms).
    img[0] = BACKGROUND
    img[1:] = img[0]
    _draw_title(img, data)
    lo, hi = data.bounds()
    pad = 0.04 * float(np.max(hi - lo))
    lo, hi = lo - pad, hi + pad
    gap = 10
    pw = (width - 4 * gap) // 3
    ph = height - TITLE_H - LEGEND_H - 2 * gap
    front_side = _fit_scale(lo, hi, [VIEWS[0].axes, VIEWS[1].axes], pw, ph)
    top = _fit_scale(lo, hi, [VIEWS[2].axes], pw, ph)
    cloud = data.cloud_points.astype(float)
    faded = _faded_bgr(np.asarray(data.cloud_colors))
    for i, view in enumerate(VIEWS):
        box = (gap + i * (pw + gap), TITLE_H + gap, pw, ph)
        panel = _Panel(view, box, lo, hi, top if i == 2 else front_side)
        _draw_cloud(img, panel, cloud, faded)
        _draw_skeleton(img, panel, data)
        _draw_pruning(img, panel, data)
        _draw_frame(img, panel, ground=i < 2)
    _draw_legend(img, data)
    return img


def render_static_png(data: ReportData, size: tuple[int, int] = (1400, 800)) -> bytes:
    """The picture as PNG bytes (the same bytes for the same data)."""
    # zlib level 2 without PNG row filters: the picture is flat colours and thin lines,
    # which filtering does not help (134.5 against 139.7 kB on tree 12) and libpng's
    # choosing a filter per row was two thirds of the time (9 against 31 ms). Level 9
    # took four times level 6's; level 6 about 1.6 times level 2's.
    ok, buf = cv2.imencode(".png", render_static_image(data, size),
                           [cv2.IMWRITE_PNG_COMPRESSION, 2,
                            cv2.IMWRITE_PNG_FILTER, cv2.IMWRITE_PNG_FILTER_NONE])
    if not ok:
        raise RuntimeError("OpenCV could not encode the report picture as PNG")
    return buf.tobytes()
