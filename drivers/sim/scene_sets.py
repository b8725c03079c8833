"""The procedural scene sets: "standard" (the orchard of orchard_scene.py) and "hard"
(hard_scene.py, which builds on the standard one's parts). Choosing here keeps the two
builders out of an import cycle."""

from __future__ import annotations

from drivers.sim.errors import SceneError
from drivers.sim.hard_scene import build_hard_scene
from drivers.sim.orchard_scene import NOMINAL_VIEW_POSITIONS, build_orchard_scene, check_ball_radius
from drivers.sim.scene_model import SimScene

SCENE_SETS = ("standard", "hard")


def build_scene(
    tree_id: int,
    ball_radius: float = 0.08,
    view_positions: tuple[tuple[float, float, float], ...] = NOMINAL_VIEW_POSITIONS,
    scene_set: str = "standard",
) -> SimScene:
    """The procedural scene of `tree_id` in `scene_set` (deterministic)."""
    check_ball_radius(ball_radius)
    if scene_set not in SCENE_SETS:
        raise SceneError(f"unknown scene set {scene_set!r} (one of {', '.join(SCENE_SETS)})")
    if scene_set == "hard":
        return build_hard_scene(tree_id, ball_radius, view_positions)
    return build_orchard_scene(tree_id, ball_radius, view_positions)
