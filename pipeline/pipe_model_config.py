"""Configuration of the pipe model (branch radii):
a light module (no scipy), so loading the station's configuration
does not import the algorithm (`pipeline.pipe_model`)."""

from __future__ import annotations

from dataclasses import dataclass

from config_field import opt


@dataclass(frozen=True)
class ModelConfig:
    pipe_exponent: float = opt(2.0, "n in r_parent^n = sum r_child^n", min=1.0, max=4.0)
    root_radius: float | None = opt(
        None, "root radius, m; none: estimate it from the lowest trunk slice", min=0.001, max=0.5
    )
    share_by: str = opt(
        "tips", "a parent's cross-section is shared among its children in proportion to the "
        "tips or the skeleton length below each",
        choices=["tips", "length"]
    )
    min_radius: float = opt(
        0.003, "no radius below this, m (thin tips; breaks conservation there)", min=0.0, max=0.1
    )
    slice_offset: float = opt(
        0.02, "the root-radius slice starts this far above the root (skips the ground "
        "contact and root flare), m",
        min=0.0, max=0.5
    )
    slice_height: float = opt(
        0.06, "height of the slice used to estimate the root radius, m", min=0.005, max=0.5
    )
    slice_max_distance: float = opt(
        0.15, "slice points farther than this horizontally from the root are ignored, m",
        min=0.01, max=1.0
    )
    min_slice_points: int = opt(30, "fewer slice points than this cannot give a root radius", min=3)
