"""A scene from a triangle mesh file (`station scan --sim --scene PATH`).

The mesh is in the station frame, in metres (contracts.md); it may hold target balls,
ground and neighbouring trees. Its vertex colours, when present, are the albedo. Such a
scene has no known branches: its ground truth holds none.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from drivers.sim.errors import SceneError
from drivers.sim.open3d_import import import_open3d
from drivers.sim.orchard_scene import REFLECTIVITY
from drivers.sim.scene_model import ScenePart, SimScene

MESH_SUFFIXES = (".ply", ".obj")
DEFAULT_MESH_ALBEDO = (0.40, 0.32, 0.25)


def load_mesh_scene(path: str | Path) -> SimScene:
    """The scene of a PLY or OBJ triangle mesh; SceneError naming the file otherwise."""
    p = Path(path)
    if p.suffix.lower() not in MESH_SUFFIXES:
        raise SceneError(f"scene file {p} must be a PLY or OBJ triangle mesh")
    if not p.is_file():
        raise SceneError(f"scene file {p} does not exist")
    o3d = import_open3d()  # heavy: only when a scene file is actually read

    try:
        # Open3D only logs a warning on a bad file; the checks below turn it into an error.
        with o3d.utility.VerbosityContextManager(o3d.utility.VerbosityLevel.Error):
            mesh = o3d.io.read_triangle_mesh(str(p))
    except (RuntimeError, OSError, UnicodeDecodeError) as exc:
        raise SceneError(f"scene file {p} cannot be read: {exc}") from exc
    vertices = np.asarray(mesh.vertices, dtype=float)
    triangles = np.asarray(mesh.triangles, dtype=np.int64)
    if len(vertices) == 0 or len(triangles) == 0:
        raise SceneError(f"scene file {p} holds no triangles (unreadable or empty mesh)")
    if not np.isfinite(vertices).all():
        raise SceneError(f"scene file {p} has non-finite vertex coordinates")
    if triangles.min() < 0 or triangles.max() >= len(vertices):
        raise SceneError(f"scene file {p} has triangles that index missing vertices")

    triangle_albedo = None
    if mesh.has_vertex_colors():
        colours = np.clip(np.asarray(mesh.vertex_colors, dtype=float), 0.0, 1.0)
        triangle_albedo = colours[triangles].mean(axis=1).astype(np.float32)
    part = ScenePart(
        name=p.stem,
        kind="mesh",
        vertices=vertices,
        triangles=triangles.astype(np.int32),
        albedo=DEFAULT_MESH_ALBEDO,
        ir_reflectivity=REFLECTIVITY["mesh"],
        triangle_albedo=triangle_albedo,
    )
    return SimScene((part,), source=str(p))
