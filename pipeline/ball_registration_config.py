"""Configuration of the ball correspondence search:
a light module (no numpy), so loading the station's configuration
does not import the algorithm (`pipeline.ball_registration`)."""

from __future__ import annotations

from dataclasses import dataclass

from config_field import opt


@dataclass(frozen=True)
class BallMatchConfig:
    centre_error_floor: float = opt(
        0.0003, "least centre error assumed for a ball, metres (the sphere fit's own standard "
        "error is used when larger; covers what the fit's statistics miss: range bias, "
        "radius error)",
        min=0.00001, max=0.02
    )
    gate_sigmas: float = opt(
        5.0, "side-length differences and Kabsch residuals of a correspondence must stay "
        "within this many combined centre errors",
        min=1.0, max=100.0
    )
