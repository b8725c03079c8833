"""Configuration of target-ball detection:
a light module (no scipy), so loading the station's configuration
does not import the algorithm (`pipeline.sphere_detection`)."""

from __future__ import annotations

from dataclasses import dataclass

from config_field import opt


@dataclass(frozen=True)
class SphereDetectionConfig:
    normal_neighbours: int = opt(12, "neighbours for the normals that cast votes", min=3)
    max_vote_points: int = opt(
        12000, "random subset of points that vote (seeded); all points verify", min=100
    )
    vote_cell_fraction: float = opt(
        0.25, "vote grid cell size as a fraction of the ball radius", min=0.05, max=1.0
    )
    min_votes: int = opt(
        60, "votes (27-cell sum) a candidate centre needs, counted as if every point voted "
        "(scaled down with the voting subset)",
        min=1
    )
    max_candidates: int = opt(25, "vote peaks verified at most", min=1)
    initial_band_fraction: float = opt(
        0.35, "first inlier band of the refinement, fraction of the radius", min=0.01, max=1.0
    )
    inlier_band: float = opt(
        0.005, "final inlier band | |p - c| - r | in metres (~3 sigma of noise)",
        min=0.0005, max=0.1
    )
    refine_iterations: int = opt(12, "Gauss-Newton iterations of the centre", min=1)
    min_inliers: int = opt(80, "a ball needs at least this many inliers", min=4)
    max_rms: float = opt(
        0.0022, "largest RMS radial residual of a ball's inliers, metres; keep it well below "
        "inlier_band / sqrt(3), the RMS of clutter filling the band",
        min=0.0001, max=0.05
    )
    radius_tolerance: float = opt(
        0.15, "freely fitted radius within this fraction of the known radius", min=0.01, max=1.0
    )
    cap_half_angle_deg: float = opt(
        60.0, "half-angle of the cap checked for coverage, degrees", min=10.0, max=85.0
    )
    min_coverage: float = opt(
        0.7, "fraction of the cap's equal-area bins that must hold inliers", min=0.0, max=1.0
    )
    min_roundness: float = opt(
        0.35, "smaller/larger spread of the cap across its axis (1 = round)", min=0.0, max=1.0
    )
    max_interior_fraction: float = opt(
        0.1, "points inside the ball, as a fraction of its inliers", min=0.0
    )
    shell_width_fraction: float = opt(
        0.5, "clutter shell beyond the ball surface, fraction of the radius", min=0.05, max=2.0
    )
    max_shell_fraction: float = opt(
        0.5, "points in the clutter shell (outside the stand column), as a fraction of "
        "inliers: a ball stands free, a cylinder continues",
        min=0.0
    )
    stand_column_fraction: float = opt(
        0.4, "half-width of the stand column below a ball, fraction of radius", min=0.0, max=1.0
    )
    max_balls: int = opt(5, "balls returned at most, best first", min=1)
