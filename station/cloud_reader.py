"""Reads a tree cloud from elsewhere for `station process --cloud` (PLY, PCD, XYZ, text).

Every reader checks what a header declares against the file's size before it allocates,
and a cloud above `max_points` is thinned while it is read (every k-th point kept), so
time and memory stay bounded whatever the file claims (docs/processing.md).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from station.cloud_errors import CloudFileError
from station.cloud_pcd_reader import read_pcd
from station.cloud_ply_reader import CloudData, read_ply
from station.cloud_text_reader import read_text_table

__all__ = ["DEFAULT_MAX_READ_POINTS", "CloudData", "CloudFileError", "read_cloud",
           "read_cloud_data"]

TEXT = {".xyz", ".txt", ".csv", ".pts", ".asc"}
DEFAULT_MAX_READ_POINTS = 2_000_000


def read_cloud(path: Path, max_points: int = DEFAULT_MAX_READ_POINTS
               ) -> tuple[np.ndarray, np.ndarray | None]:
    """(points (N, 3) float64 m, colours (N, 3) uint8 or None); non-finite rows dropped."""
    data = read_cloud_data(path, max_points)
    return data.points, data.colors


def read_cloud_data(path: Path, max_points: int = DEFAULT_MAX_READ_POINTS) -> CloudData:
    """The cloud with how many points its file holds and the thinning stride used."""
    path = Path(path)
    if path.is_dir():
        raise CloudFileError(f"cloud file {path} is a directory, not a cloud file")
    if not path.is_file():
        raise CloudFileError(f"cloud file {path} does not exist")
    if max_points < 1:
        raise CloudFileError("the largest cloud to read must be at least one point")
    suffix = path.suffix.lower()
    # Damaged values (signalling NaNs, overflowing text numbers) become non-finite rows,
    # which are dropped below: no numpy warning reaches the operator's terminal.
    with np.errstate(all="ignore"):
        return _finite_only(path, _read(path, suffix, max_points))


def _read(path: Path, suffix: str, max_points: int) -> CloudData:
    try:
        if path.stat().st_size == 0:
            raise CloudFileError(f"cloud file {path} is empty")
        if suffix == ".ply":
            data = read_ply(path, max_points)
        elif suffix == ".pcd":
            data = read_pcd(path, max_points)
        elif suffix in TEXT:
            rows, declared, stride = read_text_table(path, max_points)
            data = CloudData(rows[:, :3].astype(np.float64), _text_colors(rows), declared,
                             stride)
        else:
            raise CloudFileError(
                f"cloud file {path} has an unknown extension {suffix!r}: use .ply, .pcd, "
                ".xyz or a text file (.txt/.csv) with x y z first"
            )
    except OSError as exc:
        raise CloudFileError(f"cloud file {path} cannot be read: {exc.strerror or exc}"
                             ) from None
    except MemoryError:
        raise CloudFileError(f"cloud file {path} is too large to read") from None
    return data


def _finite_only(path: Path, data: CloudData) -> CloudData:
    finite = np.isfinite(data.points).all(axis=1)
    if not finite.all():
        data.points = data.points[finite]
        data.colors = data.colors[finite] if data.colors is not None else None
    if len(data.points) == 0:
        raise CloudFileError(f"cloud file {path} holds no finite points")
    return data


def _text_colors(data: np.ndarray) -> np.ndarray | None:
    """Columns 4-6 as RGB (0-1 or 0-255) when present."""
    if data.shape[1] < 6 or len(data) == 0 or not np.isfinite(data[:, 3:6]).all():
        return None
    c = data[:, 3:6]
    scale = 255.0 if c.max() <= 1.0 else 1.0
    return np.clip(c * scale, 0, 255).astype(np.uint8)
