"""Depth -> colour mapping and occlusion filter against per-pixel references of the
kinect-v2 formulas, and against an ideal colour pinhole with known geometry."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from geometry.kinect_color_map import ColorMapping, map_depth_to_color, sample_colors
from geometry.kinect_params import (
    COLOR_HEIGHT,
    COLOR_Q,
    COLOR_WIDTH,
    DEPTH_Q,
    IR_HEIGHT,
    IR_WIDTH,
    CameraParams,
    IrParams,
    color_params_for_pinhole,
)
from geometry.kinect_undistort import KinectImageError
from pipeline.depth_points import depth_to_points
from tests.geometry.kinect_test_params import SECOND_IR

FACTORY = CameraParams(ir=IrParams(), color=color_params_for_pinhole(IrParams()))
_IR2 = SECOND_IR
_PIN2 = color_params_for_pinhole(_IR2, fx=1063.0, cx=951.2, cy=521.8)
# Non-zero higher-order terms (a few pixels at the image edges), order of POLY_TERMS.
_MX_EXTRA = (6e-4, 2e-5, 1e-4, 3e-4, -2e-4, 1e-4, 5e-5, 1e-3, 3e-4, 1e-3)
_MY_EXTRA = (3e-5, 4e-4, 2e-4, 1e-4, 1e-4, -3e-4, 2e-4, 5e-4, -1e-3, -2e-3)
SECOND = CameraParams(
    ir=_IR2,
    color=replace(
        _PIN2,
        shift_d=860.0,
        shift_m=52.6,
        mx=tuple(a + b for a, b in zip(_PIN2.mx, _MX_EXTRA, strict=True)),
        my=tuple(a + b for a, b in zip(_PIN2.my, _MY_EXTRA, strict=True)),
    ),
)


def scene_depth(seed: int) -> np.ndarray:
    """Undistorted depth: tilted background, a near box, some holes."""
    rng = np.random.default_rng(seed)
    rows, cols = np.mgrid[0:IR_HEIGHT, 0:IR_WIDTH]
    depth = (1800.0 + 2.0 * cols - 1.5 * rows + rng.normal(0, 2, cols.shape)).astype(np.float32)
    depth[150:260, 220:290] = 750.0
    depth[rng.random(depth.shape) < 0.05] = 0.0
    return depth


def reference_mapping(depth: np.ndarray, params: CameraParams) -> ColorMapping:
    """libfreenect2 Registration::apply, one pixel at a time (column bounds checked)."""
    ir, co = params.ir, params.color
    col = np.full(depth.shape, -1, np.int32)
    row = np.full(depth.shape, -1, np.int32)
    in_image = np.zeros(depth.shape, bool)
    for y in range(IR_HEIGHT):
        my = (y - ir.cy) * DEPTH_Q
        for x in range(IR_WIDTH):
            z = float(depth[y, x])
            if not z > 0.0:
                continue
            mx = (x - ir.cx) * DEPTH_Q
            terms = (
                mx**3,
                my**3,
                mx * mx * my,
                my * my * mx,
                mx * mx,
                my * my,
                mx * my,
                mx,
                my,
                1.0,
            )
            wx = sum(c * t for c, t in zip(co.mx, terms, strict=True))
            wy = sum(c * t for c, t in zip(co.my, terms, strict=True))
            rx = wx / (co.fx * COLOR_Q) - co.shift_m / co.shift_d
            ry = wy / COLOR_Q + co.cy
            c = math.floor((rx + co.shift_m / z) * co.fx + co.cx + 0.5)
            r = math.floor(ry + 0.5)
            if 0 <= c < COLOR_WIDTH and 0 <= r < COLOR_HEIGHT:
                col[y, x], row[y, x], in_image[y, x] = c, r, True
    # Occlusion filter: bigdepth with one blank row above and below.
    big = [[math.inf] * COLOR_WIDTH for _ in range(COLOR_HEIGHT + 2)]
    ys, xs = np.nonzero(in_image)
    for y, x in zip(ys.tolist(), xs.tolist(), strict=True):
        z, c, r = float(depth[y, x]), int(col[y, x]), int(row[y, x])
        for rr in range(r, r + 3):
            line = big[rr]
            for cc in range(max(c - 2, 0), min(c + 3, COLOR_WIDTH)):
                if z < line[cc]:
                    line[cc] = z
    visible = np.zeros(depth.shape, bool)
    for y, x in zip(ys.tolist(), xs.tolist(), strict=True):
        z = float(depth[y, x])
        visible[y, x] = (z - big[int(row[y, x]) + 1][int(col[y, x])]) / z <= 0.01
    return ColorMapping(col=col, row=row, in_image=in_image, visible=visible)


@pytest.mark.parametrize("params", [FACTORY, SECOND], ids=["factory", "second"])
def test_mapping_matches_per_pixel_reference(params: CameraParams) -> None:
    depth = scene_depth(5)
    got = map_depth_to_color(depth, params)
    ref = reference_mapping(depth, params)
    assert np.mean(got.in_image == ref.in_image) > 0.999
    both = got.in_image & ref.in_image
    assert np.all(np.abs(got.col[both] - ref.col[both]) <= 1)
    assert np.all(np.abs(got.row[both] - ref.row[both]) <= 1)
    assert np.mean(got.col[both] == ref.col[both]) > 0.999
    assert np.mean(got.row[both] == ref.row[both]) > 0.999
    assert np.mean(got.visible == ref.visible) > 0.999
    assert np.all(got.col[~got.in_image] == -1) and np.all(got.row[~got.in_image] == -1)
    # The scene makes the filter act (the box hides some background) and not everywhere.
    assert 100 < np.sum(ref.in_image & ~ref.visible) < 0.2 * ref.in_image.sum()


def test_second_parameters_differ_from_a_pinhole() -> None:
    depth = scene_depth(6)
    a = map_depth_to_color(depth, SECOND)
    pin = CameraParams(ir=SECOND.ir, color=_PIN2)
    b = map_depth_to_color(depth, pin)
    both = a.in_image & b.in_image
    assert np.max(np.abs(a.col[both] - b.col[both])) >= 3
    assert np.max(np.abs(a.row[both] - b.row[both])) >= 3


@pytest.mark.parametrize("ir", [IrParams(), _IR2], ids=["factory", "second"])
def test_pinhole_projection_of_known_points(ir: IrParams) -> None:
    fx, cx, cy, baseline = 1070.0, 955.0, 530.0, 52.0
    params = CameraParams(ir=ir, color=color_params_for_pinhole(ir, fx=fx, cx=cx, cy=cy))
    rng = np.random.default_rng(8)
    depth = rng.uniform(500.0, 4500.0, (IR_HEIGHT, IR_WIDTH)).astype(np.float32)
    points, index = depth_to_points(depth, ir)
    mapping = map_depth_to_color(depth, params, filter_occlusion=False)
    x, y, z = (points * 1000.0).T
    col = fx * (x + baseline) / z + cx  # colour camera sits 52 mm along -x
    row = fx * y / z + cy
    inside = (col > 0.5) & (col < COLOR_WIDTH - 1.5) & (row > 0.5) & (row < COLOR_HEIGHT - 1.5)
    got_in = mapping.in_image.ravel()[index]
    assert np.all(got_in[inside])
    assert inside.sum() > 0.5 * len(index)
    assert np.max(np.abs(mapping.col.ravel()[index][inside] - col[inside])) <= 0.5 + 1e-6
    assert np.max(np.abs(mapping.row.ravel()[index][inside] - row[inside])) <= 0.5 + 1e-6


def test_occlusion_hides_background_behind_foreground() -> None:
    params = FACTORY
    depth = np.full((IR_HEIGHT, IR_WIDTH), 2000.0, np.float32)
    depth[150:260, 230:280] = 800.0
    mapping = map_depth_to_color(depth, params)
    unfiltered = map_depth_to_color(depth, params, filter_occlusion=False)
    fg = depth == 800.0
    fg_cols = mapping.col[fg]
    # Background pixels of the box's rows whose colour pixel falls well inside the
    # box's colour image are hidden behind it.
    band = np.zeros_like(fg)
    band[155:255] = True
    bg = band & ~fg
    hidden = bg & (mapping.col > fg_cols.min() + 3) & (mapping.col < fg_cols.max() - 3)
    assert hidden.sum() > 500
    assert not mapping.visible[hidden].any()
    assert unfiltered.visible[hidden].all()
    # The box itself and the background well away from it keep their colour.
    assert mapping.visible[fg].all()
    far = bg.copy()
    far[:, 150:380] = False
    assert mapping.visible[far & mapping.in_image].all()
    # Hidden background lies right of the box in the IR image (parallax of a colour
    # camera on the left).
    assert np.all(np.nonzero(hidden)[1] >= 280)


def test_sample_colors_reads_mapped_pixels_as_rgb() -> None:
    rows, cols = np.mgrid[0:COLOR_HEIGHT, 0:COLOR_WIDTH]
    bgr = np.stack([cols % 256, rows % 256, (cols // 256) * 16 + rows // 256], -1)
    bgr = bgr.astype(np.uint8)
    depth = scene_depth(9)
    mapping = map_depth_to_color(depth, SECOND)
    rgb, mask = sample_colors(bgr, mapping)
    np.testing.assert_array_equal(mask, mapping.visible)
    assert rgb.shape == (IR_HEIGHT, IR_WIDTH, 3) and rgb.dtype == np.uint8
    r, g, b = (rgb[mask, i].astype(int) for i in range(3))
    np.testing.assert_array_equal(b + 256 * (r // 16), mapping.col[mask])
    np.testing.assert_array_equal(g + 256 * (r % 16), mapping.row[mask])
    assert not rgb[~mask].any()


def test_empty_depth_maps_nothing() -> None:
    mapping = map_depth_to_color(np.zeros((IR_HEIGHT, IR_WIDTH), np.float32), FACTORY)
    assert not mapping.in_image.any() and not mapping.visible.any()


def test_bad_images_are_rejected() -> None:
    with pytest.raises(KinectImageError):
        map_depth_to_color(np.zeros((10, 10), np.float32), FACTORY)
    mapping = map_depth_to_color(scene_depth(1), FACTORY)
    with pytest.raises(KinectImageError, match="uint8 BGR"):
        sample_colors(np.zeros((COLOR_HEIGHT, COLOR_WIDTH, 4), np.uint8), mapping)
