"""The vectorised undistortion map against a per-pixel reference of the kinect-v2 formulas."""

from __future__ import annotations

import math

import numpy as np
import pytest

from geometry.kinect_params import IR_HEIGHT, IR_WIDTH, IrParams
from geometry.kinect_undistort import (
    KinectImageError,
    distort,
    undistort_depth,
    undistortion_map,
)
from tests.geometry.kinect_test_params import FACTORY_IR, SECOND_IR

FACTORY = FACTORY_IR
SECOND = SECOND_IR


def reference_map(ir: IrParams) -> np.ndarray:
    """libfreenect2's distort() and rounding, one pixel at a time."""
    out = np.empty((IR_HEIGHT, IR_WIDTH), dtype=np.int64)
    for y in range(IR_HEIGHT):
        for x in range(IR_WIDTH):
            dx = (x - ir.cx) / ir.fx
            dy = (y - ir.cy) / ir.fy
            r2 = dx * dx + dy * dy
            kr = 1 + ((ir.k3 * r2 + ir.k2) * r2 + ir.k1) * r2
            xd = ir.fx * (dx * kr + ir.p2 * (r2 + 2 * dx * dx) + 2 * ir.p1 * dx * dy) + ir.cx
            yd = ir.fy * (dy * kr + ir.p1 * (r2 + 2 * dy * dy) + 2 * ir.p2 * dx * dy) + ir.cy
            ix, iy = math.floor(xd + 0.5), math.floor(yd + 0.5)
            inside = 0 <= ix < IR_WIDTH and 0 <= iy < IR_HEIGHT
            out[y, x] = iy * IR_WIDTH + ix if inside else -1
    return out


@pytest.mark.parametrize("ir", [FACTORY, SECOND], ids=["factory", "second"])
def test_map_matches_per_pixel_reference(ir: IrParams) -> None:
    got = undistortion_map(ir)
    ref = reference_map(ir)
    assert got.shape == (IR_HEIGHT, IR_WIDTH)
    assert np.mean(got == ref) > 0.9999
    both = (got >= 0) & (ref >= 0)
    # Where they differ at all (float rounding at .5), they differ by one raw pixel.
    assert np.all(np.abs(got[both] % IR_WIDTH - ref[both] % IR_WIDTH) <= 1)
    assert np.all(np.abs(got[both] // IR_WIDTH - ref[both] // IR_WIDTH) <= 1)
    # The corners of a barrel-distorted K2 frame fall outside, the centre never does.
    assert got[IR_HEIGHT // 2, IR_WIDTH // 2] >= 0
    assert 0.7 < np.mean(got >= 0) < 1.0


def test_distortion_moves_pixels_by_plausible_amounts() -> None:
    rows, cols = np.mgrid[0:IR_HEIGHT, 0:IR_WIDTH]
    xd, yd = distort(cols, rows, SECOND)
    shift = np.hypot(xd - cols, yd - rows)
    assert shift[int(SECOND.cy), int(SECOND.cx)] < 0.1
    assert 5.0 < shift.max() < 40.0


def test_zero_distortion_is_identity() -> None:
    ir = IrParams(k1=0.0, k2=0.0, k3=0.0, p1=0.0, p2=0.0)
    expected = np.arange(IR_HEIGHT * IR_WIDTH).reshape(IR_HEIGHT, IR_WIDTH)
    np.testing.assert_array_equal(undistortion_map(ir), expected)


def test_map_is_cached_and_read_only() -> None:
    first = undistortion_map(SECOND)
    assert undistortion_map(IrParams(**vars(SECOND))) is first
    with pytest.raises(ValueError):
        first[0, 0] = 5


@pytest.mark.parametrize("ir", [FACTORY, SECOND], ids=["factory", "second"])
def test_undistort_depth_reads_the_mapped_raw_pixel(ir: IrParams) -> None:
    raw = (np.arange(IR_HEIGHT * IR_WIDTH, dtype=np.float32) + 1.0).reshape(IR_HEIGHT, IR_WIDTH)
    out = undistort_depth(raw, ir)
    index = undistortion_map(ir)
    assert out.dtype == np.float32
    np.testing.assert_array_equal(out, np.where(index >= 0, index + 1.0, 0.0))


def test_undistort_depth_gives_zero_for_no_data() -> None:
    rng = np.random.default_rng(3)
    raw = rng.uniform(600.0, 3000.0, (IR_HEIGHT, IR_WIDTH)).astype(np.float32)
    bad = rng.random(raw.shape) < 0.2
    raw[bad] = rng.choice(np.array([0.0, -5.0, np.nan, np.inf], dtype=np.float32), bad.sum())
    out = undistort_depth(raw, FACTORY)
    index = undistortion_map(FACTORY)
    assert np.all(np.isfinite(out)) and np.all(out >= 0.0)
    src_bad = np.where(index >= 0, bad.ravel()[np.maximum(index, 0)], True)
    np.testing.assert_array_equal(out == 0.0, src_bad)


def test_wrong_shape_is_rejected() -> None:
    with pytest.raises(KinectImageError, match="424, 512"):
        undistort_depth(np.zeros((512, 424), dtype=np.float32), FACTORY)


def test_raw_pixel_coordinates_invert_the_distortion_exactly() -> None:
    from geometry.kinect_undistort import raw_pixel_coordinates

    for ir in (IrParams(), IrParams(p1=0.002, p2=-0.0015, k1=0.11)):
        x, y = raw_pixel_coordinates(ir)
        xd, yd = distort(x, y, ir)
        rows, cols = np.mgrid[0:424, 0:512]
        assert np.abs(xd - cols).max() < 1e-6 and np.abs(yd - rows).max() < 1e-6
        assert not x.flags.writeable


def _whole_frame_newton(ir: IrParams) -> tuple[np.ndarray, np.ndarray]:
    """The inverse as one whole-frame Newton iteration (what the blocked one replaces)."""
    from geometry.kinect_undistort import MAX_NEWTON_STEPS, NEWTON_TOLERANCE_PX, _newton_step

    rows, cols = np.mgrid[0:424, 0:512].astype(np.float64)
    x, y = cols.copy(), rows.copy()
    for _ in range(MAX_NEWTON_STEPS):
        if _newton_step(x, y, cols, rows, ir) < NEWTON_TOLERANCE_PX:
            break
    return x, y


def test_blocked_newton_gives_the_whole_frame_bits() -> None:
    from geometry.kinect_undistort import raw_pixel_coordinates

    # The factory model, a strongly distorted one and one that needs every step.
    for ir in (IrParams(), IrParams(p1=0.002, p2=-0.0015, k1=0.11, cx=250.0),
               IrParams(k1=0.3, k2=-0.6, k3=0.4)):
        x, y = raw_pixel_coordinates(ir)
        wx, wy = _whole_frame_newton(ir)
        assert np.array_equal(x, wx, equal_nan=True) and np.array_equal(y, wy, equal_nan=True)
        assert x.shape == (424, 512)
