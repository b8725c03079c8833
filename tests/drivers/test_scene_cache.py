"""The procedural scenes shared within a process (drivers/sim/scene_cache.py): a shared
scene is the scene `build_scene` makes, array for array; any argument's difference is
another scene; what is shared cannot be changed."""

from __future__ import annotations

import json

import numpy as np
import pytest

from drivers.sim import scene_cache
from drivers.sim.render_cache import scene_digest
from drivers.sim.scene_cache import SceneCache, shared_scene
from drivers.sim.scene_sets import build_scene


@pytest.fixture
def cache(monkeypatch: pytest.MonkeyPatch) -> SceneCache:
    """An empty cache of this test's own (the process's is shared by other tests)."""
    own = SceneCache(max_scenes=2)
    monkeypatch.setattr(scene_cache, "SHARED_SCENES", own)
    return own


def test_a_shared_scene_is_the_scene_build_scene_makes(cache: SceneCache) -> None:
    shared = shared_scene(3)
    fresh = build_scene(3)
    assert shared is not fresh
    assert scene_digest(shared) == scene_digest(fresh)  # every part's arrays, bit for bit
    assert json.dumps(shared.ground_truth()) == json.dumps(fresh.ground_truth())
    assert shared_scene(3) is shared and (cache.hits, cache.misses) == (1, 1)


def test_every_argument_is_part_of_the_key(cache: SceneCache) -> None:
    base = shared_scene(3)
    views = ((0.0, -2.0, 0.9), (0.0, 2.0, 0.9))
    others = [shared_scene(4), shared_scene(3, ball_radius=0.0800001),
              shared_scene(3, view_positions=((0.0, -2.0, 0.9000001), views[1])),
              shared_scene(3, scene_set="hard")]
    assert cache.misses == 5 and cache.hits == 0  # each one built, none taken for another
    # (a view 0.1 um higher may place the balls as before: the key differs, not the scene)
    tree4, radius, _, hard = others
    assert len({scene_digest(s) for s in (base, tree4, radius, hard)}) == 4
    assert len(cache) == 2  # bounded: the least recently used went first


def test_a_shared_scene_cannot_be_changed(cache: SceneCache) -> None:
    scene = shared_scene(3)
    part = scene.parts[0]
    with pytest.raises(ValueError, match="read-only"):
        part.vertices[0, 0] = 1.0
    assert scene.tree is not None
    with pytest.raises(ValueError, match="read-only"):
        scene.tree.branches[0].polyline[0] += 1.0
    assert all(not b.centre.flags.writeable for b in scene.balls)
    assert np.array_equal(part.vertices, build_scene(3).parts[0].vertices)
