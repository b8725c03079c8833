"""Camera intrinsics from views of a planar pattern (OpenCV pinhole + Brown distortion).

Pure computation on arrays: detection, calibration, and the payload the store keeps.
Images are the true (un-mirrored) view, as drivers.kinect.frames.Frame delivers them.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any

import cv2
import numpy as np

from calibration.errors import CalibrationError
from config_field import opt

PATTERN_KINDS = ("chessboard", "circles", "acircles")
DISTORTION_MODEL = "k1,k2,p1,p2,k3"  # OpenCV order; iai_kinect2 "rational" adds k4,k5,k6
MIN_VIEWS = 5


@dataclass(frozen=True)
class PatternSpec:
    """A planar calibration target.

    chessboard: columns x rows inner corners, spacing = square side.
    circles: symmetric grid of columns x rows circles, spacing = centre distance.
    acircles: OpenCV asymmetric grid, columns circles a row, rows rows; centres at
    ((2j + i % 2) * spacing, i * spacing): rows are `spacing` apart, circles in a row 2x.
    """

    kind: str = opt("chessboard", "pattern type", choices=list(PATTERN_KINDS))
    columns: int = opt(9, "inner corners (chessboard) or circles along a row", min=2)
    rows: int = opt(6, "inner corners (chessboard) or circles along a column", min=2)
    spacing_m: float = opt(0.025, "square side or circle spacing, metres", min=0.001, max=1.0)

    def __post_init__(self) -> None:
        if self.kind not in PATTERN_KINDS:
            raise CalibrationError(
                f"pattern {self.kind!r} is not one of {', '.join(PATTERN_KINDS)}"
            )
        if self.columns < 2 or self.rows < 2:
            raise CalibrationError(
                f"a {self.kind} pattern needs at least 2 columns and 2 rows "
                f"(got {self.columns} x {self.rows})"
            )
        if not 0.001 <= self.spacing_m <= 1.0:
            raise CalibrationError(
                f"pattern spacing {self.spacing_m} m is outside 0.001-1 m (give metres)"
            )

    @property
    def size(self) -> tuple[int, int]:
        return (self.columns, self.rows)

    def describe(self) -> str:
        unit = "inner corners" if self.kind == "chessboard" else "circles"
        return (f"{self.kind} {self.columns}x{self.rows} {unit}, "
                f"{self.spacing_m * 1000:.1f} mm spacing")


@dataclass(frozen=True)
class IntrinsicsResult:
    camera_matrix: np.ndarray  # 3x3
    dist_coeffs: np.ndarray  # (5,) k1, k2, p1, p2, k3
    rms_px: float  # RMS reprojection error over all points
    per_view_rms_px: tuple[float, ...]  # one per used view
    image_size: tuple[int, int]  # (width, height)
    n_views: int  # views in which the pattern was found and used
    n_images: int  # images offered
    used_indices: tuple[int, ...]  # which of the offered images were used
    std_fx_fy_cx_cy: tuple[float, float, float, float]  # estimated standard deviations
    pattern: PatternSpec

    @property
    def fx(self) -> float:
        return float(self.camera_matrix[0, 0])

    @property
    def fy(self) -> float:
        return float(self.camera_matrix[1, 1])

    @property
    def cx(self) -> float:
        return float(self.camera_matrix[0, 2])

    @property
    def cy(self) -> float:
        return float(self.camera_matrix[1, 2])


def object_points(spec: PatternSpec) -> np.ndarray:
    """(N, 3) float32 pattern points in the pattern plane (z = 0), metres, in the order
    OpenCV's detectors return them (row by row)."""
    j, i = np.meshgrid(np.arange(spec.columns), np.arange(spec.rows))
    x = (2 * j + i % 2) * spec.spacing_m if spec.kind == "acircles" else j * spec.spacing_m
    y = i * spec.spacing_m
    pts = np.stack([x.ravel(), y.ravel(), np.zeros(x.size)], axis=1)
    return pts.astype(np.float32)


def ir_to_u8(ir: np.ndarray) -> np.ndarray:
    """Kinect IR (float32 0-65535, a few very bright specular pixels) to 8-bit grey.

    A linear stretch between the 0.5th and 99.5th percentiles of the finite pixels:
    robust to hot spots and dead pixels that would squash a min-max stretch.
    """
    a = np.asarray(ir, dtype=np.float32)
    finite = a[np.isfinite(a)]
    if finite.size == 0:
        return np.zeros(a.shape, np.uint8)
    lo, hi = np.percentile(finite, [0.5, 99.5])
    if hi - lo < 1e-6:
        return np.zeros(a.shape, np.uint8)
    out = (np.nan_to_num(a, nan=float(lo)) - lo) * (255.0 / (hi - lo))
    return np.clip(out, 0.0, 255.0).astype(np.uint8)


def to_grey_u8(image: np.ndarray) -> np.ndarray:
    """Any supported image to 8-bit grey: BGR/BGRA uint8 colour, uint8 grey as is,
    16-bit or float grey (IR) through `ir_to_u8`."""
    a = np.asarray(image)
    if a.ndim == 3 and a.shape[2] in (3, 4):
        if a.dtype != np.uint8:
            a = cv2.cvtColor(a[:, :, :3].astype(np.float32), cv2.COLOR_BGR2GRAY)
            return ir_to_u8(a)
        return cv2.cvtColor(a, cv2.COLOR_BGRA2GRAY if a.shape[2] == 4 else cv2.COLOR_BGR2GRAY)
    if a.ndim == 3 and a.shape[2] == 1:
        a = a[:, :, 0]
    if a.ndim != 2:
        raise CalibrationError(f"an image of shape {a.shape} is neither grey nor BGR colour")
    if a.dtype == np.uint8:
        return a
    return ir_to_u8(a)


def find_pattern(image: np.ndarray, spec: PatternSpec) -> np.ndarray | None:
    """(N, 1, 2) float32 image points of the pattern, sub-pixel, or None when not found."""
    grey = to_grey_u8(image)
    if spec.kind == "chessboard":
        flags = (cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
                 | cv2.CALIB_CB_FAST_CHECK)
        found, corners = cv2.findChessboardCorners(grey, spec.size, None, flags)
        if not found or corners is None:
            return None
        half = _subpix_half_window(corners, spec)
        criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 40, 0.001)
        corners = cv2.cornerSubPix(grey, corners, (half, half), (-1, -1), criteria)
        return corners.astype(np.float32).reshape(-1, 1, 2)
    grid = (cv2.CALIB_CB_SYMMETRIC_GRID if spec.kind == "circles"
            else cv2.CALIB_CB_ASYMMETRIC_GRID)
    detector = _blob_detector(grey.shape)
    found, centres = cv2.findCirclesGrid(grey, spec.size, None, grid, detector)
    if not found or centres is None:
        # The default grid search fails under strong perspective; clustering copes.
        found, centres = cv2.findCirclesGrid(
            grey, spec.size, None, grid | cv2.CALIB_CB_CLUSTERING, detector
        )
    if not found or centres is None:
        return None
    return centres.astype(np.float32).reshape(-1, 1, 2)


def calibrate(
    images: Sequence[np.ndarray], spec: PatternSpec, min_views: int = MIN_VIEWS
) -> IntrinsicsResult:
    """Detect the pattern in every image and estimate fx, fy, cx, cy, k1, k2, p1, p2, k3."""
    if not images:
        raise CalibrationError("no images to calibrate from")
    sizes = {(int(im.shape[1]), int(im.shape[0])) for im in images}
    if len(sizes) > 1:
        listed = ", ".join(f"{w}x{h}" for w, h in sorted(sizes))
        raise CalibrationError(f"the images differ in size ({listed}): give one camera's views")
    (size,) = sizes
    obj = object_points(spec)
    found: list[tuple[int, np.ndarray]] = []
    for index, image in enumerate(images):
        corners = find_pattern(image, spec)
        if corners is not None:
            found.append((index, corners))
    if len(found) < min_views:
        raise CalibrationError(
            f"the {spec.describe()} was found in {len(found)} of {len(images)} images; "
            f"at least {min_views} views are needed (check --pattern, --columns, --rows)"
        )
    image_pts = [c for _, c in found]
    object_pts = [obj] * len(found)
    criteria = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 100, 1e-12)
    try:
        rms, k, dist, _r, _t, std_int, _std_ext, per_view = cv2.calibrateCameraExtended(
            object_pts, image_pts, size, None, None, flags=0, criteria=criteria
        )
    except cv2.error as exc:
        raise CalibrationError(f"OpenCV could not calibrate: {exc.err}") from None
    dist = np.asarray(dist, dtype=float).ravel()[:5]
    std = np.asarray(std_int, dtype=float).ravel()
    if not (np.all(np.isfinite(k)) and np.all(np.isfinite(dist))):
        raise CalibrationError("the calibration diverged (non-finite result): vary the views")
    return IntrinsicsResult(
        camera_matrix=np.asarray(k, dtype=float), dist_coeffs=dist, rms_px=float(rms),
        per_view_rms_px=tuple(float(e) for e in np.asarray(per_view).ravel()),
        image_size=size, n_views=len(found), n_images=len(images),
        used_indices=tuple(i for i, _ in found),
        std_fx_fy_cx_cy=(float(std[0]), float(std[1]), float(std[2]), float(std[3])),
        pattern=spec,
    )


def camera_payload(
    camera_matrix: np.ndarray, dist_coeffs: np.ndarray, image_size: tuple[int, int],
    **extra: Any,
) -> dict[str, Any]:
    """The one payload shape of "intrinsics_ir" / "intrinsics_color" (any source)."""
    k = np.asarray(camera_matrix, dtype=float).reshape(3, 3)
    d = [float(v) for v in np.asarray(dist_coeffs, dtype=float).ravel()]
    model = DISTORTION_MODEL if len(d) <= 5 else DISTORTION_MODEL + ",k4,k5,k6"
    return {
        "model": "pinhole",
        "image_size": [int(image_size[0]), int(image_size[1])],
        "fx": float(k[0, 0]), "fy": float(k[1, 1]), "cx": float(k[0, 2]), "cy": float(k[1, 2]),
        "camera_matrix": k.tolist(),
        "distortion_model": model,
        "distortion_coefficients": d,
        **extra,
    }


def intrinsics_payload(result: IntrinsicsResult) -> dict[str, Any]:
    return camera_payload(
        result.camera_matrix, result.dist_coeffs, result.image_size,
        source="station calibrate intrinsics",
        rms_reprojection_px=result.rms_px,
        per_view_rms_px=list(result.per_view_rms_px),
        std_fx_fy_cx_cy=list(result.std_fx_fy_cx_cy),
        n_views=result.n_views, n_images=result.n_images,
        pattern=asdict(result.pattern),
    )


def intrinsics_from_payload(
    payload: dict[str, Any],
) -> tuple[np.ndarray, np.ndarray, tuple[int, int]]:
    """(camera matrix 3x3, distortion coefficients, (width, height)) from a stored payload."""
    try:
        k = np.asarray(payload["camera_matrix"], dtype=float).reshape(3, 3)
        d = np.asarray(payload["distortion_coefficients"], dtype=float).ravel()
        w, h = (int(v) for v in payload["image_size"])
    except (KeyError, TypeError, ValueError) as exc:
        raise CalibrationError(f"intrinsics payload is incomplete or malformed ({exc})") from None
    if d.size not in (4, 5, 8, 12, 14) or not np.all(np.isfinite(k)) or k[0, 0] <= 0:
        raise CalibrationError("intrinsics payload holds an invalid camera matrix or distortion")
    return k, d, (w, h)


def _subpix_half_window(corners: np.ndarray, spec: PatternSpec) -> int:
    """Half the refinement window: about a third of the smallest corner spacing seen, so
    the window never reaches the neighbouring corner (small boards in 512x424 IR)."""
    grid = corners.reshape(spec.rows, spec.columns, 2)
    steps = np.concatenate([
        np.linalg.norm(np.diff(grid, axis=1), axis=2).ravel(),
        np.linalg.norm(np.diff(grid, axis=0), axis=2).ravel(),
    ])
    return int(np.clip(np.min(steps) / 3.0, 2, 11))


def _blob_detector(shape: tuple[int, ...]) -> cv2.SimpleBlobDetector:
    """OpenCV's default blob area limit (5000 px) misses near circles in 1920x1080."""
    params = cv2.SimpleBlobDetector_Params()
    params.filterByArea = True
    params.minArea = 8.0
    params.maxArea = float(shape[0] * shape[1]) * 0.05
    params.minDistBetweenBlobs = 3.0
    return cv2.SimpleBlobDetector_create(params)
