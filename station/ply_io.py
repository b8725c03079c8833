"""Binary little-endian PLY for clouds and meshes, written atomically.

Written by hand (a header and one numpy buffer) so every result file goes through the
same atomic write; any PLY reader (Open3D, MeshLab, CloudCompare) opens them.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fileio.atomic_io import write_bytes_atomic


def _vertex_block(points: np.ndarray, colors: np.ndarray | tuple[int, int, int] | None
                  ) -> tuple[int, list[str], bytes]:
    """(count, header property lines, binary rows) of float32 x y z [+ uchar r g b];
    `colors` is one RGB per point, one RGB for all, or None."""
    pts = np.asarray(points, dtype="<f4").reshape(-1, 3)
    props = ["property float x", "property float y", "property float z"]
    dtype = [("x", "<f4"), ("y", "<f4"), ("z", "<f4")]
    if colors is not None:
        props += ["property uchar red", "property uchar green", "property uchar blue"]
        dtype += [("r", "u1"), ("g", "u1"), ("b", "u1")]
    rows = np.empty(len(pts), dtype=dtype)
    rows["x"], rows["y"], rows["z"] = pts[:, 0], pts[:, 1], pts[:, 2]
    if colors is not None:
        c = np.broadcast_to(np.asarray(colors, dtype=np.uint8).reshape(-1, 3), (len(pts), 3))
        rows["r"], rows["g"], rows["b"] = c[:, 0], c[:, 1], c[:, 2]
    return len(pts), props, rows.tobytes()


def cloud_ply_bytes(points: np.ndarray, colors: np.ndarray | None = None) -> bytes:
    n, props, rows = _vertex_block(points, colors)
    header = "\n".join(["ply", "format binary_little_endian 1.0",
                        f"element vertex {n}", *props, "end_header", ""])
    return header.encode("ascii") + rows


def mesh_ply_bytes(vertices: np.ndarray, triangles: np.ndarray,
                   color: tuple[int, int, int] | None = None) -> bytes:
    n, vprops, vrows = _vertex_block(vertices, color)
    t = np.asarray(triangles, dtype="<i4").reshape(-1, 3)
    frows = np.empty(len(t), dtype=[("n", "u1"), ("i", "<i4", (3,))])
    frows["n"], frows["i"] = 3, t
    header = "\n".join([
        "ply", "format binary_little_endian 1.0", f"element vertex {n}", *vprops,
        f"element face {len(t)}", "property list uchar int vertex_indices", "end_header", "",
    ])
    return header.encode("ascii") + vrows + frows.tobytes()


def write_cloud_ply(path: Path, points: np.ndarray, colors: np.ndarray | None = None) -> None:
    write_bytes_atomic(path, cloud_ply_bytes(points, colors))


def write_mesh_ply(path: Path, vertices: np.ndarray, triangles: np.ndarray,
                   color: tuple[int, int, int] | None = None) -> None:
    write_bytes_atomic(path, mesh_ply_bytes(vertices, triangles, color))
