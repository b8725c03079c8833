"""Collect calibration views from a running camera: keep frames that show the pattern,
spaced in time and in board position so the views differ."""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from calibration.errors import CalibrationError
from calibration.intrinsics import PatternSpec, find_pattern
from drivers.protocols import Camera

# progress(kept, grabbed, found_in_this_frame)
Progress = Callable[[int, int, bool], None]


def collect_views(
    camera: Camera,
    n_views: int,
    which: str,
    spec: PatternSpec,
    min_interval_s: float = 1.0,
    min_motion_px: float = 20.0,
    max_frames: int | None = None,
    progress: Progress | None = None,
    clock: Callable[[], float] = time.monotonic,
) -> list[np.ndarray]:
    """Grab single frames from an opened camera until `n_views` show the pattern.

    A frame is kept when the pattern is found, at least `min_interval_s` after the last
    kept one, and with the pattern moved by `min_motion_px` on average (twenty copies of
    one pose constrain nothing). Stops after `max_frames` grabs (default 100 per view)
    and returns what it has; the caller decides whether that is enough.
    """
    if which not in ("ir", "color"):
        raise CalibrationError(f"camera must be 'ir' or 'color', not {which!r}")
    if n_views < 1:
        raise CalibrationError(f"n_views must be at least 1 (got {n_views})")
    limit = max_frames if max_frames is not None else 100 * n_views
    kept: list[np.ndarray] = []
    last_corners: np.ndarray | None = None
    last_time = -np.inf
    grabbed = 0
    while len(kept) < n_views and grabbed < limit:
        burst = camera.capture_burst(1)
        grabbed += 1
        frame = burst.frames[-1]
        image = frame.ir if which == "ir" else frame.color_bgr
        corners = find_pattern(image, spec)
        keep = (
            corners is not None
            and clock() - last_time >= min_interval_s
            and (last_corners is None or _mean_motion(corners, last_corners) >= min_motion_px)
        )
        if keep:
            kept.append(np.array(image, copy=True))
            last_corners, last_time = corners, clock()
        if progress is not None:
            progress(len(kept), grabbed, corners is not None)
    return kept


def _mean_motion(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.mean(np.linalg.norm(a.reshape(-1, 2) - b.reshape(-1, 2), axis=1)))
