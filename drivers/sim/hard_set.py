"""The 'hard' scene set: what each tree id's scene is made of, and its tree's shape.

Every hard tree id gets one value in each of four categories (placement, occlusion, age,
form) and three optional extras (a strong lean, dead leaves left on, clutter). The
values come from the id alone (a seeded stream of their own), so the same id is always
the same scene. The ranges are orchard facts, cited in docs/simulator.md.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from drivers.sim.tree_model import TreeShape

HARD_SALT = 0x4A415244  # keeps the category stream apart from the tree's own stream

PLACEMENTS = ("scalene", "near_isosceles", "hidden_ball", "four_balls")
OCCLUSIONS = ("open", "behind", "gap")
AGES = ("young", "mature", "old")
FORMS = ("open_center", "central_leader")
CATEGORY_NAMES = ("placement", "occlusion", "age", "form")


@dataclass(frozen=True)
class SceneCategories:
    placement: str
    occlusion: str
    age: str
    form: str
    lean: bool
    dead_leaves: bool
    clutter: bool

    def to_dict(self) -> dict[str, Any]:
        return {"placement": self.placement, "occlusion": self.occlusion, "age": self.age,
                "form": self.form, "lean": self.lean, "dead_leaves": self.dead_leaves,
                "clutter": self.clutter}


def hard_categories(tree_id: int) -> SceneCategories:
    """The categories of hard tree `tree_id`. Placement cycles with the id so every run of
    four ids holds each kind; the others are drawn (young and central-leader trees are
    about a third of an orchard block that is being renewed or retrained)."""
    rng = np.random.default_rng([HARD_SALT, tree_id % (1 << 63)])
    placement = PLACEMENTS[tree_id % len(PLACEMENTS)]
    occlusion = OCCLUSIONS[int(rng.integers(0, len(OCCLUSIONS)))]
    age = str(rng.choice(AGES, p=[0.3, 0.45, 0.25]))
    form = str(rng.choice(FORMS, p=[0.65, 0.35]))
    lean = bool(rng.random() < 0.3)
    dead_leaves = bool(rng.random() < 0.4)
    clutter = bool(rng.random() < 0.5)
    if form == "central_leader" and occlusion == "behind":
        occlusion = "gap"  # the mirrored pair is an open-center construction
    return SceneCategories(placement, occlusion, age, form, lean, dead_leaves, clutter)


def hard_tree_shape(cat: SceneCategories) -> TreeShape:
    """The tree ranges of one hard scene (see docs/simulator.md for the sources)."""
    shape = TreeShape(
        # Some laterals reach beyond their primary's tip: the longest path is not always
        # the primary.
        lateral_tip_margin_m=-0.08,
        primary_elevation_deg=(25.0, 70.0),
        dead_branch_probability=0.5,
    )
    if cat.age == "young":
        # 2-3 year old trees: one or two seasons of extension growth on the scaffolds.
        shape = replace(
            shape, height_m=(0.75, 1.20), root_radius_m=(0.013, 0.025),
            primary_length_m=(0.30, 0.60), lateral_count=(0, 3), lateral_length_m=(0.05, 0.25),
            lateral_radius_m=(0.003, 0.007), lateral_tip_margin_m=0.02,
            tip_radius_m=0.004, dead_length_m=(0.05, 0.2), crown_radius_max_m=0.6,
        )
    elif cat.age == "old":
        shape = replace(
            shape, height_m=(1.6, 2.0), root_radius_m=(0.045, 0.075),
            trunk_height_m=(0.35, 0.70), primary_length_m=(0.80, 1.50),
            primary_radius_ratio=(0.45, 0.65), lateral_count=(3, 6),
            lateral_length_m=(0.10, 0.50), lateral_radius_m=(0.004, 0.014),
        )
    else:
        shape = replace(shape, root_radius_m=(0.030, 0.045), primary_length_m=(0.60, 1.40))
    if cat.form == "central_leader":
        lo, hi = shape.primary_length_m
        young = cat.age == "young"
        shape = replace(shape, form="central_leader", primary_count=(4, 6),
                        trunk_height_m=(0.35, 0.60),
                        height_m=(0.9, 1.4) if young else (1.4, 2.0),
                        primary_length_m=(lo * 0.7, hi * 0.8),
                        primary_radius_ratio=(0.35, 0.55))
    if cat.lean:
        shape = replace(shape, trunk_lean_min_deg=8.0, trunk_lean_max_deg=18.0)
    if cat.occlusion == "behind" and cat.form == "open_center":
        shape = replace(shape, mirror_pair=True, primary_min_separation_deg=50.0)
    return shape
