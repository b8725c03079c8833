"""Ground truth a benchmark needs beyond the geometry: the true primaries with their cut
points and the 50 cm rule, the scene's categories, and what each nominal camera sees (the
balls' visible fractions, the primaries' unseen runs), found by ray casting the scene.

Only tests and benchmarks read it; processing never does.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from drivers.sim.open3d_import import import_open3d
from drivers.sim.tree_model import PRUNING_FRACTION, TreeModel, point_at_arc_length

if TYPE_CHECKING:
    from drivers.sim.scene_model import SimScene

RULE_50CM_M = 0.50  # the paper's minimum primary length
_HIT_TOLERANCE_M = 0.004  # a ray that stops this close to the target point reached it
_BALL_SAMPLES = 240
_AXIS_STEP_M = 0.01


def view_angles_deg(view_positions: tuple[tuple[float, float, float], ...]) -> list[float]:
    """The platform angle of each nominal camera centre (0 for the first; the camera turns
    with the platform, so the angle is the azimuth change from the first)."""
    first = np.arctan2(view_positions[0][1], view_positions[0][0])
    out = []
    for x, y, _ in view_positions:
        out.append(float(np.round(np.degrees(np.arctan2(y, x) - first) % 360.0, 6)))
    return out


def primaries_truth(tree: TreeModel, form: str) -> list[dict[str, Any]]:
    """Per true primary: its polyline, length, the true cut at 2/3 and the 50 cm rule."""
    out = []
    for b in tree.primaries:
        length = b.length
        s = PRUNING_FRACTION * length
        pos, tangent, radius = point_at_arc_length(b.polyline, b.radii, s)
        out.append({
            "branch_id": b.id, "form": form, "polyline": b.polyline.tolist(),
            "radii": b.radii.tolist(), "length": length, "cut_point": pos.tolist(),
            "cut_direction": tangent.tolist(), "cut_distance_from_start": s,
            "cut_radius": radius, "under_50cm_rule": bool(length < RULE_50CM_M),
        })
    return out


class SceneRays:
    """The scene's triangles in an Open3D ray-casting scene (first hit distances)."""

    def __init__(self, scene: SimScene) -> None:
        o3d = import_open3d()  # heavy: only when a scene's truth is built

        self._o3d = o3d
        self._scene = o3d.t.geometry.RaycastingScene()
        for part in scene.parts:
            self._scene.add_triangles(
                o3d.core.Tensor(part.vertices.astype(np.float32)),
                o3d.core.Tensor(part.triangles.astype(np.uint32)))

    def reaches(self, origin: np.ndarray, targets: np.ndarray) -> np.ndarray:
        """Whether the straight line from `origin` reaches each target point unblocked."""
        d = targets - origin
        dist = np.linalg.norm(d, axis=1)
        rays = np.hstack([np.broadcast_to(origin, d.shape), d / dist[:, None]])
        hit = self._scene.cast_rays(self._o3d.core.Tensor(rays.astype(np.float32)))
        t = hit["t_hit"].numpy()
        return t >= dist - _HIT_TOLERANCE_M


def ball_visibility(rays: SceneRays, centre: np.ndarray, radius: float,
                    camera: np.ndarray) -> float:
    """Fraction of the ball's silhouette (the cap facing the camera) that the camera sees."""
    rng = np.random.default_rng(0)  # fixed sample pattern: a deterministic figure
    toward = camera - centre
    toward /= np.linalg.norm(toward)
    # Points on the cap facing the camera, spread over its projected disc.
    helper = np.array([0.0, 0.0, 1.0]) if abs(toward[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    u = np.cross(toward, helper)
    u /= np.linalg.norm(u)
    w = np.cross(toward, u)
    rho = 0.95 * np.sqrt(rng.uniform(0.0, 1.0, _BALL_SAMPLES))
    phi = rng.uniform(0.0, 2.0 * np.pi, _BALL_SAMPLES)
    a, b = rho * np.cos(phi), rho * np.sin(phi)
    h = np.sqrt(np.maximum(0.0, 1.0 - a * a - b * b))
    pts = centre + radius * (a[:, None] * u + b[:, None] * w + h[:, None] * toward)
    return float(rays.reaches(camera, pts).mean())


def axis_seen(rays: SceneRays, polyline: np.ndarray, radii: np.ndarray,
              cameras: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Arc length of samples along a branch and whether any camera sees its surface there
    (the surface point nearest to that camera)."""
    seg = np.linalg.norm(np.diff(polyline, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    q = np.arange(0.0, s[-1], _AXIS_STEP_M)
    pts = np.stack([np.interp(q, s, polyline[:, j]) for j in range(3)], axis=1)
    r = np.interp(q, s, radii)
    tangent = np.stack([np.gradient(pts[:, j]) for j in range(3)], axis=1) if len(q) > 1 \
        else np.array([[0.0, 0.0, 1.0]])
    tangent /= np.maximum(np.linalg.norm(tangent, axis=1, keepdims=True), 1e-12)
    seen = np.zeros(len(q), bool)
    for cam in cameras:
        # The surface line facing the camera: across the branch, not along it.
        toward = cam - pts
        toward -= (toward * tangent).sum(1, keepdims=True) * tangent
        toward /= np.maximum(np.linalg.norm(toward, axis=1, keepdims=True), 1e-12)
        surface = pts + (r + 0.001)[:, None] * toward
        seen |= rays.reaches(cam, surface)
    return q, seen


def longest_run(q: np.ndarray, flag: np.ndarray) -> float:
    """Longest stretch (m) of consecutive samples where `flag` holds."""
    best = run = 0
    for f in flag:
        run = run + 1 if f else 0
        best = max(best, run)
    return float(best * (q[1] - q[0])) if len(q) > 1 else 0.0


def scene_set_truth(scene: SimScene, scene_set: str, categories: dict[str, Any],
                    view_positions: tuple[tuple[float, float, float], ...],
                    extra: dict[str, Any] | None = None) -> dict[str, Any]:
    """The truth fields added to SimScene.ground_truth() for a procedural scene."""
    tree = scene.tree
    assert tree is not None
    cams = np.asarray(view_positions, float)
    angles = view_angles_deg(view_positions)
    rays = SceneRays(scene)
    primaries = primaries_truth(tree, categories["form"])
    for p in primaries:
        q, seen = axis_seen(rays, np.asarray(p["polyline"]), np.asarray(p["radii"]), cams)
        far = q >= 0.9 * q[-1] if len(q) else q.astype(bool)
        p["seen_fraction"] = float(seen.mean()) if len(seen) else 0.0
        p["longest_unseen_m"] = longest_run(q, ~seen)
        p["far_end_seen"] = bool(seen[far].any()) if len(q) else False
    visibility = []
    for k, ball in enumerate(scene.balls):
        fractions = {f"{a:g}": ball_visibility(rays, ball.centre, ball.radius, cam)
                     for a, cam in zip(angles, cams, strict=True)}
        visibility.append({"ball": k, "visible_fraction": fractions})
    centres = np.array([b.centre for b in scene.balls])
    sides = sorted(float(np.linalg.norm(centres[i] - centres[j]))
                   for i in range(len(centres)) for j in range(i + 1, len(centres)))
    return {
        "scene_set": scene_set,
        "form": categories["form"],
        "categories": categories,
        "primaries": primaries,
        "view_positions": {f"{a:g}": list(map(float, c))
                           for a, c in zip(angles, view_positions, strict=True)},
        "ball_visibility": visibility,
        "ball_distances_m": sides,
        "min_ball_distance_difference_m": float(np.diff(sides).min()) if len(sides) > 1
        else None,
        **(extra or {}),
    }
