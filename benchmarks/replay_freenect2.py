"""A pylibfreenect2 stand-in that streams pre-rendered frames with a Kinect V2's timing, so
that benchmarks/scan_cycle.py runs the real driver (drivers/kinect/freenect2_camera.py)
and counts what a real station waits for, not the simulator's ray casting.

What is modelled, and from where:
- The sensor streams from `start()` at 30 Hz on its own clock (a frame every 33.3 ms,
  Frame.timestamp in 0.125 ms ticks, Frame.sequence + 1 a frame: ../shared/notes/
  kinect-v2.md), whether anybody waits or not.
- SyncMultiFrameListener as libfreenect2 implements it (src/frame_listener_impl.cpp): a
  new frame set replaces the pending one, `waitForNewFrame` returns a pending set at once
  or waits for the next, and frames that arrive before `release` are dropped.
- The colour stream reaches the host JPEG-compressed and libfreenect2 decodes it on the
  CPU (TurboJPEG, unless VAAPI or Tegra): each colour frame is decoded here too, in the
  streaming thread, so that CPU is taken from the station as on a real laptop.
- Depth decoding is a GPU pipeline's (OpenCL here; the CPU pipeline cannot keep 30 Hz):
  its CPU cost is not modelled.
- Images and camera parameters are mirrored left-right, as the sensor delivers them.

The frames themselves are rendered before the scan by the simulated Kinect at each view's
true pose (`prerender`); the stream serves the set of the pose the rig stands at, and
counts the frames it served at a pose it has no set for (`unknown_pose_frames`, which the
benchmark requires to be 0 for the views' frames).
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass
from enum import IntEnum
from types import SimpleNamespace
from typing import Any

import cv2
import numpy as np

from drivers.kinect.frames import TIMESTAMP_TICK_S, Burst
from drivers.kinect.freenect2_camera import true_view_params
from drivers.sim.rig import SimRig
from geometry.kinect_params import POLY_TERMS, CameraParams

FRAME_RATE_HZ = 30.0
SERIAL = b"REPLAY0000001"
JPEG_QUALITY = 95  # the Kinect's own colour compression is not documented; a stand-in


class FrameType(IntEnum):
    Color = 1
    Ir = 2
    Depth = 4


@dataclass(frozen=True)
class PoseFrames:
    """One pose's frames in the sensor's layout: colour as JPEG bytes (as on the USB
    link), depth and IR mirrored float32."""

    pose: np.ndarray  # the rig's camera pose they were rendered at
    color_jpeg: tuple[bytes, ...]
    depth_mm: tuple[np.ndarray, ...]
    ir: tuple[np.ndarray, ...]


def to_sensor_layout(pose: np.ndarray, burst: Burst) -> PoseFrames:
    """Frames the simulator normalised, back in the sensor's mirrored layout (normalising
    them again gives the same images, colour up to the JPEG step)."""
    jpegs, depths, irs = [], [], []
    for f in burst.frames:
        ok, buf = cv2.imencode(".jpg", np.ascontiguousarray(f.color_bgr[:, ::-1]),
                               [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])
        if not ok:
            raise RuntimeError("cannot JPEG-encode a replay frame")
        jpegs.append(buf.tobytes())
        depths.append(np.ascontiguousarray(f.depth_mm[:, ::-1]))
        irs.append(np.ascontiguousarray(f.ir[:, ::-1]))
    return PoseFrames(np.array(pose, dtype=float), tuple(jpegs), tuple(depths), tuple(irs))


class _Frame:
    def __init__(self, data: np.ndarray, timestamp: int, sequence: int) -> None:
        self._data, self.timestamp, self.sequence = data, timestamp, sequence

    def asarray(self, *_: Any) -> np.ndarray:
        return self._data


class SyncMultiFrameListener:
    """libfreenect2's listener: one pending frame set, dropped frames until release."""

    def __init__(self, frame_types: int) -> None:
        self.frame_types = frame_types
        self._cond = threading.Condition()
        self._pending: dict[str, _Frame] | None = None
        self._released = True
        self.dropped = 0  # arrived while a frame set was held (not yet released)
        self.replaced = 0  # pending, never taken: the consumer fell behind 30 Hz

    def on_new_frames(self, frames: dict[str, _Frame]) -> None:
        with self._cond:
            if not self._released:
                self.dropped += 1
                return
            self.replaced += self._pending is not None
            self._pending = frames
            self._cond.notify()

    def waitForNewFrame(self, milliseconds: int = -1) -> dict[str, _Frame] | None:
        with self._cond:
            timeout = None if milliseconds < 0 else milliseconds / 1000.0
            if not self._cond.wait_for(lambda: self._pending is not None, timeout):
                return None
            frames, self._pending = self._pending, None
            self._released = False
            return frames

    def release(self, frames: dict[str, _Frame]) -> None:
        with self._cond:
            self._released = True


class _Device:
    def __init__(self, source: ReplaySource) -> None:
        self.source = source
        self._listener: SyncMultiFrameListener | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def setColorFrameListener(self, listener: SyncMultiFrameListener) -> None:
        self._listener = listener

    def setIrAndDepthFrameListener(self, listener: SyncMultiFrameListener) -> None:
        self._listener = listener

    def start(self) -> None:
        self._stop.clear()
        self._thread = threading.Thread(target=self._stream, name="replay-kinect", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(2.0)

    def close(self) -> None:
        self.stop()

    def getIrCameraParams(self) -> SimpleNamespace:
        return SimpleNamespace(**vars(self.source.mirrored_params.ir))

    def getColorCameraParams(self) -> SimpleNamespace:
        c = self.source.mirrored_params.color
        named = {f"mx_{t}": v for t, v in zip(POLY_TERMS, c.mx, strict=True)}
        named |= {f"my_{t}": v for t, v in zip(POLY_TERMS, c.my, strict=True)}
        return SimpleNamespace(fx=c.fx, fy=c.fy, cx=c.cx, cy=c.cy, shift_d=c.shift_d,
                               shift_m=c.shift_m, **named)

    def getFirmwareVersion(self) -> bytes:
        return b"replay-1"

    def _stream(self) -> None:
        period = 1.0 / FRAME_RATE_HZ
        ticks = period / TIMESTAMP_TICK_S
        t0 = time.monotonic()
        cpu0 = time.thread_time()
        k = 0
        while not self._stop.is_set():
            self.source.stream_cpu_s = time.thread_time() - cpu0
            due = t0 + k * period
            ahead = due - time.monotonic()
            if ahead > 0:
                self._stop.wait(ahead)
                continue
            if ahead < -period:  # this thread fell behind (a loaded machine): the
                skipped = int(-ahead / period)  # sensor would not have; counted
                self.source.late_frames += skipped
                k += skipped
                continue
            frames = self.source.frame_set(k, round(k * ticks))
            if self._listener is not None:
                self._listener.on_new_frames(frames)
            k += 1


class ReplaySource:
    """The module's state: the rig whose pose picks the frames, and the frames by pose."""

    def __init__(self, rig: SimRig, true_params: CameraParams) -> None:
        self.rig = rig
        self.mirrored_params = true_view_params(true_params)  # its own inverse
        self.poses: list[PoseFrames] = []
        self.unknown_pose_frames = 0
        self.late_frames = 0  # frames the replay could not produce on time (CPU load)
        self.stream_cpu_s = 0.0  # CPU of the streaming thread (colour decoding)
        self._color = np.zeros((1080, 1920, 4), np.uint8)

    def add(self, frames: PoseFrames) -> None:
        self.poses.append(frames)

    def frame_set(self, k: int, timestamp: int) -> dict[str, _Frame]:
        pose = self.rig.camera_pose()
        best = min(self.poses, key=lambda p: float(np.abs(p.pose - pose).max()))
        if not self.rig.moving and float(np.abs(best.pose - pose).max()) > 1e-9:
            self.unknown_pose_frames += 1
        i = k % len(best.color_jpeg)
        bgr = cv2.imdecode(np.frombuffer(best.color_jpeg[i], np.uint8), cv2.IMREAD_COLOR)
        color = cv2.cvtColor(bgr, cv2.COLOR_BGR2BGRA)  # libfreenect2's BGRX
        seq = 1000 + k
        return {"color": _Frame(color, timestamp, seq),
                "depth": _Frame(best.depth_mm[i], timestamp, seq),
                "ir": _Frame(best.ir[i], timestamp, seq)}


class ReplayModule:
    """What Freenect2Camera uses of pylibfreenect2."""

    FrameType = FrameType
    SyncMultiFrameListener = SyncMultiFrameListener

    def __init__(self, source: ReplaySource) -> None:
        self.source = source

    def Freenect2(self) -> SimpleNamespace:
        return SimpleNamespace(
            enumerateDevices=lambda: 1,
            getDeviceSerialNumber=lambda i: SERIAL,
            openDevice=lambda serial, pipeline=None: _Device(self.source),
        )

    @staticmethod
    def OpenCLPacketPipeline() -> object:
        return object()
