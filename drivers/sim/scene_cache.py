"""Procedural scenes shared by the simulated stations of one process.

`build_scene` is deterministic: the same tree id, ball radius, view positions and scene set
give the same scene, array for array. A process that scans one tree several times (the
test suite scans tree 6 fifteen times for the platform faults; a benchmark that repeats a
scan) builds it once here (about 0.3 s of CPU a scene: the tree, its tube meshes, the
neighbours and the balls placed for the views). The key is every argument exactly (floats
by value, no rounding); a cached scene's arrays are read-only, so no user can change what
the next one gets. Few entries are kept (least recently used first out): a scene is a few
MB. `build_scene` itself never caches (its determinism is tested by building twice).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from drivers.sim.lru_cache import CostBoundedLru
from drivers.sim.orchard_scene import NOMINAL_VIEW_POSITIONS
from drivers.sim.scene_model import SimScene
from drivers.sim.scene_sets import build_scene

MAX_SCENES = 8

SceneKey = tuple[int, float, tuple[tuple[float, ...], ...], str]


class SceneCache(CostBoundedLru[SimScene]):
    """A small LRU map from `build_scene`'s arguments to its read-only scene."""

    def __init__(self, max_scenes: int = MAX_SCENES) -> None:
        super().__init__(max_scenes)

    @property
    def max_scenes(self) -> int:
        return self.capacity

    def put(self, key: SceneKey, scene: SimScene) -> SimScene:
        _freeze(scene)
        self._keep(key, scene, 1)
        return scene


SHARED_SCENES = SceneCache()


def scene_key(tree_id: int, ball_radius: float,
              view_positions: tuple[tuple[float, float, float], ...],
              scene_set: str) -> SceneKey:
    return (int(tree_id), float(ball_radius),
            tuple(tuple(float(c) for c in p) for p in view_positions), str(scene_set))


def shared_scene(
    tree_id: int,
    ball_radius: float = 0.08,
    view_positions: tuple[tuple[float, float, float], ...] = NOMINAL_VIEW_POSITIONS,
    scene_set: str = "standard",
) -> SimScene:
    """`build_scene(...)` once per process for the same arguments (read-only arrays)."""
    key = scene_key(tree_id, ball_radius, view_positions, scene_set)
    scene = SHARED_SCENES.get(key)
    if scene is None:
        scene = SHARED_SCENES.put(key, build_scene(tree_id, ball_radius, view_positions,
                                                   scene_set))
    return scene


def _freeze(value: Any) -> None:
    """Every numpy array reachable from `value` (dataclass fields, sequences, dicts) made
    read-only."""
    if isinstance(value, np.ndarray):
        value.flags.writeable = False
    elif dataclasses.is_dataclass(value) and not isinstance(value, type):
        for f in dataclasses.fields(value):
            _freeze(getattr(value, f.name))
    elif isinstance(value, (list, tuple)):
        for v in value:
            _freeze(v)
    elif isinstance(value, dict):
        for v in value.values():
            _freeze(v)
