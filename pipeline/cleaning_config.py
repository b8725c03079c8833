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
    sor_keep_curves: bool = opt(
        True, "put back points SOR removed that lie on a well-sampled curve (a thin branch, "
        "one to three pixels wide: SOR's k = 40 neighbours span 10 cm along it and call it "
        "sparse)"
    )
    curve_neighbours: int = opt(
        16, "neighbours whose spread decides whether a point lies on a curve", min=3, max=40
    )
    curve_min_linearity: float = opt(
        0.75, "least linearity (l1 - l2) / l1 of those neighbours' covariance", min=0.0, max=1.0
    )
    curve_max_spacing: float = opt(
        2.5, "largest distance to the 2nd neighbour, in median nearest-neighbour spacings",
        min=1.0, max=20.0
    )
    curve_min_height: float = opt(
        0.25, "thin curves are put back only this high above the ground, m: lower ones are "
        "grass and weeds (a tree's wood there is its trunk, which SOR keeps)",
        min=0.0, max=5.0
    )
    curve_max_straight_run: float = opt(
        0.9, "thin curves in a dead-straight run longer than this (within 0.5 m of them) "
        "stay removed: a trellis "
        "wire, not wood, m (0: no test)", min=0.0, max=10.0
    )
    voxel_size: float = opt(0.0, "voxel grid size in metres; 0 keeps every point", min=0.0)
    target_margin: float = opt(
        0.015, "points within ball radius + this of a ball centre are target", min=0.0, max=0.2
    )
    stand_radius: float = opt(
        0.03, "points within this horizontal distance below a ball are its stand", min=0.0, max=0.3
    )
