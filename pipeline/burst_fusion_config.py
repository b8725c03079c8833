"""Configuration of burst fusion:
a light module (no numpy, no geometry), so loading the station's configuration
does not import the algorithm (`pipeline.burst_fusion`)."""

from __future__ import annotations

from dataclasses import dataclass

from config_field import opt


@dataclass(frozen=True)
class FusionConfig:
    min_valid_fraction: float = opt(
        0.5, "a pixel must have depth in at least this fraction of the burst frames",
        min=0.0, max=1.0
    )
    max_spread_mm: float = opt(
        15.0, "drop a pixel whose valid depths have a median absolute deviation above this, "
        "mm (0 disables)",
        min=0.0
    )
    undistortion: str = opt(
        "exact", "exact: each depth sample along its own pixel's ray (inverse distortion); "
        "nearest: libfreenect2's nearest-pixel resampling (moves samples up to 0.5 px)",
        choices=["exact", "nearest"]
    )
