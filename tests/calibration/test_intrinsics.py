"""Intrinsics from synthetic views of patterns rendered through known cameras."""

import json

import numpy as np
import pytest

from calibration.errors import CalibrationError
from calibration.intrinsics import (
    IntrinsicsResult,
    PatternSpec,
    calibrate,
    find_pattern,
    intrinsics_from_payload,
    intrinsics_payload,
    ir_to_u8,
    object_points,
)
from tests.calibration.synthetic_boards import (
    COLOR_CAMERA,
    IR_CAMERA,
    SyntheticCamera,
    as_ir,
    render_views,
)

CHESS = PatternSpec("chessboard", 9, 6, 0.03)
CIRCLES = PatternSpec("circles", 7, 6, 0.03)
ACIRCLES = PatternSpec("acircles", 4, 11, 0.02)


def _check_recovered(result: IntrinsicsResult, camera: SyntheticCamera, n_views: int) -> None:
    k = camera.camera_matrix
    assert result.n_views == n_views
    assert result.image_size == (camera.width, camera.height)
    assert result.fx == pytest.approx(k[0, 0], rel=0.01)
    assert result.fy == pytest.approx(k[1, 1], rel=0.01)
    assert result.cx == pytest.approx(k[0, 2], abs=3.0)
    assert result.cy == pytest.approx(k[1, 2], abs=3.0)
    assert result.dist_coeffs.shape == (5,)
    assert result.dist_coeffs[0] == pytest.approx(camera.dist_coeffs[0], abs=0.02)
    assert result.rms_px < 0.5
    assert len(result.per_view_rms_px) == n_views and max(result.per_view_rms_px) < 0.5


@pytest.fixture(scope="module")
def color_chess() -> list[np.ndarray]:
    return render_views(CHESS, COLOR_CAMERA, 12, seed=1)


@pytest.fixture(scope="module")
def ir_chess() -> list[np.ndarray]:
    return [as_ir(g, seed=i) for i, g in enumerate(render_views(CHESS, IR_CAMERA, 12, seed=2))]


def test_colour_chessboard_recovers_the_camera(color_chess: list[np.ndarray]) -> None:
    _check_recovered(calibrate(color_chess, CHESS), COLOR_CAMERA, 12)


def test_colour_bgr_views_give_the_same_result(color_chess: list[np.ndarray]) -> None:
    bgr = [np.repeat(g[:, :, None], 3, axis=2) for g in color_chess[:6]]
    a, b = calibrate(bgr, CHESS), calibrate(color_chess[:6], CHESS)
    np.testing.assert_allclose(a.camera_matrix, b.camera_matrix, rtol=1e-6)


def test_ir_float_frames_recover_the_camera(ir_chess: list[np.ndarray]) -> None:
    assert ir_chess[0].dtype == np.float32 and ir_chess[0].shape == (424, 512)
    _check_recovered(calibrate(ir_chess, CHESS), IR_CAMERA, 12)


def test_symmetric_circle_grid_recovers_the_camera() -> None:
    views = render_views(CIRCLES, COLOR_CAMERA, 12, seed=3)
    _check_recovered(calibrate(views, CIRCLES), COLOR_CAMERA, 12)


def test_asymmetric_circle_grid_recovers_the_ir_camera() -> None:
    views = [as_ir(g, seed=i) for i, g in enumerate(render_views(ACIRCLES, IR_CAMERA, 12, 4))]
    _check_recovered(calibrate(views, ACIRCLES), IR_CAMERA, 12)


def test_too_few_views_name_how_many_were_found(ir_chess: list[np.ndarray]) -> None:
    blank = np.full((424, 512), 3000.0, np.float32)
    with pytest.raises(CalibrationError, match="found in 3 of 6 images; at least 5"):
        calibrate([*ir_chess[:3], blank, blank, blank], CHESS)
    with pytest.raises(CalibrationError, match="found in 0 of 4"):
        calibrate(ir_chess[:4], PatternSpec("chessboard", 7, 5, 0.03))  # wrong counts
    with pytest.raises(CalibrationError, match="no images"):
        calibrate([], CHESS)


def test_views_of_different_sizes_are_refused(
    ir_chess: list[np.ndarray], color_chess: list[np.ndarray]
) -> None:
    with pytest.raises(CalibrationError, match="differ in size"):
        calibrate([*ir_chess[:5], color_chess[0]], CHESS)


def test_find_pattern_shape_and_absence(ir_chess: list[np.ndarray]) -> None:
    corners = find_pattern(ir_chess[0], CHESS)
    assert corners is not None and corners.shape == (54, 1, 2) and corners.dtype == np.float32
    assert find_pattern(np.zeros((424, 512), np.uint8), CHESS) is None
    assert find_pattern(np.zeros((424, 512), np.uint8), CIRCLES) is None


def test_ir_stretch_ignores_hot_pixels() -> None:
    rng = np.random.default_rng(0)
    ir = np.where(rng.random((424, 512)) < 0.5, 2000.0, 9000.0).astype(np.float32)
    ir[:3, :3] = 65535.0  # specular hot spot
    ir[5, 5] = np.nan
    grey = ir_to_u8(ir)
    assert grey.dtype == np.uint8 and grey.shape == ir.shape
    assert grey[ir == 2000.0].max() == 0 and grey[ir == 9000.0].min() == 255
    assert not ir_to_u8(np.full((4, 4), 500.0, np.float32)).any()


def test_object_points_follow_opencv_layouts() -> None:
    chess = object_points(PatternSpec("chessboard", 3, 2, 0.1))
    np.testing.assert_allclose(chess[:4], [[0, 0, 0], [0.1, 0, 0], [0.2, 0, 0], [0, 0.1, 0]],
                               atol=1e-7)
    asym = object_points(PatternSpec("acircles", 2, 3, 0.1))
    np.testing.assert_allclose(asym[:, :2], [[0, 0], [0.2, 0], [0.1, 0.1], [0.3, 0.1],
                                             [0, 0.2], [0.2, 0.2]], atol=1e-7)


@pytest.mark.parametrize(("kind", "cols", "rows", "spacing", "message"), [
    ("hexagons", 9, 6, 0.03, "not one of"),
    ("chessboard", 1, 6, 0.03, "at least 2"),
    ("circles", 4, 4, 30.0, "give metres"),
])
def test_bad_pattern_is_refused(
    kind: str, cols: int, rows: int, spacing: float, message: str
) -> None:
    with pytest.raises(CalibrationError, match=message):
        PatternSpec(kind, cols, rows, spacing)


def test_payload_is_json_and_reads_back(ir_chess: list[np.ndarray]) -> None:
    result = calibrate(ir_chess[:6], CHESS)
    payload = json.loads(json.dumps(intrinsics_payload(result)))
    assert payload["image_size"] == [512, 424]
    assert payload["distortion_model"] == "k1,k2,p1,p2,k3"
    assert payload["rms_reprojection_px"] == pytest.approx(result.rms_px)
    assert payload["pattern"] == {"kind": "chessboard", "columns": 9, "rows": 6,
                                  "spacing_m": 0.03}
    k, d, size = intrinsics_from_payload(payload)
    np.testing.assert_allclose(k, result.camera_matrix)
    np.testing.assert_allclose(d, result.dist_coeffs)
    assert size == (512, 424)
    with pytest.raises(CalibrationError, match="incomplete"):
        intrinsics_from_payload({"fx": 1.0})
