"""Collecting calibration views from any Camera: pattern found, spaced, moved."""

import numpy as np
import pytest

from calibration.errors import CalibrationError
from calibration.intrinsics import PatternSpec
from drivers.kinect.frames import Burst, Frame
from drivers.protocols import Camera, DeviceIdentity, FrameSink
from geometry.kinect_params import CameraParams
from station.live_capture import collect_views
from tests.calibration.synthetic_boards import IR_CAMERA, as_ir, render_views

SPEC = PatternSpec("chessboard", 9, 6, 0.03)


class ScriptedCamera:
    """Plays IR images in order (each `repeat` times), one frame a burst."""

    def __init__(self, irs: list[np.ndarray], repeat: int = 1) -> None:
        self.script = [ir for ir in irs for _ in range(repeat)]
        self.grabs = 0

    def open(self) -> DeviceIdentity:
        return DeviceIdentity("kinect-v2", "scripted", "S1", "0")

    def camera_params(self) -> CameraParams:
        raise NotImplementedError("collect_views does not need them")

    def capture_burst(self, n_frames: int, on_frame: FrameSink | None = None) -> Burst:
        assert n_frames == 1
        ir = self.script[self.grabs % len(self.script)]
        self.grabs += 1
        frame = Frame(np.zeros((1080, 1920, 3), np.uint8), np.zeros((424, 512), np.float32),
                      ir, self.grabs, self.grabs)
        return Burst((frame,))

    def close(self) -> None:
        pass


@pytest.fixture(scope="module")
def boards() -> list[np.ndarray]:
    return [as_ir(g, i) for i, g in enumerate(render_views(SPEC, IR_CAMERA, 4, seed=21))]


def test_keeps_distinct_views_and_skips_blank_and_repeated_frames(
    boards: list[np.ndarray],
) -> None:
    blank = np.full((424, 512), 4000.0, np.float32)
    camera = ScriptedCamera([blank, boards[0], boards[1], blank, boards[2], boards[3]],
                            repeat=3)
    assert isinstance(camera, Camera)
    seen: list[tuple[int, int, bool]] = []
    views = collect_views(camera, 4, "ir", SPEC, min_interval_s=0.0,
                          progress=lambda k, g, f: seen.append((k, g, f)))
    assert len(views) == 4
    for view, board in zip(views, boards, strict=True):
        np.testing.assert_array_equal(view, board)  # each pose once, repeats skipped
    assert seen[-1][0] == 4 and seen[-1][1] == camera.grabs
    assert sum(1 for _, _, found in seen if not found) == 6  # the blank frames


def test_interval_between_kept_views_is_respected(boards: list[np.ndarray]) -> None:
    t = [0.0]

    def clock() -> float:
        t[0] += 0.25  # every call advances a quarter second
        return t[0]

    views = collect_views(ScriptedCamera(boards), 2, "ir", SPEC, min_interval_s=10.0,
                          max_frames=8, clock=clock)
    assert len(views) == 1  # the second view never came late enough


def test_gives_up_after_max_frames_with_what_it_has(boards: list[np.ndarray]) -> None:
    camera = ScriptedCamera([boards[0]])
    views = collect_views(camera, 5, "ir", SPEC, min_interval_s=0.0, max_frames=7)
    assert len(views) == 1 and camera.grabs == 7


def test_bad_arguments_are_refused(boards: list[np.ndarray]) -> None:
    with pytest.raises(CalibrationError, match="'ir' or 'color'"):
        collect_views(ScriptedCamera(boards), 2, "depth", SPEC)
    with pytest.raises(CalibrationError, match="at least 1"):
        collect_views(ScriptedCamera(boards), 0, "ir", SPEC)
