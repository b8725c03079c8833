"""Configuration of the platform-axis fallback registration:
a light module (no scipy), so loading the station's configuration
does not import the algorithm (`pipeline.axis_refinement`)."""

from __future__ import annotations

from dataclasses import dataclass

from config_field import opt


@dataclass(frozen=True)
class AxisRefinementConfig:
    enabled: bool = opt(
        True, "refine the platform fallback (angle about the calibrated axis and the axis "
        "offset)"
    )
    max_angle_deg: float = opt(2.0, "largest angle correction accepted, degrees", min=0.1, max=10.0)
    max_shift: float = opt(
        0.02, "largest horizontal shift accepted (about twice the axis offset), metres",
        min=0.0, max=0.2
    )
    band_low: float = opt(
        0.06, "vertical cylinders are fitted between this height and band_high, metres above "
        "the station origin (the ground)",
        min=-1.0, max=3.0
    )
    band_high: float = opt(
        0.30, "top of that band, metres (below the balls and, on most trees, the first fork)",
        min=-1.0, max=3.0
    )
    cell: float = opt(
        0.02, "grid cell that groups the band's points into cylinders, metres", min=0.002, max=0.2
    )
    max_cylinder_width: float = opt(
        0.6, "wider groups are not a cylinder (a wall, a bush), metres", min=0.01, max=5.0
    )
    min_cylinder_points: int = opt(40, "points each view needs on a cylinder", min=5)
    points_per_cylinder: int = opt(400, "random subset per cylinder and view (seeded)", min=10)
    fit_scale: float = opt(
        0.002, "scale of the robust (Cauchy) loss of radial residuals, metres",
        min=0.0001, max=0.05
    )
    max_fit_rms: float = opt(
        0.004, "a cylinder whose robust RMS residual exceeds this is dropped, metres",
        min=0.0001, max=0.05
    )
    max_off_axis_fit_rms: float = opt(
        0.002, "the same limit for cylinders farther than min_lever from the axis (a square "
        "post fits 2.6-3.5 mm there and turns the angle), metres",
        min=0.0001, max=0.05
    )
    max_cylinders: int = opt(12, "cylinders in the joint fit at most (best sampled)", min=1)
    single_object_angle: bool = opt(
        True, "estimate the angle from one cylinder away from the axis when it lies at least "
        "min_lever in front of or behind the axis (the turn moves it across the view, where "
        "its fit has no depth bias); reported as weak"
    )
    min_lever: float = opt(
        0.25, "the angle is estimated only when two cylinders or balls are this far from the "
        "axis, metres",
        min=0.0, max=3.0
    )
    anchor_weight: float = opt(
        30.0, "weight of a paired ball centre against one cylinder point", min=0.0
    )
    max_depth_bias: float = opt(
        0.003, "a larger estimated depth bias is not believed (a post or weed took the "
        "freedom): refit without it, metres",
        min=0.0, max=0.05
    )
    systematic_error: float = opt(
        0.003, "along-view error of the shift the fit cannot see (two opposite halves of "
        "each cylinder; forced fallback on the benchmark's hard set: up to 3.2 mm from the "
        "trunk alone, 2.8 mm with the branch pieces, with fit residuals as good as "
        "elsewhere), metres; enters estimated_error",
        min=0.0, max=0.05
    )
    error_sigmas: float = opt(
        4.0, "estimated_error (a bound on the worst tree point) adds this many standard "
        "errors of the fit at the farthest point from the axis to systematic_error (the "
        "points of a piece are not independent: 3 left hard tree 32 just under its true "
        "3.7 mm)", min=0.0, max=10.0
    )
    shift_from_axis: bool = opt(
        True, "after the joint fit, refit the shift on the cylinders near the axis alone "
        "(the trunk), the angle held"
    )
    depth_bias: bool = opt(
        True, "estimate one common depth bias of the halves of the cylinders away from the "
        "axis (their radius fits small: lost grazing edges)"
    )
    crown_segments: bool = opt(
        True, "add straight branch pieces both views see away from the axis "
        "(pipeline/crown_segments.py) to the cylinder fit (always, or with crown_always "
        "false only when the low band leaves the angle unobservable)"
    )
    crown_always: bool = opt(
        True, "add the branch pieces to every refinement, not only when the low band leaves "
        "the angle unobservable (forced fallback, worst tree max: hard set 0.58 -> 0.49 cm, "
        "standard set 0.40 -> 0.25 cm; ~1 s more CPU per fallback)"
    )
    crown_high: float = opt(2.0, "highest branch piece used, metres", min=0.0, max=5.0)
    segment_spacing: float = opt(
        0.06, "one branch-piece seed per cell of this size, metres", min=0.01, max=0.5
    )
    segment_radius: float = opt(
        0.06, "points within this of a seed make the piece, metres", min=0.005, max=0.3
    )
    min_segment_points: int = opt(20, "points each view needs on a branch piece", min=5)
    segment_points: int = opt(80, "random subset per piece and view (seeded)", min=5)
    min_linearity: float = opt(
        0.75, "a piece is used when (l1 - l2) / l1 of its points' PCA reaches this",
        min=0.0, max=1.0
    )
    max_crown_segments: int = opt(30, "branch pieces at most (most line-like)", min=1)
    min_crown_segments: int = opt(
        3, "the branch pieces give the angle only when at least this many fit", min=1
    )
    anchor_gate: float = opt(
        0.04, "a ball pairs with the other view's ball predicted within this by the nominal "
        "rotation, metres",
        min=0.001, max=0.5
    )
