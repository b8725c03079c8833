"""Opt-in tests on a real Kinect V2 (pytest --kinect): libfreenect2 and pylibfreenect2
installed, one Kinect on a USB 3 port, looking at something 0.5-4.5 m away.

One camera is opened for the whole module: a device already open cannot be opened again.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest

from drivers.kinect.freenect2_camera import Freenect2Camera, Freenect2Settings, list_kinects

pytestmark = pytest.mark.kinect


@pytest.fixture(scope="module")
def kinect() -> Iterator[Freenect2Camera]:
    camera = Freenect2Camera(Freenect2Settings(frame_timeout_s=3.0))
    camera.open()
    yield camera
    camera.close()


def test_the_kinect_is_listed() -> None:
    assert list_kinects(), "no Kinect V2 enumerated: see docs/hardware.md"


def test_identity(kinect: Freenect2Camera) -> None:
    identity = kinect.identity
    assert identity is not None and identity.kind == "kinect-v2"
    assert identity.serial and identity.firmware
    assert identity.extra["pipeline"] in ("cuda", "cl", "gl", "cpu")


def test_five_frame_burst(kinect: Freenect2Camera) -> None:
    burst = kinect.capture_burst(5)
    assert len(burst) == 5
    for frame in burst.frames:
        assert frame.color_bgr.shape == (1080, 1920, 3) and frame.color_bgr.dtype == np.uint8
        assert frame.depth_mm.shape == (424, 512) and frame.depth_mm.dtype == np.float32
        assert frame.ir.shape == (424, 512) and frame.ir.dtype == np.float32
        assert float((frame.depth_mm > 0).mean()) > 0.0, "no valid depth at all"
        assert float(frame.depth_mm.max()) <= 4500.0
    seqs = [f.sequence for f in burst.frames]
    # A gap here usually means a slow pipeline (cpu) or colour at 15 Hz in low light.
    assert np.diff(seqs).tolist() == [1, 1, 1, 1], f"sequence gaps: {seqs}"
    assert all(np.diff([f.timestamp for f in burst.frames]) > 0)


def test_params_plausible(kinect: Freenect2Camera) -> None:
    params = kinect.camera_params()
    assert 340.0 < params.ir.fx < 390.0 and 340.0 < params.ir.fy < 390.0  # ~365
    assert 230.0 < params.ir.cx < 280.0 and 180.0 < params.ir.cy < 230.0
    assert 1030.0 < params.color.fx < 1130.0  # ~1081
    assert 900.0 < params.color.cx < 1020.0 and 500.0 < params.color.cy < 580.0
    assert params.color.shift_d != 0.0


def test_close_is_idempotent(kinect: Freenect2Camera) -> None:
    """Last: closes the module's camera (a second open of one Kinect would fail)."""
    kinect.close()
    kinect.close()
    assert kinect.identity is None
