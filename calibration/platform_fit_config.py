"""Configuration of the platform-axis calibration fit:
a light module (no scipy), so loading the station's configuration
does not import the algorithm (`calibration.platform_fit`)."""

from __future__ import annotations

from dataclasses import dataclass

from config_field import opt


@dataclass(frozen=True)
class PlatformFitConfig:
    centre_error: float = opt(
        0.001, "ball-centre error assumed when matching the views' balls, metres (the "
        "correspondence test of pipeline.ball_registration)",
        min=0.00001, max=0.02
    )
    match_distance: float = opt(
        0.03, "a ball is paired with a view-0 ball predicted within this, metres",
        min=0.001, max=0.5
    )
    max_angle_error_deg: float = opt(
        5.0, "largest difference between a view's true and commanded angle, degrees (wider "
        "gets a mismatch through)",
        min=0.1, max=45.0
    )
    min_full_views: int = opt(3, "views (view 0 included) that must show 3 matched balls", min=3)
    min_angle_span_deg: float = opt(
        30.0, "the largest turn among the full views must reach this, degrees", min=1.0, max=180.0
    )
    max_residual: float = opt(
        0.005, "largest ball-centre residual of an accepted calibration, metres", min=0.0001
    )
    iterations: int = opt(30, "Levenberg-Marquardt iterations at most", min=1)
