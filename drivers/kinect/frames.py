"""Frames as a Kinect V2 delivers them, and the one normalisation both the real adapter
and the simulator go through.

Raw (libfreenect2 conventions): colour (1080, 1920, 4) uint8 BGRX, depth (424, 512)
float32 millimetres where 0 / negative / NaN / inf mean no data, IR (424, 512) float32
0-65535, every image mirrored left-right, timestamps in 0.125 ms ticks.

Normalised: columns flipped to the true view, colour (1080, 1920, 3) uint8 BGR, depth
float32 mm with exactly 0 for no data (and 0 outside the sensor's range), IR float32.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from geometry.kinect_params import COLOR_HEIGHT, COLOR_WIDTH, IR_HEIGHT, IR_WIDTH

TIMESTAMP_TICK_S = 0.000125  # libfreenect2 Frame.timestamp unit
DEPTH_MIN_MM = 500.0
DEPTH_MAX_MM = 4500.0


@dataclass(frozen=True)
class RawFrame:
    """One synchronized frame set exactly as the sensor library hands it over."""

    color_bgrx: np.ndarray
    depth_mm: np.ndarray
    ir: np.ndarray
    timestamp: int  # 0.125 ms ticks (depth frame's)
    sequence: int  # depth frame's sequence number


@dataclass(frozen=True)
class Frame:
    """One normalised frame set."""

    color_bgr: np.ndarray  # (1080, 1920, 3) uint8
    depth_mm: np.ndarray  # (424, 512) float32, 0 = no data
    ir: np.ndarray  # (424, 512) float32
    timestamp: int
    sequence: int


@dataclass(frozen=True)
class Burst:
    """Consecutive frames captured at one platform position."""

    frames: tuple[Frame, ...]

    def __len__(self) -> int:
        return len(self.frames)


class FrameFormatError(ValueError):
    """A raw frame does not have the Kinect V2 shape or dtype."""


def _check(name: str, a: np.ndarray, shape: tuple[int, ...], dtype: type) -> None:
    if a.shape != shape or a.dtype != np.dtype(dtype):
        raise FrameFormatError(
            f"{name} frame is {a.shape} {a.dtype}, expected {shape} {np.dtype(dtype)}"
        )


def normalise_raw(raw: RawFrame) -> Frame:
    """Un-mirror, drop the X byte of BGRX and make 'no data' exactly 0."""
    _check("colour", raw.color_bgrx, (COLOR_HEIGHT, COLOR_WIDTH, 4), np.uint8)
    _check("depth", raw.depth_mm, (IR_HEIGHT, IR_WIDTH), np.float32)
    _check("IR", raw.ir, (IR_HEIGHT, IR_WIDTH), np.float32)
    # OpenCV's SIMD kernels give the same bytes as numpy's strided copy
    # (`color_bgrx[:, ::-1, :3]`, tested) in 1.5 ms instead of 21 ms: a 10-frame burst's
    # 0.2 s, a third of a view's overhead.
    color = cv2.flip(cv2.cvtColor(np.ascontiguousarray(raw.color_bgrx), cv2.COLOR_BGRA2BGR), 1)
    depth = np.ascontiguousarray(raw.depth_mm[:, ::-1])
    valid = np.isfinite(depth) & (depth >= DEPTH_MIN_MM) & (depth <= DEPTH_MAX_MM)
    depth = np.where(valid, depth, np.float32(0.0)).astype(np.float32, copy=False)
    ir = np.ascontiguousarray(raw.ir[:, ::-1])
    ir = np.where(np.isfinite(ir), np.clip(ir, 0.0, 65535.0), 0.0).astype(np.float32)
    return Frame(
        color_bgr=color, depth_mm=depth, ir=ir, timestamp=int(raw.timestamp),
        sequence=int(raw.sequence),
    )
