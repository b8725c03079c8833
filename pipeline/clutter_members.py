"""Skeleton parts that are not the tree's wood: members that run down to the ground.

A dormant jujube's primaries rise or spread from the trunk top and a branch never comes
back down to ground level once it has left the trunk. Space colonization grows wherever
the cloud is, so where a branch touches a trellis post or wire the skeleton crosses onto
it and runs down the post to the ground (or through weeds along it). Such a run is cut
away before the skeleton is analysed, so that no primary follows it:

- a ground node is a node within `clutter_ground_height` of the root's height and at least
  `clutter_ground_offset` from the root horizontally (the trunk's own foot is not one);
- from a ground node the path toward the root is walked while it keeps rising (it may dip
  by `clutter_descent_tolerance` for noise and a level wire); its highest node is where the
  run to the ground leaves the tree (the junction), and the junction's child on that
  path is removed with its whole subtree;
- where a removed run stands on a straight vertical member (a post: from a ground node up
  its path, straight to `clutter_line_radius` / 2 over `clutter_min_member_length`), every
  other chain that enters the post's line and stays on it (`clutter_line_fraction` of its
  subtree within `clutter_line_radius`, spanning `clutter_post_piece_length` along it) is
  removed too: the post above the point where a branch touched it. A branch crossing the
  line goes on past it and is kept;
- wood the skeleton reached through the clutter (a branch's far part grown from the post
  it touches) is put back, hung from the nearest kept node (`_rescue_wood`).

A run is cut only from a junction above ground level (along the ground from the trunk's
foot is weeds, not a descent) and never when it would take trunk nodes (the trunk as the
analysis finds it): that removal is not made and the caller gets it as a doubt. Pure.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.line_fit import fit_line, line_distances
from pipeline.skeleton_analysis import AnalysisConfig, trunk_nodes
from pipeline.skeleton_errors import NoTrunkError
from pipeline.space_colonization import Skeleton, child_lists


@dataclass(frozen=True)
class ClutterCut:
    skeleton: Skeleton  # without the removed members (nodes re-indexed, parents first kept)
    junctions: tuple[int, ...]  # nodes of the new skeleton where a member was cut away
    removed_nodes: int
    removed_length: float  # m, summed edge length removed
    kept_doubts: tuple[str, ...] = ()  # removals not made, in words


def _subtree(children: list[list[int]], start: int) -> list[int]:
    out, stack = [], [start]
    while stack:
        v = stack.pop()
        out.append(v)
        stack.extend(children[v])
    return out


def _edge_length(nodes: np.ndarray, parent: np.ndarray, vs: list[int]) -> float:
    vs_arr = np.asarray([v for v in vs if parent[v] >= 0], dtype=np.int64)
    if len(vs_arr) == 0:
        return 0.0
    return float(np.linalg.norm(nodes[vs_arr] - nodes[parent[vs_arr]], axis=1).sum())


def _junction(nodes: np.ndarray, parent: np.ndarray, ground: int,
              tolerance: float) -> tuple[int, int] | None:
    """(junction, its child toward the ground node) for the run from `ground` up to the
    highest node reached while the path toward the root keeps rising; None when the
    ground node hangs straight from the root."""
    path = [ground]
    top, z_top = 0, float(nodes[ground, 2])
    while parent[path[-1]] >= 0:
        v = int(parent[path[-1]])
        z = float(nodes[v, 2])
        if z < z_top - tolerance:
            break
        path.append(v)
        if z > z_top:
            top, z_top = len(path) - 1, z
    if top == 0 or parent[path[top]] < 0:
        return None
    return path[top], path[top - 1]


def _postfit_line(nodes: np.ndarray, parent: np.ndarray, ground: int,
               cfg: AnalysisConfig) -> tuple[np.ndarray, np.ndarray] | None:
    """The line of the post a ground node stands on: from the ground node up its path
    while every node stays within clutter_line_radius / 2 of the line fitted so far; None
    when that straight part is shorter than clutter_min_member_length or leans more than
    clutter_post_max_tilt_rad from vertical (a post stands; wood leaving the ground there
    would be another tree)."""
    path = [ground]
    while parent[path[-1]] >= 0:
        path.append(int(parent[path[-1]]))
    kept = path[:3]
    for v in path[3:]:
        centre, axis, _ = fit_line(nodes[[*kept, v]])
        if float(line_distances(nodes[[*kept, v]], centre, axis).max()) > \
                cfg.clutter_line_radius / 2:
            break
        kept.append(v)
    if len(kept) < 3:
        return None
    centre, axis, _ = fit_line(nodes[kept])
    if float(np.ptp(nodes[kept] @ axis)) < cfg.clutter_min_member_length:
        return None
    if abs(float(axis[2])) < np.cos(cfg.clutter_post_max_tilt_rad):
        return None
    return centre, axis


def _post_lines(nodes: np.ndarray, parent: np.ndarray, ground: np.ndarray,
                removed: np.ndarray, cfg: AnalysisConfig) -> list[tuple[np.ndarray, np.ndarray]]:
    """One line per post the removed runs stand on, through the centre of the removed
    nodes around it (the skeleton grows up each face a camera sees, a few cm apart)."""
    lines: list[tuple[np.ndarray, np.ndarray]] = []
    for g in (int(v) for v in ground if removed[v]):
        line = _postfit_line(nodes, parent, g, cfg)
        if line is None:
            continue
        centre, axis = line
        if any(float(line_distances(centre[None], c, a)[0]) <= cfg.clutter_line_radius
               for c, a in lines):
            continue  # the same post
        foot = removed & (line_distances(nodes, centre, axis) <= cfg.clutter_line_radius)
        if foot.sum() >= 4:  # refit on every face's chain: the axis of the post itself
            centre, axis, _ = fit_line(nodes[foot])
        lines.append(_follow_post(nodes, parent, centre, axis, cfg))
    return lines


def _post_part(nodes: np.ndarray, parent: np.ndarray, children: list[list[int]],
               side: list[int], distance: np.ndarray, cfg: AnalysisConfig) -> list[int]:
    """What of a subtree on a post's line is the post: all of it, unless a branch in it
    leaves the post (reaches twice clutter_line_radius from the line over at least
    clutter_rescue_min_length): the branch touching the post goes on beyond it, and its
    far part (with the path to it) is kept while the chains webbed over the post around
    it go (hard tree 4: the post's top, 1.1 m above the contact, stayed whole because a
    branch's far part hung from it)."""
    in_side = np.zeros(len(nodes), dtype=bool)
    in_side[side] = True
    far = in_side & (distance > 2.0 * cfg.clutter_line_radius)
    if _edge_length(nodes, parent, list(np.flatnonzero(far))) < cfg.clutter_rescue_min_length:
        return side
    keep = np.zeros(len(nodes), dtype=bool)
    for u in np.flatnonzero(far):  # the far part, its subtree and the path down to it
        keep[_subtree(children, int(u))] = True
        w = int(parent[u])
        while w >= 0 and in_side[w] and not keep[w]:
            keep[w] = True
            w = int(parent[w])
    return [u for u in side if not keep[u]]


def _runs_along(nodes: np.ndarray, parent: np.ndarray, axis: np.ndarray,
                max_angle: float) -> np.ndarray:
    """Per node: its edge from its parent runs within max_angle of the line's axis (a
    post's chains run up it; a branch touching the post crosses at its own angle)."""
    edge = nodes - nodes[np.maximum(parent, 0)]
    edge_len = np.maximum(np.linalg.norm(edge, axis=1), 1e-12)
    return (parent >= 0) & (np.abs(edge @ axis) / edge_len >= np.cos(max_angle))


def _follow_post(nodes: np.ndarray, parent: np.ndarray, centre: np.ndarray, axis: np.ndarray,
                 cfg: AnalysisConfig, rounds: int = 10) -> tuple[np.ndarray, np.ndarray]:
    """The post's line refitted through the chains along it, up its whole height, until
    they stop changing. The foot alone can tilt the line: its chains grow up whichever
    faces the camera saw, at heights that differ from face to face (hard tree 4: a 10 cm
    post's foot line leaned 7 degrees and ran 14 cm off the post at its top, so the post
    above the contact stayed in the skeleton). Only nodes near the line whose edge runs
    along it (within clutter_post_max_tilt_rad) count: a branch touching the post crosses
    it at its own angle and must not pull the line off the post. Kept only while the line
    stays within clutter_post_max_tilt_rad of vertical; otherwise the foot's line."""
    line = (centre, axis)

    def on_line(c: np.ndarray, a: np.ndarray) -> np.ndarray:
        return (_runs_along(nodes, parent, a, cfg.clutter_post_max_tilt_rad)
                & (line_distances(nodes, c, a) <= cfg.clutter_line_radius))

    near = on_line(centre, axis)
    for _ in range(rounds):
        if near.sum() < 3:
            break
        c, a, _ = fit_line(nodes[near])
        if abs(float(a[2])) < np.cos(cfg.clutter_post_max_tilt_rad):
            break
        line = (c, a)
        new = on_line(c, a)
        if (new == near).all():
            break
        near = new
    return line


def _rescue_wood(nodes: np.ndarray, parent: np.ndarray, children: list[list[int]],
                 order: list[int], removed: np.ndarray, descent: np.ndarray,
                 lines: list[tuple[np.ndarray, np.ndarray]], junctions: list[int],
                 cfg: AnalysisConfig) -> np.ndarray:
    """Wood the skeleton reached through the clutter: a branch touching a post goes on
    beyond it, and space colonization may have grown that far part from the post. A
    removed chain that grew out of clutter (its parent on a path down to a ground node, or
    near a post's line and running along it), is not clutter itself, is at least
    `clutter_rescue_min_length` long and leaves the post (reaches twice
    `clutter_line_radius` from its line: chains across a post's faces never do) is put
    back, hung from the nearest kept node if one is within `clutter_reattach_distance`
    (that node becomes a junction: the branch's course there is unsure). A chain hanging
    from the kept tree (the path to the post, a wire) stays removed. `parent` and
    `removed` are changed in place; the new parents are returned."""
    clutter = removed & descent
    post_distance = np.full(len(nodes), np.inf)
    for centre, axis in lines:
        line_distance = line_distances(nodes, centre, axis)
        post_distance = np.minimum(post_distance, line_distance)
        near = line_distance <= cfg.clutter_line_radius
        # On the post: near its line and running along it (a branch touching the post is
        # as near, but crosses the line at its own angle).
        along = _runs_along(nodes, parent, axis, cfg.clutter_post_max_tilt_rad)
        clutter |= removed & along & near
    for v in order:
        p = int(parent[v])
        if not removed[v] or clutter[v] or p < 0 or not clutter[p]:
            continue
        part, stack = [], [v]
        while stack:  # the connected non-clutter part grown from v
            u = stack.pop()
            part.append(u)
            stack.extend(k for k in children[u] if removed[k] and not clutter[k])
        if _edge_length(nodes, parent, part[1:]) < cfg.clutter_rescue_min_length:
            continue
        if float(post_distance[part].max()) < 2.0 * cfg.clutter_line_radius:
            continue  # it stays on the post (a chain across its faces)
        kept = np.flatnonzero(~removed)
        d = np.linalg.norm(nodes[kept] - nodes[v], axis=1)
        if len(kept) == 0 or float(d.min()) > cfg.clutter_reattach_distance:
            continue
        anchor = int(kept[int(np.argmin(d))])
        parent[v] = anchor
        removed[part] = False
        junctions.append(anchor)
    return parent


def _beside_posts(nodes: np.ndarray, removed: np.ndarray,
                  lines: list[tuple[np.ndarray, np.ndarray]], cfg: AnalysisConfig) -> list[int]:
    """Kept nodes within twice clutter_line_radius of a removed post, along the height the
    post was removed over: a branch that touched the post may have gone on along chains
    the removal took, so a primary passing here is unsure of its course (held-out hard
    tree 63: once the post's top was removed, the primary's path turned into a lateral
    beside the post, away from the junction where the post was cut off)."""
    out: list[int] = []
    for centre, axis in lines:
        distance = line_distances(nodes, centre, axis)
        on_post = removed & (distance <= cfg.clutter_line_radius)
        if not on_post.any():
            continue
        along = (nodes - centre) @ axis
        low, high = float(along[on_post].min()), float(along[on_post].max())
        beside = (~removed & (distance <= 2.0 * cfg.clutter_line_radius)
                  & (along >= low - cfg.clutter_line_radius)
                  & (along <= high + cfg.clutter_line_radius))
        out.extend(int(v) for v in np.flatnonzero(beside))
    return out


def _breadth_first(children: list[list[int]], root: int) -> list[int]:
    order, i = [root], 0
    while i < len(order):
        order.extend(children[order[i]])
        i += 1
    return order


def cut_ground_members(skeleton: Skeleton, cfg: AnalysisConfig) -> ClutterCut:
    """The skeleton without the members that run down to the ground (module docstring)."""
    nodes, parent = skeleton.nodes, skeleton.parent
    if skeleton.size < 2 or cfg.clutter_ground_height <= 0 or len(skeleton.roots) == 0:
        return ClutterCut(skeleton, (), 0, 0.0)
    root = int(skeleton.roots[np.argmin(nodes[skeleton.roots, 2])])
    children = child_lists(parent)
    try:
        trunk = trunk_nodes(skeleton, cfg)
    except NoTrunkError:
        return ClutterCut(skeleton, (), 0, 0.0)  # the analysis says why
    on_trunk = np.zeros(skeleton.size, dtype=bool)
    on_trunk[list(trunk)] = True
    height = nodes[:, 2] - nodes[root, 2]
    offset = np.linalg.norm(nodes[:, :2] - nodes[root, :2], axis=1)
    ground = np.flatnonzero((height < cfg.clutter_ground_height)
                            & (offset >= cfg.clutter_ground_offset))
    removed = np.zeros(skeleton.size, dtype=bool)
    junctions: list[int] = []
    doubts: list[str] = []
    # Farthest first (deterministic); ground nodes already removed with a run are skipped.
    for g in (int(v) for v in ground[np.argsort(-offset[ground], kind="stable")]):
        if removed[g]:
            continue
        found = _junction(nodes, parent, g, cfg.clutter_descent_tolerance)
        if found is None:
            continue
        junction, child = found
        if height[junction] < cfg.clutter_ground_height:
            continue  # along the ground from the trunk's foot (weeds): not a descent
        take = [v for v in _subtree(children, child) if not removed[v]]
        if on_trunk[take].any():
            doubts.append(f"a skeleton part running down to the ground from "
                          f"{height[junction]:.2f} m holds the trunk: kept")
            continue
        removed[take] = True
        junctions.append(junction)
    order = _breadth_first(children, root)
    lines = _post_lines(nodes, parent, ground, removed, cfg)
    for centre, axis in lines:
        # The rest of the post: from the root outward, the first node near the post's line
        # whose subtree stays on it over a post's length; a branch crossing the line goes
        # on past it (its subtree leaves the line) and is kept.
        distance = line_distances(nodes, centre, axis)
        near = distance <= cfg.clutter_line_radius
        for v in (u for u in order if near[u] and not removed[u] and parent[u] >= 0):
            side = [u for u in _subtree(children, v) if not removed[u]]
            if near[side].mean() < cfg.clutter_line_fraction or \
                    float(np.ptp(nodes[side] @ axis)) < cfg.clutter_post_piece_length:
                continue
            if on_trunk[side].any():
                continue
            take = _post_part(nodes, parent, children, side, distance, cfg)
            removed[take] = True
            junctions.extend({int(parent[u]) for u in take if not removed[parent[u]]})
    descent = np.zeros(skeleton.size, dtype=bool)  # the paths from each junction down
    for g in (int(v) for v in ground if removed[v]):
        v = g
        while v >= 0 and removed[v] and not descent[v]:
            descent[v] = True
            v = int(parent[v])
    parent = _rescue_wood(nodes, parent.copy(), children, order, removed, descent,
                          lines, junctions, cfg)
    junctions.extend(_beside_posts(nodes, removed, lines, cfg))
    if not removed.any():
        return ClutterCut(skeleton, (), 0, 0.0, tuple(doubts))
    cut, new_index = skeleton.without(removed, parent)
    removed_length = _edge_length(nodes, parent, list(np.flatnonzero(removed)))
    return ClutterCut(cut, tuple(sorted({int(new_index[j]) for j in junctions
                                         if new_index[j] >= 0})),
                      int(removed.sum()), removed_length, tuple(doubts))
