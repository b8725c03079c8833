"""Time-of-flight depth noise of the simulated Kinect V2, applied frame by frame.

`prepare` analyses one clean render once per pose (noise level of every pixel, depth
edges, dropout probabilities); `apply` then makes one noisy frame from it with a fresh
random generator: independent noise for every frame, reproducible from the seed.

Effects:
- Gaussian depth noise whose sigma grows linearly with distance between its values at
  0.5 m and 4.5 m, and grows at oblique incidence (less light comes back);
- mixed ("flying") pixels at depth discontinuities: a share of the pixels next to a
  depth jump get a depth between the foreground and the background;
- dropouts: probability rising steeply at grazing incidence, a share of edge pixels
  (libfreenect2's edge-aware filter), and a small random rate everywhere;
- no depth (0) outside the sensor's range.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from config_field import opt


@dataclass(frozen=True)
class ToFNoiseSettings:
    sigma_near_mm: float = opt(1.0, "depth noise sigma at 0.5 m, mm", min=0.0)
    sigma_far_mm: float = opt(2.0, "depth noise sigma at 4.5 m, mm", min=0.0)
    incidence_noise_cap: float = opt(
        3.0, "largest growth of sigma at oblique incidence (1 / sqrt(cos))", min=1.0
    )
    flying_pixel_fraction: float = opt(
        0.3, "share of pixels at a depth jump given a mixed depth", min=0.0, max=1.0
    )
    edge_dropout_fraction: float = opt(
        0.15, "share of pixels at a depth jump or silhouette with no depth", min=0.0, max=1.0
    )
    edge_jump_mm: float = opt(40.0, "depth step between neighbours that makes an edge", min=1.0)
    edge_jump_relative: float = opt(
        0.02, "... or this fraction of the depth, whichever is larger", min=0.0
    )
    grazing_mid_deg: float = opt(
        78.0, "incidence angle at which half the pixels drop out", min=0.0, max=90.0
    )
    grazing_width_deg: float = opt(
        2.5, "steepness of the grazing dropout (logistic width)", min=0.1
    )
    random_dropout: float = opt(0.002, "dropout rate everywhere", min=0.0, max=1.0)
    min_depth_mm: float = opt(500.0, "nearest depth reported", min=0.0)
    max_depth_mm: float = opt(4500.0, "farthest depth reported", min=1.0)

    @classmethod
    def noiseless(cls) -> ToFNoiseSettings:
        """No noise, no artefacts: only the sensor's range limits (for exact tests)."""
        return cls(
            sigma_near_mm=0.0, sigma_far_mm=0.0, flying_pixel_fraction=0.0,
            edge_dropout_fraction=0.0, random_dropout=0.0, grazing_mid_deg=90.0,
            grazing_width_deg=0.1,
        )


@dataclass(frozen=True)
class ToFNoiseContext:
    """What `apply` needs from one clean render (computed once per pose)."""

    depth_mm: np.ndarray  # (H, W) float32 clean depth, 0 = no return
    sigma_mm: np.ndarray  # (H, W) float32
    drop_probability: np.ndarray  # (H, W) float32
    edge_index: np.ndarray  # (E,) flat indices of pixels at a depth jump
    edge_near_mm: np.ndarray  # (E,) float32 nearest depth around each
    edge_far_mm: np.ndarray  # (E,) float32 farthest depth around each


def prepare(
    depth_mm: np.ndarray, cos_incidence: np.ndarray, settings: ToFNoiseSettings
) -> ToFNoiseContext:
    """Per-pixel noise parameters of a clean render (depth 0 where nothing was hit)."""
    s = settings
    depth = np.asarray(depth_mm, dtype=np.float32)
    hit = depth > 0.0
    cos_i = np.clip(np.asarray(cos_incidence, dtype=np.float32), 1e-3, 1.0)

    slope = (s.sigma_far_mm - s.sigma_near_mm) / 4000.0
    sigma = np.maximum(s.sigma_near_mm + slope * (depth - 500.0), 0.0)
    sigma *= np.minimum(1.0 / np.sqrt(cos_i), s.incidence_noise_cap)

    near, far, silhouette = _neighbourhood_extremes(depth, hit)
    jump = np.maximum(s.edge_jump_mm, s.edge_jump_relative * near)
    at_jump = hit & (far - near > jump)
    at_edge = at_jump | (hit & silhouette)

    angle = np.degrees(np.arccos(cos_i))
    # The logistic 1 / (1 + exp(-x)), written with tanh so it cannot overflow.
    p_graze = 0.5 * (1.0 + np.tanh(0.5 * (angle - s.grazing_mid_deg) / s.grazing_width_deg))
    p_keep = (1.0 - p_graze) * (1.0 - s.random_dropout)
    p_keep = np.where(at_edge, p_keep * (1.0 - s.edge_dropout_fraction), p_keep)
    p_drop = np.where(hit, 1.0 - p_keep, 1.0).astype(np.float32)

    index = np.flatnonzero(at_jump)
    return ToFNoiseContext(
        depth_mm=depth,
        sigma_mm=np.where(hit, sigma, 0.0).astype(np.float32),
        drop_probability=p_drop,
        edge_index=index,
        edge_near_mm=near.ravel()[index].astype(np.float32),
        edge_far_mm=far.ravel()[index].astype(np.float32),
    )


def apply(
    ctx: ToFNoiseContext, rng: np.random.Generator, settings: ToFNoiseSettings
) -> tuple[np.ndarray, np.ndarray]:
    """One noisy depth frame (float32 mm, 0 = no data) and the uniform draws (H, W) used
    for its dropouts, which the caller may reuse as cheap IR noise."""
    shape = ctx.depth_mm.shape
    noise = rng.standard_normal(shape, dtype=np.float32)
    depth = ctx.depth_mm + ctx.sigma_mm * noise
    if ctx.edge_index.size and settings.flying_pixel_fraction > 0.0:
        flying = rng.random(ctx.edge_index.size, dtype=np.float32) < settings.flying_pixel_fraction
        idx = ctx.edge_index[flying]
        mix = rng.random(idx.size, dtype=np.float32)
        near, far = ctx.edge_near_mm[flying], ctx.edge_far_mm[flying]
        jitter = ctx.sigma_mm.ravel()[idx] * noise.ravel()[idx]
        depth.ravel()[idx] = near + mix * (far - near) + jitter
    u = rng.random(shape, dtype=np.float32)
    valid = (u >= ctx.drop_probability) & (depth >= settings.min_depth_mm)
    valid &= depth <= settings.max_depth_mm
    return np.where(valid, depth, np.float32(0.0)), u


def _neighbourhood_extremes(
    depth: np.ndarray, hit: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Nearest and farthest return in each 3x3 neighbourhood, and whether a neighbour
    returned nothing (a silhouette against the sky)."""
    h, w = depth.shape
    big = np.float32(math.inf)
    pad_near = np.pad(np.where(hit, depth, big), 1, constant_values=big)
    pad_far = np.pad(np.where(hit, depth, -big), 1, constant_values=-big)
    pad_miss = np.pad(~hit, 1, constant_values=False)
    near = np.full((h, w), big, dtype=np.float32)
    far = np.full((h, w), -big, dtype=np.float32)
    miss = np.zeros((h, w), dtype=bool)
    for dy in range(3):
        for dx in range(3):
            np.minimum(near, pad_near[dy : dy + h, dx : dx + w], out=near)
            np.maximum(far, pad_far[dy : dy + h, dx : dx + w], out=far)
            miss |= pad_miss[dy : dy + h, dx : dx + w]
    near = np.where(hit, near, 0.0).astype(np.float32)
    far = np.where(hit, far, 0.0).astype(np.float32)
    return near, far, miss
