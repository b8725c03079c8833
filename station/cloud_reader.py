"""Reads a tree cloud from elsewhere for `station process --cloud` (PLY, PCD, XYZ, text)."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from station.errors import StationError

MESH_OR_CLOUD = {".ply", ".pcd"}
TEXT = {".xyz", ".txt", ".csv", ".pts", ".asc"}


class CloudFileError(StationError):
    """A cloud file is missing, unreadable or holds no usable points."""


def read_cloud(path: Path) -> tuple[np.ndarray, np.ndarray | None]:
    """(points (N, 3) float64 m, colours (N, 3) uint8 or None); non-finite rows dropped."""
    path = Path(path)
    if not path.is_file():
        raise CloudFileError(f"cloud file {path} does not exist")
    suffix = path.suffix.lower()
    if suffix in MESH_OR_CLOUD:
        points, colors = _read_open3d(path)
    elif suffix in TEXT:
        points, colors = _read_text(path)
    else:
        raise CloudFileError(
            f"cloud file {path} has an unknown extension {suffix!r}: use .ply, .pcd, .xyz "
            "or a text file (.txt/.csv) with x y z first"
        )
    finite = np.isfinite(points).all(axis=1)
    points = points[finite]
    colors = colors[finite] if colors is not None else None
    if len(points) == 0:
        raise CloudFileError(f"cloud file {path} holds no finite points")
    return points, colors


def _read_open3d(path: Path) -> tuple[np.ndarray, np.ndarray | None]:
    import open3d as o3d

    if path.stat().st_size == 0:
        raise CloudFileError(f"cloud file {path} is empty")
    with path.open("rb") as fh:
        head = fh.read(16)
    if path.suffix.lower() == ".ply" and not head.startswith(b"ply"):
        raise CloudFileError(f"cloud file {path} is not a PLY file (no 'ply' header)")
    pcd = o3d.io.read_point_cloud(str(path), remove_nan_points=False,
                                  remove_infinite_points=False)
    points = np.asarray(pcd.points, dtype=float)
    if len(points) == 0:
        raise CloudFileError(f"cloud file {path} could not be read or holds no points")
    colors = None
    if pcd.has_colors():
        colors = np.clip(np.asarray(pcd.colors) * 255.0 + 0.5, 0, 255).astype(np.uint8)
    return points, colors


def _read_text(path: Path) -> tuple[np.ndarray, np.ndarray | None]:
    try:
        text = path.read_text(encoding="utf-8", errors="strict")
    except (OSError, UnicodeDecodeError) as exc:
        raise CloudFileError(f"cloud file {path} cannot be read as text: {exc}") from None
    cleaned = text.replace(",", " ").replace(";", " ")
    try:  # fast path: a plain table of numbers
        data = np.loadtxt(io.StringIO(cleaned), comments=("#", "//"), ndmin=2)
        if data.shape[1] >= 3:
            return data[:, :3], _text_colors(data)
    except ValueError:
        pass
    rows = []
    for number, line in enumerate(text.splitlines(), start=1):
        line = line.strip()
        if not line or line.startswith(("#", "//")):
            continue
        fields = line.replace(",", " ").replace(";", " ").split()
        try:
            values = [float(v) for v in fields[:6]]
        except ValueError:
            if not rows:  # a header line
                continue
            raise CloudFileError(
                f"cloud file {path} line {number}: not numbers: {line[:60]!r}"
            ) from None
        if len(values) < 3:
            raise CloudFileError(f"cloud file {path} line {number}: needs x y z")
        rows.append(values)
    if not rows:
        raise CloudFileError(f"cloud file {path} holds no points")
    width = min(len(r) for r in rows)
    data = np.array([r[:width] for r in rows], dtype=float)
    return data[:, :3], _text_colors(data)


def _text_colors(data: np.ndarray) -> np.ndarray | None:
    """Columns 4-6 as RGB (0-1 or 0-255) when present."""
    if data.shape[1] < 6 or not np.isfinite(data[:, 3:6]).all():
        return None
    c = data[:, 3:6]
    scale = 255.0 if c.max() <= 1.0 else 1.0
    return np.clip(c * scale, 0, 255).astype(np.uint8)
