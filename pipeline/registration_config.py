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
    axis_fit_above_error: float = opt(
        0.0015, "a match of three or more balls whose free (six-parameter) fit has an "
        "estimated error over this (balls nearly in a line or close together) is refitted "
        "as a turn about the calibrated axis plus a shift with the platform's tilt as a "
        "prior, used when the balls agree with that within their centre errors and its "
        "estimated error is lower; metres (0: never)", min=0.0
    )
    platform_tilt_sigma_deg: float = opt(
        0.03, "the platform's tilt (wobble of its bearing about a horizontal axis), degrees, "
        "one sigma: the prior of the refit of balls nearly in a line, and what two balls + "
        "axis add to their estimated error for it; a new slewing ring's 0.1-0.25 mm of axial "
        "play over a 0.4-0.5 m ball track (docs/pipeline-registration.md)",
        min=0.0001, max=5.0
    )
    platform_tilt_gate_sigmas: float = opt(
        3.0, "the refit is refused when its tilt exceeds this many platform_tilt_sigma_deg",
        min=0.5, max=20.0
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
