"""Configuration of the cylinder / surface mesh:
a light module (no scipy), so loading the station's configuration
does not import the algorithm (`pipeline.cylinder_mesh`)."""

from __future__ import annotations

from dataclasses import dataclass

from config_field import opt


@dataclass(frozen=True)
class MeshConfig:
    sides: int = opt(12, "vertices around each cone end", min=3, max=64)
    alpha: float = opt(
        0.03, "alpha-shape radius, m (about the thinnest branch's diameter and several point "
        "spacings)",
        min=0.001, max=1.0
    )
    alpha_voxel: float = opt(
        0.015, "voxel size the cloud is thinned to before the alpha shape, m", min=0.0, max=0.1
    )
    alpha_max_points: int = opt(
        20_000, "at most this many points go into the alpha shape (evenly strided)", min=4
    )
    alpha_shape: bool = opt(
        True, "also build the alpha-shape surface of the cleaned cloud (surface.ply)"
    )
