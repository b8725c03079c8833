"""Configuration of cloud cleaning:
a light module (no scipy), so loading the station's configuration
does not import the algorithm (`pipeline.cleaning`)."""

from __future__ import annotations

from dataclasses import dataclass

from config_field import opt


@dataclass(frozen=True)
class CleaningConfig:
    box_min: tuple[float, ...] = opt(
        (-1.2, -1.2, -0.2), "pass-through box lower corner (x, y, z), station frame, metres",
        length=3
    )
    box_max: tuple[float, ...] = opt(
        (1.2, 1.2, 2.2),
        "pass-through box upper corner (x, y, z); neighbours stand 1.5 m away along x",
        length=3
    )
    remove_ground: bool = opt(True, "fit and drop the ground plane")
    ground_search_height: float = opt(
        0.25, "only points below this z (metres) are ground candidates", min=-1.0, max=2.0
    )
    ground_distance: float = opt(
        0.02, "RANSAC inlier distance to the ground plane, metres", min=0.001, max=0.2
    )
    ground_max_tilt_deg: float = opt(
        10.0, "largest tilt of the ground plane from horizontal, degrees", min=0.0, max=45.0
    )
    ground_band: float = opt(
        0.03, "points below plane + this height (metres) are dropped as ground", min=0.0, max=0.5
    )
    ground_iterations: int = opt(200, "RANSAC samples for the ground plane", min=1)
    min_ground_points: int = opt(
        200, "fewer ground inliers than this: no plane, drop z < ground_band", min=3
    )
    sor_k: int = opt(40, "Statistical Outlier Removal neighbours k (paper: 40)", min=1)
    sor_std_ratio: float = opt(
        0.5, "SOR lambda: outlier if mean distance > mean + lambda*std (paper: 0.5)",
        min=0.0, max=10.0
    )
    voxel_size: float = opt(0.0, "voxel grid size in metres; 0 keeps every point", min=0.0)
    target_margin: float = opt(
        0.015, "points within ball radius + this of a ball centre are target", min=0.0, max=0.2
    )
    stand_radius: float = opt(
        0.03, "points within this horizontal distance below a ball are its stand", min=0.0, max=0.3
    )
