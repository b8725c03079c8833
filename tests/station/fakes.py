"""Protocol-conforming stand-ins for the controller's devices (test code only)."""

from __future__ import annotations

import math

import numpy as np

from drivers.errors import PlatformError
from drivers.kinect.frames import Burst, Frame
from drivers.protocols import DeviceIdentity, FrameSink
from geometry.kinect_params import CameraParams, default_camera_params


class FakePlatform:
    def __init__(self, fail_at_deg: float | None = None, interrupt_at_deg: float | None = None,
                 report_offset_deg: float = 0.0) -> None:
        self.angle = 0.0
        self.moves: list[float] = []
        self.stopped = 0
        self.closed = 0
        self.connected = False
        self.fail_at_deg = fail_at_deg
        self.interrupt_at_deg = interrupt_at_deg
        self.report_offset_deg = report_offset_deg
        self._warnings: list[str] = []

    def connect(self) -> DeviceIdentity:
        self.connected = True
        return DeviceIdentity("grbl", "GRBL", "", "1.1h", address="fake")

    def home(self) -> None:
        self.angle = 0.0

    def move_to(self, angle_rad: float) -> None:
        deg = math.degrees(angle_rad)
        self.moves.append(deg)
        if self.fail_at_deg is not None and abs(deg - self.fail_at_deg) < 1e-6:
            raise PlatformError("ALARM:1 (hard limit)")
        if self.interrupt_at_deg is not None and abs(deg - self.interrupt_at_deg) < 1e-6:
            raise KeyboardInterrupt
        self.angle = angle_rad

    def position(self) -> float:
        return self.angle + math.radians(self.report_offset_deg)

    def stop(self) -> None:
        self.stopped += 1

    def close(self) -> None:
        self.closed += 1

    @property
    def warnings(self) -> list[str]:
        return self._warnings


class FakeCamera:
    """Frames of a smooth synthetic scene; `blank_bursts` first bursts are blank."""

    def __init__(self, blank_bursts: int = 0, seed: int = 0) -> None:
        self.rng = np.random.default_rng(seed)
        self.blank_bursts = blank_bursts
        self.bursts = 0
        self.sequence = 100
        self.opened = 0
        self.closed = 0

    def open(self) -> DeviceIdentity:
        self.opened += 1
        return DeviceIdentity("kinect-v2", "fake", "FAKE01", "0", simulated=True)

    def camera_params(self) -> CameraParams:
        return default_camera_params()

    def capture_burst(self, n_frames: int, on_frame: FrameSink | None = None) -> Burst:
        blank = self.bursts < self.blank_bursts
        self.bursts += 1
        frames = []
        _, xx = np.mgrid[0:424, 0:512]
        for _ in range(n_frames):
            depth = (2000.0 + 300.0 * np.sin(xx / 40.0) + self.rng.normal(0, 1.5, xx.shape))
            depth[:, :60] = 0.0
            color = np.full((1080, 1920, 3), 90, np.uint8)
            if not blank:
                color[:] = (np.arange(1920) // 8 % 200)[None, :, None].astype(np.uint8)
            self.sequence += 1
            frames.append(Frame(color, depth.astype(np.float32),
                                np.full((424, 512), 900.0, np.float32),
                                self.sequence * 267, self.sequence))
            if on_frame is not None:
                on_frame(len(frames) - 1, frames[-1])
        return Burst(tuple(frames))

    def close(self) -> None:
        self.closed += 1
