"""Procedural jujube trees (open-center, or central-leader): the simulator's hidden truth.

The same tree id always gives the same tree (numpy `default_rng` seeded from the id).
Shape (Fu et al. 2022, dwarf densely planted trees): a short vertical trunk from
(0, 0, 0) with a small lean, 3-4 primary branches starting on the trunk axis at inner
trunk points and at the top (one or two there), growing outward and upward with their
azimuths spread around the tree, lateral branches along the primaries and sometimes a
short dead branch. The whole tree is scaled to a drawn total height.

With the default `TreeShape` (the 'standard' scene set) every primary is the longest
path from its beginning point (laterals end well before the primary's tip) and longer
than 0.7 m, so the paper's 50 cm rule and its longest-path rule both recover it. The
'hard' set (drivers/sim/hard_set.py) widens the shape: young trees with primaries under
50 cm, laterals past the primary's tip, leaning and thick trunks, and central-leader
trees (`form`), whose trunk runs on as the leader with scaffold primaries along it.
Nothing in processing may read these values.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from config_field import opt
from drivers.sim.errors import TreeGenerationError

TREE_SEED_SALT = 0x6A756A75  # keeps tree streams apart from other seeded simulator streams
PRUNING_FRACTION = 2.0 / 3.0  # the paper cuts the last third of every primary
BRANCH_KINDS = ("trunk", "primary", "lateral", "dead")

_STEP_M = 0.02  # spacing of polyline points before scaling
_MAX_ATTEMPTS = 400



@dataclass(frozen=True)
class TreeShape:
    """Ranges of the procedural tree. Lengths in metres; angles in degrees (configuration)."""

    height_m: tuple[float, float] = opt(
        (1.5, 1.9), "total height range (highest branch axis point)", length=2, min=0.5
    )
    trunk_height_m: tuple[float, float] = opt(
        (0.30, 0.60), "trunk top height range", length=2, min=0.05
    )
    root_radius_m: tuple[float, float] = opt(
        (0.034, 0.041), "trunk radius at the ground", length=2, min=0.005
    )
    trunk_lean_max_deg: float = opt(6.0, "largest trunk lean from vertical", min=0.0, max=30.0)
    trunk_lean_min_deg: float = opt(0.0, "smallest trunk lean from vertical", min=0.0, max=30.0)
    form: str = opt("open_center", "training form", choices=["open_center", "central_leader"])
    primary_count: tuple[int, int] = opt((3, 4), "number of primaries (min, max)", length=2)
    two_at_top_probability: float = opt(
        0.35, "chance that two primaries start at the trunk top", min=0.0, max=1.0
    )
    primary_length_m: tuple[float, float] = opt(
        (0.70, 1.40), "primary branch length range", length=2, min=0.55
    )
    primary_elevation_deg: tuple[float, float] = opt(
        (35.0, 65.0), "primary direction above horizontal", length=2, min=0.0, max=90.0
    )
    primary_min_separation_deg: float = opt(
        60.0, "smallest azimuth gap between primaries", min=0.0, max=90.0
    )
    primary_radius_ratio: tuple[float, float] = opt(
        (0.55, 0.70), "primary start radius / trunk radius there", length=2, min=0.1, max=1.0
    )
    crown_radius_max_m: float = opt(
        0.85, "largest horizontal reach of a primary (plant spacing is 1.5 m)", min=0.3
    )
    tip_radius_m: float = opt(0.005, "primary tip radius", min=0.001)
    lateral_count: tuple[int, int] = opt((2, 5), "laterals per primary (min, max)", length=2)
    lateral_length_m: tuple[float, float] = opt(
        (0.10, 0.40), "lateral branch length range", length=2, min=0.02
    )
    lateral_radius_m: tuple[float, float] = opt(
        (0.004, 0.010), "lateral radius range (tip, largest start)", length=2, min=0.001
    )
    dead_branch_probability: float = opt(0.4, "chance of one short dead branch", min=0.0, max=1.0)
    dead_length_m: tuple[float, float] = opt(
        (0.08, 0.35), "dead branch length range (stays under 0.4 m)", length=2, min=0.02
    )
    lateral_tip_margin_m: float = opt(
        0.12, "a lateral ends this much short of its primary's length from the lateral's "
        "start on the primary (negative: it may reach beyond the primary's tip)"
    )
    mirror_pair: bool = opt(
        False, "two primaries mirrored across the x axis: one hides the other from a camera"
    )


@dataclass(frozen=True)
class Branch:
    """One branch axis. `polyline` starts on the parent's axis at `start_on_parent_index`."""

    id: int
    kind: str  # "trunk" | "primary" | "lateral" | "dead"
    parent_id: int  # -1 for the trunk
    polyline: np.ndarray  # (N, 3) metres, from the beginning point to the tip
    radii: np.ndarray  # (N,) metres
    start_on_parent_index: int  # -1 for the trunk

    @property
    def length(self) -> float:
        return float(np.linalg.norm(np.diff(self.polyline, axis=0), axis=1).sum())

    def to_dict(self) -> dict[str, Any]:
        return {
            "id": self.id,
            "kind": self.kind,
            "parent_id": self.parent_id,
            "start_on_parent_index": self.start_on_parent_index,
            "length": self.length,
            "polyline": self.polyline.tolist(),
            "radii": self.radii.tolist(),
        }


@dataclass(frozen=True)
class PruningPoint:
    """The true cut on one primary, at `PRUNING_FRACTION` of its length."""

    id: int
    branch_id: int
    position: np.ndarray  # (3,)
    direction: np.ndarray  # (3,) unit tangent toward the tip
    branch_radius: float
    distance_from_branch_start: float
    branch_length: float

    def to_dict(self) -> dict[str, Any]:
        return {
            "id": self.id,
            "branch_id": self.branch_id,
            "position": self.position.tolist(),
            "direction": self.direction.tolist(),
            "branch_radius": self.branch_radius,
            "distance_from_branch_start": self.distance_from_branch_start,
            "branch_length": self.branch_length,
        }


@dataclass(frozen=True)
class TreeModel:
    tree_id: int
    branches: tuple[Branch, ...]
    root_radius: float
    height: float

    def of_kind(self, kind: str) -> list[Branch]:
        return [b for b in self.branches if b.kind == kind]

    @property
    def trunk(self) -> Branch:
        return self.of_kind("trunk")[0]

    @property
    def primaries(self) -> list[Branch]:
        return self.of_kind("primary")

    def pruning_points(self) -> list[PruningPoint]:
        points = []
        for k, b in enumerate(self.primaries):
            length = b.length
            s = PRUNING_FRACTION * length
            pos, tangent, radius = point_at_arc_length(b.polyline, b.radii, s)
            points.append(PruningPoint(k, b.id, pos, tangent, radius, s, length))
        return points

    def translated(self, offset: tuple[float, float, float]) -> TreeModel:
        """The same tree moved by `offset` (for the neighbours of the row)."""
        d = np.asarray(offset, dtype=float)
        moved = tuple(
            Branch(b.id, b.kind, b.parent_id, b.polyline + d, b.radii, b.start_on_parent_index)
            for b in self.branches
        )
        return TreeModel(self.tree_id, moved, self.root_radius, self.height + float(d[2]))


def point_at_arc_length(
    polyline: np.ndarray, radii: np.ndarray, s: float
) -> tuple[np.ndarray, np.ndarray, float]:
    """Position, unit tangent (toward the end) and interpolated radius at arc length s."""
    seg = np.diff(polyline, axis=0)
    seg_len = np.linalg.norm(seg, axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg_len)])
    i = int(np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(seg) - 1))
    u = float(np.clip((s - cum[i]) / max(seg_len[i], 1e-12), 0.0, 1.0))
    pos = polyline[i] + u * seg[i]
    tangent = seg[i] / max(seg_len[i], 1e-12)
    radius = float(radii[i] + u * (radii[i + 1] - radii[i]))
    return pos, tangent, radius


def tree_seed(tree_id: int) -> list[int]:
    """Seed of a tree's random stream (any int id, negative ones included)."""
    return [TREE_SEED_SALT, tree_id % (1 << 63)]


def generate_tree(tree_id: int, shape: TreeShape | None = None) -> TreeModel:
    """The procedural tree of `tree_id`; deterministic."""
    shape = shape or TreeShape()
    rng = np.random.default_rng(tree_seed(tree_id))
    for _ in range(_MAX_ATTEMPTS):
        tree = _try_tree(rng, tree_id, shape)
        if tree is not None:
            return tree
    raise TreeGenerationError(
        f"no tree within the shape ranges after {_MAX_ATTEMPTS} attempts for tree id {tree_id}"
    )


@dataclass
class _Draft:
    kind: str
    parent: int  # index in the draft list, -1 for the trunk
    points: np.ndarray
    radii: np.ndarray
    start_index: int


def _try_tree(rng: np.random.Generator, tree_id: int, shape: TreeShape) -> TreeModel | None:
    """One attempt: build at natural size, scale to the drawn height, check the ranges."""
    target_height = rng.uniform(*shape.height_m)
    root_radius = rng.uniform(*shape.root_radius_m)
    if shape.form == "central_leader":
        drafts, starts, azimuths = _central_leader_drafts(rng, shape, root_radius)
    else:
        drafts, starts, azimuths = _open_center_drafts(rng, shape, root_radius)
    for p in range(1, len(drafts)):
        drafts.extend(_laterals(rng, shape, drafts[p], p))
    if rng.random() < shape.dead_branch_probability:
        drafts.append(_dead_branch(rng, shape, drafts, starts, azimuths))

    height = max(float(d.points[:, 2].max()) for d in drafts)
    scale = target_height / height
    for d in drafts:
        d.points = d.points * scale
    if not _within_ranges(drafts, shape):
        return None
    return _assemble(tree_id, drafts, root_radius, target_height)


def _open_center_drafts(
    rng: np.random.Generator, shape: TreeShape, root_radius: float
) -> tuple[list[_Draft], list[int], np.ndarray]:
    """A short trunk, 3-4 primaries at inner trunk points and at its top."""
    trunk_pts, trunk_r = _trunk_axis(rng, shape, root_radius)
    drafts = [_Draft("trunk", -1, trunk_pts, trunk_r, -1)]
    starts = _primary_starts(rng, shape, len(trunk_pts))
    azimuths = _spread_azimuths(rng, len(starts), math.radians(shape.primary_min_separation_deg))
    if shape.mirror_pair:
        azimuths = _mirrored_azimuths(rng, len(starts))
    # The leader (a top primary) is long and steep: it sets the tree's height.
    leader = len(starts) - 1
    elevation_of_first = None
    for k, (idx, az) in enumerate(zip(starts, azimuths, strict=True)):
        pts, radii = _primary_axis(rng, shape, trunk_pts[idx], trunk_r[idx], az, k == leader,
                                   elevation_of_first if k == 1 else None)
        if k == 0 and shape.mirror_pair:
            d = pts[-1] - pts[0]
            elevation_of_first = math.atan2(d[2], math.hypot(d[0], d[1]))
        drafts.append(_Draft("primary", 0, pts, radii, idx))
    return drafts, starts, azimuths


def _mirrored_azimuths(rng: np.random.Generator, n: int) -> np.ndarray:
    """The first primary toward the 0-degree camera (-y), the second its mirror image
    across the x axis (so each hides the other from one camera), the rest toward +-x."""
    first = math.radians(rng.uniform(-125.0, -55.0))
    out = [first, -first + math.radians(rng.uniform(-5.0, 5.0))]
    for side in (0.0, math.pi)[: max(0, n - 2)]:
        out.append(side + math.radians(rng.uniform(-20.0, 20.0)))
    return np.asarray(out[:n])


def _central_leader_drafts(
    rng: np.random.Generator, shape: TreeShape, root_radius: float
) -> tuple[list[_Draft], list[int], np.ndarray]:
    """A spindle: the trunk continues as a straight leader to the top; scaffold branches
    (the primaries) leave it in a spiral, the lower ones longer and the upper shorter."""
    leader_h = rng.uniform(1.2, 1.9)
    lean = math.radians(rng.uniform(shape.trunk_lean_min_deg, shape.trunk_lean_max_deg))
    lean_dir = _horizontal(rng.uniform(0.0, 2.0 * math.pi))
    n = max(10, math.ceil(leader_h / _STEP_M)) + 1
    t = np.linspace(0.0, 1.0, n)
    pts = np.zeros((n, 3))
    pts[:, 2] = leader_h * t
    pts += (math.tan(lean) * leader_h * t)[:, None] * lean_dir
    radii = shape.tip_radius_m + (root_radius - shape.tip_radius_m) * (1.0 - 0.85 * t)
    drafts = [_Draft("trunk", -1, pts, radii, -1)]
    lo, hi = shape.primary_count
    k = int(rng.integers(lo, hi + 1))
    first = rng.uniform(*shape.trunk_height_m) / leader_h
    fractions = np.sort(first + (0.78 - first) * rng.uniform(0.0, 1.0, k))
    fractions[0] = first
    golden = math.radians(137.5)
    az0 = rng.uniform(0.0, 2.0 * math.pi)
    azimuths = az0 + golden * np.arange(k) + np.radians(rng.uniform(-12.0, 12.0, k))
    starts = []
    l_lo, l_hi = shape.primary_length_m
    for j, f in enumerate(fractions):
        idx = min(round(f * (n - 1)), n - 3)
        starts.append(idx)
        # Lower scaffolds longer, upper shorter (the spindle's cone).
        rank = j / max(1, k - 1)
        length = rng.uniform(l_lo, l_hi - 0.6 * rank * (l_hi - l_lo))
        elevation = math.radians(rng.uniform(15.0, 45.0))
        spts = _curved_axis(rng, pts[idx], length, float(azimuths[j]), elevation,
                            bend=math.radians(rng.uniform(-12.0, 4.0)),
                            turn=math.radians(rng.uniform(-10.0, 10.0)),
                            wiggle=math.radians(rng.uniform(1.0, 3.0)))
        r0 = radii[idx] * rng.uniform(*shape.primary_radius_ratio)
        tt = np.linspace(0.0, 1.0, len(spts))
        drafts.append(_Draft("primary", 0, spts, shape.tip_radius_m
                             + (r0 - shape.tip_radius_m) * (1.0 - tt), idx))
    return drafts, starts, np.asarray(azimuths)


def _trunk_axis(
    rng: np.random.Generator, shape: TreeShape, root_radius: float
) -> tuple[np.ndarray, np.ndarray]:
    h = rng.uniform(*shape.trunk_height_m)
    lean = math.radians(rng.uniform(shape.trunk_lean_min_deg, shape.trunk_lean_max_deg))
    lean_dir = _horizontal(rng.uniform(0.0, 2.0 * math.pi))
    bow = rng.uniform(0.0, 0.012)  # a slight bend, as trunks are rarely straight
    bow_dir = _horizontal(rng.uniform(0.0, 2.0 * math.pi))
    n = max(10, math.ceil(h / _STEP_M)) + 1
    t = np.linspace(0.0, 1.0, n)
    pts = np.zeros((n, 3))
    pts[:, 2] = h * t
    pts += (math.tan(lean) * h * t)[:, None] * lean_dir
    pts += (bow * np.sin(np.pi * t))[:, None] * bow_dir
    radii = root_radius * (1.0 - rng.uniform(0.10, 0.20) * t)
    return pts, radii


def _primary_starts(rng: np.random.Generator, shape: TreeShape, n_trunk: int) -> list[int]:
    """Trunk point indices: inner points (low to high), then one or two at the top."""
    lo, hi = shape.primary_count
    n = int(rng.integers(lo, hi + 1))
    n_top = 2 if n >= 2 and rng.random() < shape.two_at_top_probability else 1
    n_inner = n - n_top
    edges = np.linspace(0.45, 0.9, n_inner + 1)
    width = edges[1] - edges[0] if n_inner else 0.0
    fractions = edges[:-1] + width * rng.uniform(0.15, 0.85, n_inner)
    inner = [round(f * (n_trunk - 1)) for f in fractions]
    inner = [min(i, n_trunk - 2) for i in inner]
    return inner + [n_trunk - 1] * n_top


def _spread_azimuths(rng: np.random.Generator, n: int, min_sep: float) -> np.ndarray:
    spacing = 2.0 * math.pi / n
    jitter = 0.8 * max(0.0, (spacing - min_sep) / 2.0)
    az = rng.uniform(0.0, 2.0 * math.pi) + spacing * np.arange(n) + rng.uniform(-jitter, jitter, n)
    return az[rng.permutation(n)]


def _primary_axis(
    rng: np.random.Generator,
    shape: TreeShape,
    start: np.ndarray,
    trunk_radius: float,
    azimuth: float,
    leader: bool,
    copy_elevation: float | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    l_lo, l_hi = shape.primary_length_m
    e_lo, e_hi = (math.radians(a) for a in shape.primary_elevation_deg)
    bend = math.radians(rng.uniform(-14.0, 8.0))
    if leader:
        # Tall trees need a steep leader: up to 5 deg beyond the range, bending upward.
        length = rng.uniform(l_lo + 0.45 * (l_hi - l_lo), l_hi)
        e_lo, e_hi = max(e_lo, e_hi - 0.45 * (e_hi - e_lo)), e_hi + math.radians(5.0)
        bend = math.radians(rng.uniform(-4.0, 10.0))
    else:
        length = rng.uniform(l_lo + 0.1 * (l_hi - l_lo), l_hi - 0.1 * (l_hi - l_lo))
    # Open-center: long primaries rise more steeply so the crown stays within the row.
    e_lo = min(max(e_lo, math.acos(min(1.0, shape.crown_radius_max_m / length))), e_hi)
    elevation = rng.uniform(e_lo, e_hi)
    if copy_elevation is not None:  # the mirrored twin of the first primary
        elevation = copy_elevation + math.radians(rng.uniform(-4.0, 4.0))
    pts = _curved_axis(
        rng, start, length, azimuth, elevation,
        bend=bend,
        turn=math.radians(rng.uniform(-10.0, 10.0)),
        wiggle=math.radians(rng.uniform(1.0, 3.0)),
    )
    t = np.linspace(0.0, 1.0, len(pts))
    r0 = trunk_radius * rng.uniform(*shape.primary_radius_ratio)
    return pts, shape.tip_radius_m + (r0 - shape.tip_radius_m) * (1.0 - t)


def _curved_axis(
    rng: np.random.Generator,
    start: np.ndarray,
    length: float,
    azimuth: float,
    elevation: float,
    bend: float,
    turn: float,
    wiggle: float,
) -> np.ndarray:
    """A gently curved axis: elevation and azimuth drift linearly plus a slow wiggle."""
    n = max(6, math.ceil(length / _STEP_M)) + 1
    t = (np.arange(n - 1) + 0.5) / (n - 1)
    freq = rng.uniform(1.0, 2.5)
    ph = rng.uniform(0.0, 2.0 * math.pi, 2)
    el = elevation + bend * (t - 0.5) + wiggle * np.sin(2.0 * math.pi * freq * t + ph[0])
    az = azimuth + turn * (t - 0.5) + wiggle * np.sin(2.0 * math.pi * freq * t + ph[1])
    dirs = np.stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)], axis=1)
    steps = dirs * (length / (n - 1))
    return np.vstack([start, start + np.cumsum(steps, axis=0)])


def _laterals(
    rng: np.random.Generator, shape: TreeShape, primary: _Draft, parent: int
) -> list[_Draft]:
    pts, radii = primary.points, primary.radii
    n_pts = len(pts)
    length = float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum())
    step = length / (n_pts - 1)
    lo, hi = shape.lateral_count
    k = int(rng.integers(lo, hi + 1))
    if k == 0:
        return []
    edges = np.linspace(0.2, 0.85, k + 1)
    fractions = edges[:-1] + (edges[1] - edges[0]) * rng.uniform(0.15, 0.85, k)
    out = []
    for f in fractions:
        i = round(f * (n_pts - 1))
        # Keep the primary the longest path from its beginning point.
        room = min(shape.lateral_length_m[1], length - i * step - shape.lateral_tip_margin_m)
        if room < shape.lateral_length_m[0]:
            continue
        lat_len = rng.uniform(shape.lateral_length_m[0], room)
        direction = _side_direction(rng, pts[i + 1] - pts[i], (35.0, 65.0), min_z=-0.2)
        lat_pts = _curved_axis(
            rng, pts[i], lat_len, *_az_el(direction),
            bend=math.radians(rng.uniform(0.0, 15.0)), turn=math.radians(rng.uniform(-8, 8)),
            wiggle=math.radians(rng.uniform(1.0, 4.0)),
        )
        lat_r = _thin_radii(rng, shape, radii[i], len(lat_pts))
        out.append(_Draft("lateral", parent, lat_pts, lat_r, i))
    return out


def _dead_branch(
    rng: np.random.Generator,
    shape: TreeShape,
    drafts: list[_Draft],
    starts: list[int],
    azimuths: np.ndarray,
) -> _Draft:
    length = rng.uniform(*shape.dead_length_m)
    trunk = drafts[0]
    if rng.random() < 0.5:
        n = len(trunk.points)
        i = round(rng.uniform(0.2, 0.8) * (n - 1))
        # Away from the primaries' azimuths, so it reads as a separate stub.
        az = float(azimuths[0])
        for _ in range(12):
            az = rng.uniform(0.0, 2.0 * math.pi)
            gaps = np.abs((azimuths - az + math.pi) % (2.0 * math.pi) - math.pi)
            if gaps.min() > math.radians(35.0):
                break
        el = math.radians(rng.uniform(-10.0, 25.0))
        parent, start, parent_r = 0, trunk.points[i], trunk.radii[i]
    else:
        parent = 1 + int(rng.integers(0, len(starts)))
        prim = drafts[parent]
        i = round(rng.uniform(0.1, 0.35) * (len(prim.points) - 1))
        az, el = _az_el(_side_direction(rng, prim.points[i + 1] - prim.points[i], (40.0, 80.0),
                                        min_z=-0.6, max_z=0.2))
        start, parent_r = prim.points[i], prim.radii[i]
    pts = _curved_axis(rng, start, length, az, el, bend=math.radians(rng.uniform(-10.0, 0.0)),
                       turn=0.0, wiggle=math.radians(1.0))
    return _Draft("dead", parent, pts, _thin_radii(rng, shape, parent_r, len(pts)), i)


def _thin_radii(
    rng: np.random.Generator, shape: TreeShape, parent_radius: float, n: int
) -> np.ndarray:
    r_tip, r_max = shape.lateral_radius_m
    r0 = min(rng.uniform(r_tip + 0.4 * (r_max - r_tip), r_max), 0.8 * parent_radius)
    r0 = max(r0, r_tip + 0.1 * (r_max - r_tip))
    return r_tip + (r0 - r_tip) * (1.0 - np.linspace(0.0, 1.0, n))


def _side_direction(
    rng: np.random.Generator,
    tangent: np.ndarray,
    angle_deg: tuple[float, float],
    min_z: float,
    max_z: float = 1.0,
) -> np.ndarray:
    """A unit direction `angle_deg` away from `tangent` at a random roll, z within bounds."""
    t = tangent / np.linalg.norm(tangent)
    helper = np.array([0.0, 0.0, 1.0]) if abs(t[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    u = np.cross(t, helper)
    u /= np.linalg.norm(u)
    w = np.cross(t, u)
    d = t
    for _ in range(16):
        a = math.radians(rng.uniform(*angle_deg))
        phi = rng.uniform(0.0, 2.0 * math.pi)
        d = math.cos(a) * t + math.sin(a) * (math.cos(phi) * u + math.sin(phi) * w)
        if min_z <= d[2] <= max_z:
            break
    return d


def _az_el(d: np.ndarray) -> tuple[float, float]:
    return math.atan2(d[1], d[0]), math.asin(float(np.clip(d[2], -1.0, 1.0)))


def _horizontal(azimuth: float) -> np.ndarray:
    return np.array([math.cos(azimuth), math.sin(azimuth), 0.0])


def _draft_length(d: _Draft) -> float:
    return float(np.linalg.norm(np.diff(d.points, axis=0), axis=1).sum())


def _within_ranges(drafts: list[_Draft], shape: TreeShape) -> bool:
    trunk_top = float(drafts[0].points[-1, 2])
    open_center = shape.form == "open_center"
    if open_center and not shape.trunk_height_m[0] <= trunk_top <= shape.trunk_height_m[1]:
        return False
    limits = {
        "primary": shape.primary_length_m,
        "lateral": shape.lateral_length_m,
        "dead": (shape.dead_length_m[0] * 0.5, 0.4),
    }
    for d in drafts[1:]:
        lo, hi = limits[d.kind]
        if not lo <= _draft_length(d) <= hi:
            return False
    return True


def _assemble(tree_id: int, drafts: list[_Draft], root_radius: float, height: float) -> TreeModel:
    branches = tuple(
        Branch(
            id=i,
            kind=d.kind,
            parent_id=d.parent,
            polyline=d.points,
            radii=np.asarray(d.radii, dtype=float),
            start_on_parent_index=d.start_index,
        )
        for i, d in enumerate(drafts)
    )
    return TreeModel(tree_id, branches, float(root_radius), float(height))
