"""What the operator's report shows, as plain arrays and numbers.

The station layer fills a ReportData from the pipeline's results; the HTML page and the
static PNG are drawn from it alone, so neither knows the pipeline's classes. Arrays are
normalised (dtype, shape) and made read-only on construction; the cloud is thinned to
`max_cloud_points` there, deterministically, so both pictures show the same points.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from station.errors import StationError

LABELS = ("trunk", "primary", "lateral")
VERDICT_LEVELS = ("ok", "check", "fail")
PRUNING_FIELDS = ("id", "branch_id", "position", "direction", "branch_radius",
                  "distance_from_branch_start", "branch_length", "flags", "confidence")
DEFAULT_MAX_CLOUD_POINTS = 60_000
LEAF_RGB = (230, 120, 20)  # dead-leaf clusters the skeleton left out (pipeline/leaf_blobs.py)
_SUBSAMPLE_SEED = 20220  # fixed: the same cloud always gives the same report


class ReportDataError(StationError, ValueError):
    """The report's input arrays or fields are inconsistent."""


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.ascontiguousarray(a)
    a.setflags(write=False)
    return a


def _xyz(value: Any, name: str, dtype: type = np.float64) -> np.ndarray:
    a = np.asarray(value, dtype=dtype)
    if a.size == 0:
        return np.zeros((0, 3), dtype=dtype)
    if a.ndim != 2 or a.shape[1] != 3:
        raise ReportDataError(f"{name} must be (N, 3), got {a.shape}")
    if np.issubdtype(a.dtype, np.floating) and not np.isfinite(a).all():
        raise ReportDataError(f"{name} holds non-finite values")
    return a


def subsample_indices(n: int, cap: int) -> np.ndarray:
    """Sorted indices of at most `cap` of n items: a seeded random choice (a stride would
    alias with the scan order of the views), the same every time."""
    if n <= cap:
        return np.arange(n)
    rng = np.random.default_rng(_SUBSAMPLE_SEED)
    return np.sort(rng.choice(n, size=cap, replace=False))


def _pruning_point(p: Any, i: int) -> dict[str, Any]:
    if not isinstance(p, dict):
        raise ReportDataError(f"pruning point {i} must be a dict, got {type(p).__name__}")
    missing = [k for k in ("id", "position") if k not in p]
    if missing:
        raise ReportDataError(f"pruning point {i} lacks {', '.join(missing)}")
    out = dict(p)
    pos = np.asarray(p["position"], dtype=float).reshape(-1)
    if pos.shape != (3,) or not np.isfinite(pos).all():
        raise ReportDataError(f"pruning point {i}: position must be 3 finite numbers")
    out["position"] = [float(v) for v in pos]
    if p.get("direction") is not None:
        out["direction"] = [float(v) for v in np.asarray(p["direction"], float).reshape(3)]
    for key in ("branch_radius", "distance_from_branch_start", "branch_length"):
        if out.get(key) is not None:
            out[key] = float(out[key])
    if out.get("confidence") is not None:
        out["confidence"] = float(out["confidence"])
    if out.get("flags") is not None:
        if isinstance(out["flags"], str):
            raise ReportDataError(f"pruning point {i}: flags must be a list of strings")
        out["flags"] = [str(f) for f in out["flags"]]
    out["id"] = int(p["id"])
    if out.get("branch_id") is not None:
        out["branch_id"] = int(out["branch_id"])
    return out


@dataclass(frozen=True, eq=False)  # holds arrays: equality of objects means nothing here
class ReportData:
    title: str
    tree_id: int | None = None
    # Which result this is: two reports of one tree must not look the same (header).
    session_id: str = ""  # e.g. "tree-0012/20240502T101500Z"; "" for a cloud file
    captured_utc: str = ""  # when the session was captured (ISO 8601, UTC)
    software_version: str = ""  # the jujube-station version that processed it
    calibration: str = ""  # where the view-0 camera pose came from, in words
    cloud_points: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    cloud_colors: np.ndarray | None = None  # (N, 3) uint8 RGB; None: drawn grey
    leaf_mask: np.ndarray | None = None  # (N,) bool over cloud_points: dead leaves, orange
    skeleton_nodes: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    skeleton_parent: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    skeleton_labels: tuple[str, ...] = ()  # per node: "trunk", "primary", "lateral"
    pruning_points: tuple[dict[str, Any], ...] = ()  # the contract's fields, position in m
    model_vertices: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    model_triangles: np.ndarray = field(default_factory=lambda: np.zeros((0, 3), np.int64))
    pruned_vertices: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    pruned_triangles: np.ndarray = field(default_factory=lambda: np.zeros((0, 3), np.int64))
    numbers: tuple[tuple[str, Any], ...] = ()  # (name with unit, value) rows
    verdict: str = ""
    verdict_level: str = "check"  # "ok", "check" or "fail"
    notes: tuple[str, ...] = ()
    config_summary: dict[str, Any] = field(default_factory=dict)
    max_cloud_points: int = DEFAULT_MAX_CLOUD_POINTS
    cloud_points_total: int = field(default=0, init=False)  # before the thinning
    leaf_points: int = field(default=0, init=False)  # of leaf_mask, before the thinning

    def __post_init__(self) -> None:
        put = object.__setattr__  # frozen: normalised values go in once, here
        if self.verdict_level not in VERDICT_LEVELS:
            raise ReportDataError(f"verdict_level must be one of {VERDICT_LEVELS}, "
                                  f"got {self.verdict_level!r}")
        if self.max_cloud_points < 1:
            raise ReportDataError("max_cloud_points must be at least 1")
        pts = _xyz(self.cloud_points, "cloud_points")
        if self.cloud_colors is None:
            cols = np.full((len(pts), 3), 128, dtype=np.uint8)
        else:
            raw = np.asarray(self.cloud_colors)
            if raw.size and np.issubdtype(raw.dtype, np.floating) and raw.max() <= 1.0:
                raw = raw * 255.0  # colours given as floats in 0..1
            cols = _xyz(np.clip(np.rint(raw), 0, 255) if raw.size else raw,
                        "cloud_colors").astype(np.uint8)
        if len(cols) != len(pts):
            raise ReportDataError(f"cloud_colors has {len(cols)} rows, "
                                  f"cloud_points {len(pts)}")
        leaves = None if self.leaf_mask is None else np.asarray(self.leaf_mask,
                                                                 dtype=bool).reshape(-1)
        if leaves is not None:
            if len(leaves) != len(pts):
                raise ReportDataError(f"leaf_mask has {len(leaves)} rows, "
                                      f"cloud_points {len(pts)}")
            cols[leaves] = LEAF_RGB  # what the skeleton left out as dead leaves: orange
            put(self, "leaf_points", int(np.count_nonzero(leaves)))
        keep = subsample_indices(len(pts), self.max_cloud_points)
        put(self, "cloud_points_total", len(pts))
        put(self, "cloud_points", _frozen(pts[keep].astype(np.float32)))
        put(self, "cloud_colors", _frozen(cols[keep]))
        if leaves is not None:
            put(self, "leaf_mask", _frozen(leaves[keep]))

        nodes = _xyz(self.skeleton_nodes, "skeleton_nodes")
        parent = np.asarray(self.skeleton_parent, dtype=np.int64).reshape(-1)
        if len(parent) != len(nodes):
            raise ReportDataError("skeleton_parent must have one entry per node")
        if len(parent) and (parent.min() < -1 or parent.max() >= len(nodes)):
            raise ReportDataError("skeleton_parent index out of range")
        labels = tuple(str(s) for s in self.skeleton_labels)
        if labels and len(labels) != len(nodes):
            raise ReportDataError("skeleton_labels must have one entry per node")
        if not labels:
            labels = ("lateral",) * len(nodes)
        unknown = sorted(set(labels) - set(LABELS))
        if unknown:
            raise ReportDataError(f"unknown skeleton labels {unknown}; expected {LABELS}")
        put(self, "skeleton_nodes", _frozen(nodes))
        put(self, "skeleton_parent", _frozen(parent))
        put(self, "skeleton_labels", labels)

        for prefix in ("model", "pruned"):
            verts = _xyz(getattr(self, f"{prefix}_vertices"), f"{prefix}_vertices")
            tris = _xyz(getattr(self, f"{prefix}_triangles"), f"{prefix}_triangles", np.int64)
            if len(tris) and (tris.min() < 0 or tris.max() >= len(verts)):
                raise ReportDataError(f"{prefix}_triangles index out of range")
            put(self, f"{prefix}_vertices", _frozen(verts))
            put(self, f"{prefix}_triangles", _frozen(tris))

        points = tuple(_pruning_point(p, i) for i, p in enumerate(self.pruning_points))
        ids = [p["id"] for p in points]
        if len(set(ids)) != len(ids):
            raise ReportDataError("pruning point ids must be unique")
        put(self, "pruning_points", points)
        put(self, "numbers", tuple((str(k), v) for k, v in self.numbers))
        put(self, "notes", tuple(str(n) for n in self.notes))
        put(self, "config_summary", dict(self.config_summary))

    @property
    def label_codes(self) -> np.ndarray:
        """Per node: 0 trunk, 1 primary, 2 lateral (the order of LABELS)."""
        index = {name: i for i, name in enumerate(LABELS)}
        return np.array([index[s] for s in self.skeleton_labels], dtype=np.uint8)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Lowest and highest corner of everything drawn; a unit box if nothing is."""
        parts = [self.cloud_points.astype(float), self.skeleton_nodes, self.model_vertices,
                 self.pruned_vertices]
        parts += [np.asarray([p["position"] for p in self.pruning_points]).reshape(-1, 3)]
        allpts = np.vstack([p for p in parts if len(p)] or [np.zeros((0, 3))])
        if len(allpts) == 0:
            return np.array([-0.5, -0.5, 0.0]), np.array([0.5, 0.5, 1.0])
        return allpts.min(axis=0), allpts.max(axis=0)


def format_value(value: Any) -> str:
    """A number row's value as the tables show it."""
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, (int, np.integer)):
        return f"{int(value):,}"
    if isinstance(value, (float, np.floating)):
        v = float(value)
        if not np.isfinite(v):
            return "n/a"
        if abs(v) >= 1000:
            return f"{v:,.0f}"
        return f"{v:.4g}" if abs(v) >= 1e-3 or v == 0.0 else f"{v:.3e}"
    if value is None:
        return "n/a"
    return str(value)


def flatten_config(summary: dict[str, Any], prefix: str = "") -> list[tuple[str, str]]:
    """Nested config sections as (dotted key, value) rows, keys in the given order."""
    rows: list[tuple[str, str]] = []
    for key, value in summary.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            rows.extend(flatten_config(value, name + "."))
        elif isinstance(value, (list, tuple)):
            rows.append((name, ", ".join(format_value(v) for v in value)))
        else:
            rows.append((name, format_value(value)))
    return rows
