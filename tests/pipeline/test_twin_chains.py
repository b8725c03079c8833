"""Twin chains on a thick stem (pipeline/twin_chains.py): two chains parting low on a
trunk and running up it side by side are merged into one (the straighter kept), so no
primary starts low on the trunk beside it; two branches parting at a fork are left
alone."""

from __future__ import annotations

import numpy as np

from pipeline.skeleton_analysis import analyse_skeleton
from pipeline.skeleton_analysis_config import AnalysisConfig
from pipeline.space_colonization import Skeleton
from pipeline.twin_chains import merge_twin_chains
from tests.pipeline.chain_skeleton import ChainSkeleton

RADIUS = 0.046  # hard tree 884's trunk


def _primaries_from(b: ChainSkeleton, node: int, azimuths: tuple[float, ...]) -> None:
    top = b.nodes[node]
    for az in azimuths:
        b.chain(node, top + 0.9 * np.array([np.cos(az), np.sin(az), 1.1]))


def twins_on_a_trunk() -> Skeleton:
    """As hard tree 884: a fork 10 cm up, two chains 4 cm apart up the trunk's two halves
    to 0.55 m, each going on into two primaries there."""
    b = ChainSkeleton()
    fork = b.chain(0, np.array([0.0, 0.0, 0.10]))
    for side, azimuths in ((1.0, (0.3, 1.5)), (-1.0, (3.3, 4.6))):
        low = b.chain(fork, np.array([0.02 * side, 0.0, 0.16]))
        top = b.chain(low, np.array([0.02 * side, 0.0, 0.55]))
        _primaries_from(b, top, azimuths)
    return b.skeleton(trunk_radius=RADIUS)


def _radius(skel: Skeleton) -> np.ndarray:
    return np.full(skel.size, RADIUS)


def test_twin_chains_up_a_trunk_become_one_and_the_trunk_goes_up_them() -> None:
    skel = twins_on_a_trunk()
    before = analyse_skeleton(skel)
    # the walk goes up one twin; the other's primary starts at the low fork and runs
    # 0.45 m up beside the trunk (its cut then in doubt: shared_base)
    assert max(b.trunk_run for b in before.branches) > 0.4
    merged = merge_twin_chains(skel, _radius(skel), AnalysisConfig())
    assert len(merged.merged_lengths) == 1 and 0.40 <= merged.merged_lengths[0] <= 0.50
    out = merged.skeleton
    assert np.all(out.parent[1:] < np.arange(1, out.size))  # renumbered, parents first
    assert out.size < skel.size
    after = analyse_skeleton(out)
    assert after.branches[0].length > 0.45
    primaries = [b for b in after.branches[1:] if b.kind == "primary"]
    assert len(primaries) == 4 and all(b.trunk_run == 0.0 for b in primaries)
    # the trunk runs up the kept twin, 2 cm off the axis, and no second chain beside it
    trunk = out.nodes[list(after.trunk)]
    assert np.abs(trunk[:, 0]).max() <= 0.021
    low = out.nodes[(out.nodes[:, 2] > 0.2) & (out.nodes[:, 2] < 0.5)]
    assert np.ptp(low[:, 0]) <= 0.001


def test_branches_parting_at_a_fork_are_not_twins() -> None:
    b = ChainSkeleton()
    fork = b.chain(0, np.array([0.0, 0.0, 0.6]))
    for az in (0.0, 0.0 + np.radians(180.0)):
        b.chain(fork, b.nodes[fork] + 0.9 * np.array([0.22 * np.cos(az), 0.22 * np.sin(az),
                                                      1.0]))  # 25 deg between them
    skel = b.skeleton(trunk_radius=RADIUS)
    assert merge_twin_chains(skel, _radius(skel), AnalysisConfig()).merged_lengths == ()


def test_twins_are_kept_apart_when_turned_off_or_too_far_apart() -> None:
    skel = twins_on_a_trunk()
    off = AnalysisConfig(twin_merge=False)
    assert merge_twin_chains(skel, _radius(skel), off).skeleton is skel
    thin = np.full(skel.size, 0.015)  # 4 cm apart is more than two radii of a 1.5 cm stem
    assert merge_twin_chains(skel, thin, AnalysisConfig()).merged_lengths == ()


def test_what_hung_off_a_twin_hangs_off_the_merged_chain() -> None:
    b = ChainSkeleton()
    fork = b.chain(0, np.array([0.0, 0.0, 0.10]))
    tops = []
    for side in (1.0, -1.0):
        low = b.chain(fork, np.array([0.02 * side, 0.0, 0.16]))
        mid = b.chain(low, np.array([0.02 * side, 0.0, 0.35]))
        if side > 0:  # a lateral leaves one twin 35 cm up
            b.chain(mid, b.nodes[mid] + np.array([0.3, 0.1, 0.1]))
        tops.append(b.chain(mid, np.array([0.02 * side, 0.0, 0.55])))
    for top, az in zip(tops, (0.3, 3.3), strict=True):
        _primaries_from(b, top, (az,))
    skel = b.skeleton(trunk_radius=RADIUS)
    out = merge_twin_chains(skel, _radius(skel), AnalysisConfig()).skeleton
    lateral_tip = np.argmin(np.linalg.norm(out.nodes - [0.32, 0.1, 0.45], axis=1))
    # walk the lateral down to where it joins: the kept twin, 0.3-0.4 m up
    children = out.children()
    v = int(out.parent[lateral_tip])
    while len(children[v]) < 2:
        v = int(out.parent[v])
    assert abs(abs(out.nodes[v, 0]) - 0.02) <= 0.001 and 0.3 <= out.nodes[v, 2] <= 0.4
    assert int(np.count_nonzero(out.parent < 0)) == 1
