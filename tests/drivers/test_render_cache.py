"""The simulated camera's process-wide render cache: a second camera on the same scene and
pose reuses the render and gets exactly the frames a fresh render gives; anything a render
depends on that differs, down to one float's last bit, is a miss; the cache is bounded."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import replace

import numpy as np
import pytest

from drivers.sim import kinect_sim
from drivers.sim.kinect_sim import SimKinectSettings, SimulatedKinect
from drivers.sim.render_cache import RenderCache, pose_key
from drivers.sim.scene_model import SimScene
from drivers.sim.tof_noise import ToFNoiseSettings
from tests.drivers.test_sim_kinect import ball, make_rig, wall


@pytest.fixture
def shared(monkeypatch: pytest.MonkeyPatch) -> Iterator[RenderCache]:
    """An empty cache of its own for the test (the process's is left as it was)."""
    cache: RenderCache = RenderCache()
    monkeypatch.setattr(kinect_sim, "SHARED_RENDERS", cache)
    yield cache


def _scene(shift: float = 0.0) -> SimScene:
    return SimScene((wall(2.0), ball("b", (0.1 + shift, -0.8, 0.9), 0.1)))


def _frames(scene: SimScene, settings: SimKinectSettings, motor_deg: float = 0.0,
            n: int = 2) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    rig = make_rig(motor_deg)
    with SimulatedKinect(scene, rig, settings) as cam:
        return [(f.depth_mm, f.ir, f.color_bgr) for f in cam.capture_burst(n).frames]


SETTINGS = SimKinectSettings(seed=3, pace_frames=False)


def test_a_second_camera_reuses_the_render_and_its_frames_are_a_fresh_renders(
        shared: RenderCache) -> None:
    first = _frames(_scene(), SETTINGS)
    assert (shared.hits, shared.misses, len(shared)) == (0, 1, 1)
    again = _frames(_scene(), SETTINGS)  # another scene object, the same content
    assert (shared.hits, shared.misses) == (1, 1)
    [(_, render)] = shared.items()
    assert len(render.arrays()) == 8
    assert not any(a.flags.writeable for a in render.arrays())  # shared: read-only
    with pytest.raises(ValueError):
        render.color_base[0, 0] = 1
    shared.clear()
    fresh = _frames(_scene(), SETTINGS)
    assert shared.misses == 2
    for a, b, c in zip(first, again, fresh, strict=True):
        for x, y, z in zip(a, b, c, strict=True):
            assert np.array_equal(x, y) and np.array_equal(x, z)


def _one_bit_more(x: float) -> float:
    return float(np.nextafter(x, np.inf))


def _prefix(scene: SimScene, settings: SimKinectSettings) -> bytes:
    """The key of a render but for the pose, as an opened camera computes it."""
    return kinect_sim._render_key_prefix(scene, settings.params, settings.noise_settings(),
                                         settings.color_noise_levels)


@pytest.mark.parametrize("change", ["scene", "noise", "depth_noise", "params",
                                    "colour_levels", "albedo", "reflectivity", "part_order"])
def test_anything_a_render_reads_that_differs_changes_the_key(change: str) -> None:
    scene, settings = _scene(), SETTINGS
    before = _prefix(scene, settings)
    assert _prefix(_scene(), replace(SETTINGS, seed=4, serial="other")) == before  # noise only
    if change == "scene":  # one vertex coordinate one bit further
        scene = _scene(shift=_one_bit_more(0.1) - 0.1)
        assert not np.array_equal(scene.parts[1].vertices, _scene().parts[1].vertices)
    elif change == "noise":
        settings = replace(settings, tof=replace(ToFNoiseSettings(), edge_jump_mm=_one_bit_more(
            ToFNoiseSettings().edge_jump_mm)))
    elif change == "depth_noise":
        settings = replace(settings, depth_noise_mm=(1.0, _one_bit_more(2.0)))
    elif change == "params":
        ir = replace(settings.params.ir, k1=_one_bit_more(settings.params.ir.k1))
        settings = replace(settings, params=replace(settings.params, ir=ir))
    elif change == "colour_levels":
        settings = replace(settings, color_noise_levels=settings.color_noise_levels + 1)
    elif change == "albedo":
        part = replace(scene.parts[0], albedo=(0.5, 0.5, _one_bit_more(0.5)))
        scene = SimScene((part, *scene.parts[1:]))
    elif change == "reflectivity":
        part = replace(scene.parts[0], ir_reflectivity=_one_bit_more(0.5))
        scene = SimScene((part, *scene.parts[1:]))
    else:
        scene = SimScene(scene.parts[::-1])
    assert _prefix(scene, settings) != before


def test_a_pose_one_bit_away_is_another_render(shared: RenderCache) -> None:
    rig = make_rig()
    pose = rig.camera_pose()
    moved = pose.copy()
    moved[0, 3] = _one_bit_more(moved[0, 3])
    assert pose_key(moved) != pose_key(pose) and pose_key(pose.copy()) == pose_key(pose)
    scene = SimScene((wall(2.0),))
    with SimulatedKinect(scene, rig, SETTINGS) as cam:
        cam._render(pose)
        cam._render(pose)  # the camera's own cache (its key rounds the pose, as before)
    assert (shared.hits, shared.misses) == (0, 1)
    with SimulatedKinect(scene, rig, SETTINGS) as other:  # another camera: the shared cache
        other._render(moved)
    assert (shared.hits, shared.misses, len(shared)) == (0, 2, 2)


def test_the_cache_is_bounded_in_bytes() -> None:
    cache: RenderCache[str] = RenderCache(max_bytes=3000)
    for k in range(5):
        cache.put(k, f"r{k}", (np.zeros(1000, np.uint8),))
    assert [k for k, _ in cache.items()] == [2, 3, 4] and cache.nbytes == 3000
    assert cache.get(2) == "r2"  # now the most recent: 3 goes first
    cache.put(5, "r5", (np.zeros(1000, np.uint8),))
    assert [k for k, _ in cache.items()] == [4, 2, 5]
    cache.put(6, "too big", (np.zeros(3001, np.uint8),))
    assert cache.get(6) is None and len(cache) == 3
