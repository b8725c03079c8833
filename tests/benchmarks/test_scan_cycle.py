"""The scan benchmark's replay camera (benchmarks/replay_freenect2.py) and its per-view
overhead arithmetic (benchmarks/scan_cycle.py)."""

from __future__ import annotations

import math

import numpy as np

from benchmarks.replay_freenect2 import (
    ReplayModule,
    ReplaySource,
    SyncMultiFrameListener,
    to_sensor_layout,
)
from benchmarks.scan_cycle import Timeline, view_overheads
from drivers.kinect.freenect2_camera import Freenect2Camera
from drivers.sim.rig import RigMechanics, SimRig
from geometry.kinect_params import default_camera_params
from geometry.station_pose import view0_camera_pose
from tests.station.fakes import FakeCamera


def test_the_listener_follows_libfreenect2() -> None:
    """src/frame_listener_impl.cpp: a new set replaces the pending one; sets arriving
    while one is held (not released) are dropped."""
    listener = SyncMultiFrameListener(7)
    assert listener.waitForNewFrame(milliseconds=1) is None
    listener.on_new_frames({"n": 1})  # type: ignore[dict-item]
    listener.on_new_frames({"n": 2})  # type: ignore[dict-item]
    held = listener.waitForNewFrame(milliseconds=1)
    assert held == {"n": 2} and listener.replaced == 1
    listener.on_new_frames({"n": 3})  # type: ignore[dict-item]
    assert listener.dropped == 1 and listener.waitForNewFrame(milliseconds=1) is None
    listener.release(held)  # type: ignore[arg-type]
    listener.on_new_frames({"n": 4})  # type: ignore[dict-item]
    assert listener.waitForNewFrame(milliseconds=1) == {"n": 4}


def test_the_real_driver_reads_the_replayed_frames() -> None:
    rig = SimRig(RigMechanics(0.0, 0.0, (0.0, 0.0)), view0_camera_pose((0.0, -2.0, 1.0), 0.0))
    params = default_camera_params()
    burst = FakeCamera(seed=3).capture_burst(3)
    source = ReplaySource(rig, params)
    source.add(to_sensor_layout(rig.camera_pose(), burst))
    camera = Freenect2Camera(module=ReplayModule(source))
    camera.open()
    try:
        got = camera.capture_burst(3)
        assert camera.camera_params() == params  # mirrored by the stand-in, un-mirrored back
    finally:
        camera.close()
    assert source.unknown_pose_frames == 0
    seqs = [f.sequence for f in got.frames]
    assert seqs == sorted(seqs) and len(set(seqs)) == 3
    for frame in got.frames:  # which of the three frames the stream was at is its clock's
        k = (frame.sequence - 1000) % 3
        np.testing.assert_array_equal(frame.depth_mm, burst.frames[k].depth_mm)
        np.testing.assert_array_equal(frame.ir, burst.frames[k].ir)
        diff = np.abs(frame.color_bgr.astype(int) - burst.frames[k].color_bgr.astype(int))
        assert diff.mean() < 2.0  # through the stream's JPEG step


def test_overhead_is_the_time_between_captures_not_spent_moving_or_settling() -> None:
    timeline = Timeline()
    timeline.capture_start = {"000": (10.0, 1.0), "180": (14.5, 1.6)}
    timeline.end = (18.6, 2.0)
    # the turn to 180 deg starts 0.4 s into view 000 and lasts 3.5 s; the return 3.6 s
    moves = [(9.0, 9.01), (10.4, 13.9), (14.9, 18.5)]
    wall, cpu = view_overheads(timeline, moves, settle_s=0.3)
    assert [round(w, 6) for w in wall] == [0.7, 0.5]
    assert [round(c, 6) for c in cpu] == [0.6, 0.4]
    assert math.isclose(sum(wall), (18.6 - 10.0) - 3.5 - 3.6 - 0.3)
