"""Configuration of the two-view registration:
a light module (no scipy), so loading the station's configuration
does not import the algorithm (`pipeline.registration`)."""

from __future__ import annotations

from dataclasses import dataclass, field

from config_field import opt
from pipeline.axis_refinement_config import AxisRefinementConfig
from pipeline.ball_registration_config import BallMatchConfig
from pipeline.fine_registration_config import FineRegistrationConfig
from pipeline.sphere_detection_config import SphereDetectionConfig


@dataclass(frozen=True)
class RegistrationConfig:
    spheres: SphereDetectionConfig = field(default_factory=SphereDetectionConfig)
    use_balls: bool = opt(
        True, "register by the target balls; false forces the platform fallback (to measure "
        "it)"
    )
    matching: BallMatchConfig = field(default_factory=BallMatchConfig)
    two_balls: bool = opt(
        True, "without a match of three balls, register by two balls paired by the platform "
        "and the calibrated axis (turn + offset) when they agree within their centre errors; "
        "false: the platform fallback (one paired ball at most anchors its refinement)"
    )
    max_ball_residual: float = opt(
        0.005, "largest ball-centre residual of an accepted ball transform, metres", min=0.0001
    )
    max_angle_from_nominal_deg: float = opt(
        3.0, "a ball correspondence agrees with the platform only if its rotation is within "
        "this of the nominal one, degrees",
        min=0.0, max=180.0
    )
    max_offset_from_nominal: float = opt(
        0.05, "... and it moves no ball farther than this from where the nominal rotation "
        "puts it, metres",
        min=0.0
    )
    platform_axis_xy: tuple[float, ...] = opt(
        (0.0, 0.0), "calibrated platform axis (x, y) in the station frame, metres", length=2
    )
    fine: FineRegistrationConfig = field(default_factory=FineRegistrationConfig)
    fallback: AxisRefinementConfig = field(default_factory=AxisRefinementConfig)
