"""Two primaries on one skeleton chain past their fork (a primary promoted at a junction):
where each begins, and whether the second is a primary at all, is unsure, so both cuts
are flagged shared_base (hard tree 47: a 0.56 m "primary" ran 13 cm up another, then
through a leaf cluster onto a third; its cut sat on the leaves, unflagged)."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.pruning_flags import SHARED_BASE, flag_pruning_points, shared_chain
from pipeline.skeleton_analysis import AnalysisConfig, analyse_skeleton
from pipeline.skeleton_fit import fit_points
from pipeline.space_colonization import Skeleton
from tests.pipeline.synthetic_tree import direction

STEP = 0.04


def _tree(shared: int) -> tuple[Skeleton, list[int], list[int]]:
    """A 0.5 m trunk; at its top a 0.9 m primary and a chain of `shared` nodes that then
    forks 60 deg apart into a 0.8 m and a 0.6 m branch. Returns the skeleton and the two
    branches' nodes past the fork."""
    nodes: list[np.ndarray] = [np.zeros(3)]
    parent = [-1]

    def line(start: int, d: np.ndarray, n: int) -> list[int]:
        out, cur = [], start
        for _ in range(n):
            nodes.append(nodes[cur] + STEP * d)
            parent.append(cur)
            cur = len(nodes) - 1
            out.append(cur)
        return out

    top = line(0, np.array([0.0, 0.0, 1.0]), 12)[-1]
    line(top, direction(0, 45), 22)
    chain = line(top, direction(180, 40), shared)
    fork = chain[-1] if chain else top
    first = line(fork, direction(180, 40), 20)
    second = line(fork, direction(120, 70), 15)
    skel = Skeleton(np.array(nodes), np.array(parent), parameters={"trunk_radius": 0.01})
    return skel, first, second


def _flags(skel: Skeleton, cfg: AnalysisConfig) -> dict[int, tuple[str, ...]]:
    st = analyse_skeleton(skel, cfg)
    points = skel.nodes + np.array([0.0, 0.0, 0.001])
    flagged = flag_pruning_points(st, skel, points, fit_points(skel, points, 0.08), 0.08,
                                  config=cfg)
    return {st.branches[p.branch_id].nodes[-1]: p.flags for p in flagged.pruning_points}


@pytest.mark.parametrize("shared", [2, 3])
def test_primaries_on_one_chain_are_flagged(shared: int) -> None:
    skel, first, second = _tree(shared)
    st = analyse_skeleton(skel)
    a = next(b for b in st.primaries if b.nodes[-1] == first[-1])
    b = next(b for b in st.primaries if b.nodes[-1] == second[-1])  # promoted at the fork
    assert shared_chain(a, st.primaries) == (shared, b.id)
    flags = _flags(skel, AnalysisConfig())
    assert SHARED_BASE in flags[first[-1]] and SHARED_BASE in flags[second[-1]]
    # Off, nothing else flags them: the chain is shorter than the 15 cm beside-run.
    off = _flags(skel, AnalysisConfig(flag_shared_chain_nodes=0))
    assert SHARED_BASE not in off[first[-1]] and SHARED_BASE not in off[second[-1]]


def test_one_shared_node_is_a_fork_pulled_out_not_a_shared_chain() -> None:
    skel, first, second = _tree(1)
    flags = _flags(skel, AnalysisConfig())
    assert SHARED_BASE not in flags[first[-1]] and SHARED_BASE not in flags[second[-1]]
