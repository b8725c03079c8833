"""The synthetic jujube's dense clouds and their skeletons (default configuration), made
once per test process: the skeleton, pipe-model, analysis and pruning-flag tests all start
from `sample_cloud(jujube_tree(), seed, density=100_000)` (0.8 s of CPU to sample and grow
each time). The arrays are read-only, so that no test can change what the others see."""

from __future__ import annotations

from functools import cache

import numpy as np

from pipeline.space_colonization import Skeleton, grow_skeleton
from tests.pipeline.synthetic_tree import jujube_tree, sample_cloud


def _frozen(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a


@cache
def jujube_cloud(seed: int, density: float = 100_000) -> np.ndarray:
    return _frozen(sample_cloud(jujube_tree(), seed=seed, density=density))


@cache
def jujube_skeleton(seed: int, density: float = 100_000) -> Skeleton:
    skel = grow_skeleton(jujube_cloud(seed, density))
    for a in (skel.nodes, skel.parent, skel.bridged):
        if a is not None:
            _frozen(a)
    return skel
