"""`normalise_raw` against its definition: un-mirror, drop the X byte, 0 for no data."""

from __future__ import annotations

import numpy as np

from drivers.kinect.frames import DEPTH_MAX_MM, DEPTH_MIN_MM, RawFrame, normalise_raw
from geometry.kinect_params import COLOR_HEIGHT, COLOR_WIDTH, IR_HEIGHT, IR_WIDTH


def _raw(seed: int) -> RawFrame:
    rng = np.random.default_rng(seed)
    depth = rng.uniform(0.0, 5000.0, (IR_HEIGHT, IR_WIDTH)).astype(np.float32)
    depth[rng.random(depth.shape) < 0.05] = np.nan
    return RawFrame(
        color_bgrx=rng.integers(0, 256, (COLOR_HEIGHT, COLOR_WIDTH, 4), dtype=np.uint8),
        depth_mm=depth,
        ir=rng.uniform(-10.0, 70000.0, (IR_HEIGHT, IR_WIDTH)).astype(np.float32),
        timestamp=12345, sequence=7)


def test_colour_is_the_unmirrored_bgr_bytes() -> None:
    raw = _raw(1)
    frame = normalise_raw(raw)
    expected = raw.color_bgrx[:, ::-1, :3]
    assert frame.color_bgr.shape == (COLOR_HEIGHT, COLOR_WIDTH, 3)
    assert frame.color_bgr.dtype == np.uint8 and frame.color_bgr.flags.c_contiguous
    assert np.array_equal(frame.color_bgr, expected)
    # the pixel at the raw image's right edge is the true view's left edge
    assert np.array_equal(frame.color_bgr[5, 0], raw.color_bgrx[5, COLOR_WIDTH - 1, :3])


def test_colour_from_a_non_contiguous_buffer() -> None:
    raw = _raw(2)
    wide = np.zeros((COLOR_HEIGHT, COLOR_WIDTH * 2, 4), dtype=np.uint8)
    wide[:, ::2] = raw.color_bgrx
    strided = RawFrame(wide[:, ::2], raw.depth_mm, raw.ir, raw.timestamp, raw.sequence)
    assert np.array_equal(normalise_raw(strided).color_bgr, raw.color_bgrx[:, ::-1, :3])


def test_depth_and_ir_are_unmirrored_with_no_data_as_zero() -> None:
    raw = _raw(3)
    frame = normalise_raw(raw)
    d = raw.depth_mm[:, ::-1]
    valid = np.isfinite(d) & (d >= DEPTH_MIN_MM) & (d <= DEPTH_MAX_MM)
    assert np.array_equal(frame.depth_mm, np.where(valid, d, 0.0).astype(np.float32))
    assert np.array_equal(frame.ir, np.clip(raw.ir[:, ::-1], 0.0, 65535.0))
    assert frame.timestamp == 12345 and frame.sequence == 7
