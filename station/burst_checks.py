"""Checks a captured burst must pass before its view is accepted."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from drivers.kinect.frames import Burst


@dataclass(frozen=True)
class CheckResult:
    name: str
    passed: bool
    value: float
    limit: float
    detail: str

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name, "passed": self.passed, "value": round(self.value, 6),
            "limit": self.limit, "detail": self.detail,
        }


def check_burst(
    burst: Burst, expected_frames: int, min_valid_depth_fraction: float, min_color_std: float
) -> list[CheckResult]:
    frames = burst.frames
    results = [
        CheckResult(
            "frame_count", len(frames) == expected_frames, len(frames), expected_frames,
            f"{len(frames)} of {expected_frames} frames",
        )
    ]
    if not frames:
        return results

    fractions = [float(np.count_nonzero(f.depth_mm > 0)) / f.depth_mm.size for f in frames]
    worst = min(fractions)
    results.append(
        CheckResult(
            "valid_depth_fraction", worst >= min_valid_depth_fraction, worst,
            min_valid_depth_fraction,
            f"worst frame has depth on {worst:.0%} of pixels (need {min_valid_depth_fraction:.0%})",
        )
    )

    seqs = np.array([f.sequence for f in frames], dtype=np.int64)
    steps = np.diff(seqs)
    gaps = int(np.count_nonzero(steps != 1))
    results.append(
        CheckResult(
            "sequence_continuous", gaps == 0, gaps, 0,
            "frame sequence continuous" if gaps == 0
            else f"{gaps} gap(s) in frame sequence {seqs.tolist()}",
        )
    )
    stamps = np.diff(np.array([f.timestamp for f in frames], dtype=np.int64))
    backwards = int(np.count_nonzero(stamps <= 0))
    results.append(
        CheckResult(
            "timestamps_increasing", backwards == 0, backwards, 0,
            "timestamps increase" if backwards == 0
            else f"{backwards} timestamp(s) do not increase",
        )
    )

    # Subsampled grey std: a blank (all one colour) frame has std ~0.
    stds = [float(f.color_bgr[::8, ::8].mean(axis=2).std()) for f in frames]
    lowest = min(stds)
    results.append(
        CheckResult(
            "color_not_blank", lowest >= min_color_std, lowest, min_color_std,
            f"lowest colour-frame contrast {lowest:.1f} grey levels (need {min_color_std})",
        )
    )
    return results
