"""Target balls as an operator places them in the hard scene set: on stands anywhere
around the tree within the cameras' reach (0.4-1.2 m from the axis, 0.3-1.3 m high),
sometimes forming a near-isosceles triangle, sometimes with one ball hidden from one
camera behind the trunk or a branch, sometimes four balls.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial import cKDTree

from drivers.sim.errors import SceneError
from drivers.sim.orchard_scene import _clearance, _placement_score, first_acceptable

NEAR_ISOSCELES_DIFF_M = (0.006, 0.020)  # two sides this much apart: under a 2 cm gap
_RHO_M = (0.4, 1.2)
_HEIGHT_M = (0.3, 1.3)
_SIDE_HALF_ANGLE = math.radians(70.0)


def place_hard_balls(
    rng: np.random.Generator,
    obstacle_pts: np.ndarray,
    obstacle_r: np.ndarray,
    wood_pts: np.ndarray,
    wood_r: np.ndarray,
    ball_radius: float,
    cams: np.ndarray,
    placement: str,
) -> tuple[np.ndarray, int | None, int | None]:
    """Ball centres (n, 3), the index of the hidden ball and the index of the camera it is
    hidden from (None, None unless `placement` is "hidden_ball"). `obstacle_*` is every
    solid axis in the scene (clearance), `wood_*` the scanned tree's (hiding places)."""
    obstacles = cKDTree(obstacle_pts)
    n = 4 if placement == "four_balls" else 3
    hidden = placement == "hidden_ball"
    for attempt in range(120):
        s0 = 1.0 if rng.random() < 0.5 else -1.0
        sides = rng.permutation([s0, s0, -s0, -s0][:n])
        delta = rng.uniform(*NEAR_ISOSCELES_DIFF_M) * (1.0 if rng.random() < 0.5 else -1.0)
        placed: list[np.ndarray] = []
        # Past 90 failed tries the last ball is placed like the others (the truth's
        # visible fractions then say it is not hidden).
        hide_now = hidden and attempt < 90
        n_regular = n - 1 if hide_now else n
        for j in range(n_regular):
            cand = _candidates(rng, sides[j], 400)
            if placement == "near_isosceles" and j == 2:
                cand = _onto_difference(cand, placed[0], placed[1], delta)
            first = first_acceptable(cand, obstacles, obstacle_r, cams, ball_radius, placed,
                                     clearance=0.03, sight_clearance=0.6, spacing=0.3)
            if first is None:
                break
            placed.append(cand[first])
        if len(placed) < n_regular:
            continue
        hidden_view = None
        if hide_now:
            hidden_view = int(rng.integers(0, len(cams)))
            # Thin young trees hide less: the demand eases as attempts fail (the truth
            # records the visible fraction actually reached).
            c = _hidden_candidate(rng, obstacles, obstacle_r, wood_pts, wood_r, ball_radius,
                                  cams, hidden_view, placed, max(0.0, 0.6 - 0.006 * attempt))
            if c is None:
                continue
            placed.append(c)
        if not _triangle_ok(np.asarray(placed), placement):
            continue
        order = rng.permutation(n)
        centres = np.asarray(placed)[order]
        hidden_index = int(np.flatnonzero(order == n - 1)[0]) if hide_now else None
        return centres, hidden_index, hidden_view
    raise SceneError(f"could not place the target balls ({placement}) around the tree")


def _candidates(rng: np.random.Generator, side: float, n: int) -> np.ndarray:
    az = (0.0 if side > 0 else math.pi) + rng.uniform(-_SIDE_HALF_ANGLE, _SIDE_HALF_ANGLE, n)
    rho = rng.uniform(*_RHO_M, n)
    z = rng.uniform(*_HEIGHT_M, n)
    return np.stack([rho * np.cos(az), rho * np.sin(az), z], axis=1)


def _onto_difference(cand: np.ndarray, a: np.ndarray, b: np.ndarray,
                     delta: float) -> np.ndarray:
    """Move each candidate onto |c - a| - |c - b| = delta (Newton steps on the
    hyperboloid), so the triangle's two sides from it differ by exactly `delta`."""
    c = cand.copy()
    for _ in range(6):
        da, db = c - a, c - b
        na, nb = np.linalg.norm(da, axis=1), np.linalg.norm(db, axis=1)
        f = na - nb - delta
        g = da / na[:, None] - db / nb[:, None]
        c -= (f / np.maximum((g * g).sum(1), 1e-9))[:, None] * g
    keep = (np.hypot(c[:, 0], c[:, 1]) >= _RHO_M[0]) & (np.hypot(c[:, 0], c[:, 1]) <= _RHO_M[1])
    keep &= (c[:, 2] >= _HEIGHT_M[0]) & (c[:, 2] <= _HEIGHT_M[1])
    return c[keep]


def _triangle_ok(c: np.ndarray, placement: str) -> bool:
    if placement == "four_balls":
        return True
    sides = np.sort([np.linalg.norm(c[i] - c[j]) for i, j in ((0, 1), (1, 2), (0, 2))])
    gaps = np.diff(sides)
    if placement == "near_isosceles":
        # Exactly one near-equal pair: the other side clearly different.
        near = (gaps >= NEAR_ISOSCELES_DIFF_M[0] - 1e-4) & (gaps <= NEAR_ISOSCELES_DIFF_M[1])
        return bool(near.sum() == 1 and gaps.max() >= 0.05)
    return bool(gaps.min() >= 0.03)  # scalene by more than any side-length noise


def _hidden_candidate(
    rng: np.random.Generator,
    obstacles: cKDTree,
    obstacle_r: np.ndarray,
    wood_pts: np.ndarray,
    wood_r: np.ndarray,
    ball_radius: float,
    cams: np.ndarray,
    hidden_view: int,
    placed: list[np.ndarray],
    min_blocked: float,
) -> np.ndarray | None:
    """A ball straight behind the thickest wood as seen from camera `hidden_view`, in
    clear sight of every other camera: the one most hidden among random tries."""
    cam = cams[hidden_view]
    others = np.delete(cams, hidden_view, axis=0)
    thick = np.flatnonzero((wood_r >= 0.4 * wood_r.max()) & (wood_pts[:, 2] >= 0.2)
                           & (wood_pts[:, 2] <= 1.2))
    if thick.size == 0:
        return None
    w = wood_pts[rng.choice(thick, 600)]
    away = (w - cam) / np.linalg.norm(w - cam, axis=1, keepdims=True)
    cand = w + rng.uniform(0.15, 1.1, (len(w), 1)) * away
    rho = np.hypot(cand[:, 0], cand[:, 1])
    cand = cand[(rho >= _RHO_M[0]) & (rho <= _RHO_M[1]) & (cand[:, 2] >= _HEIGHT_M[0])
                & (cand[:, 2] <= _HEIGHT_M[1])]
    if len(cand) == 0:
        return None
    margin = _placement_score(cand, obstacles, obstacle_r, others, ball_radius, placed,
                              clearance=0.03, sight_clearance=0.6, spacing=0.3)
    cand = cand[margin >= 0.0]
    if len(cand) == 0:
        return None
    blocked = _blocked_share(cand, obstacles, obstacle_r, cam, ball_radius)
    best = int(np.argmax(blocked))
    return cand[best] if blocked[best] >= min_blocked else None


def _blocked_share(cand: np.ndarray, obstacles: cKDTree, obstacle_r: np.ndarray,
                   cam: np.ndarray, ball_radius: float) -> np.ndarray:
    """Share of 9 sight lines (to the ball's centre and 8 points at 0.7 radius around it)
    that pass through wood on the way from `cam`."""
    view = cand - cam
    dist = np.linalg.norm(view, axis=1)
    d = view / dist[:, None]
    helper = np.array([0.0, 0.0, 1.0])
    u = np.cross(d, helper)
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    w = np.cross(d, u)
    phi = 2.0 * math.pi * np.arange(8) / 8
    offs = np.concatenate([np.zeros((1, 1)), 0.7 * ball_radius * np.ones((8, 1))])
    cph = np.concatenate([[0.0], np.cos(phi)])
    sph = np.concatenate([[0.0], np.sin(phi)])
    targets = cand[:, None, :] + offs[None] * (cph[None, :, None] * u[:, None, :]
                                               + sph[None, :, None] * w[:, None, :])
    s = np.linspace(0.05, 1.0, 80)
    stop = 1.0 - 1.2 * ball_radius / dist
    rays = cam + s[None, None, :, None] * (targets - cam)[:, :, None, :]
    clear = _clearance(rays.reshape(-1, 3), obstacles, obstacle_r).reshape(len(cand), 9, -1)
    clear = np.where(s[None, None, :] <= stop[:, None, None], clear, np.inf)
    return (clear.min(axis=2) < 0.0).mean(axis=1)
