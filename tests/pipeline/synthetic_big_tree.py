"""A large tree for the parameter-scaling tests (test code only): a 26 cm trunk of 3 m
(the issue's 22 m tree) and four scaffold limbs with second-order branches, sampled at
the 2-2.5 cm spacing of a terrestrial laser scan of such a tree (WoodSKE's clouds)."""

from __future__ import annotations

import numpy as np

from tests.pipeline.synthetic_tree import TrueTree, _branch, _curved_axis


def thick_tree() -> TrueTree:
    trunk_axis = np.array([[0.0, 0.0, 0.0], [0.02, 0.0, 1.0], [0.03, 0.02, 2.0],
                           [0.03, 0.03, 3.0]])
    trunk = _branch("trunk", trunk_axis, 0.26, 0.20)
    branches = [trunk]
    for az, el, length, r0 in [(20.0, 45.0, 3.0, 0.12), (110.0, 50.0, 2.6, 0.11),
                               (200.0, 40.0, 3.2, 0.12), (290.0, 55.0, 2.8, 0.10)]:
        limb = _branch("primary", _curved_axis(trunk_axis[-1], az, el, length, 10.0),
                       r0, 0.04)
        branches.append(limb)
        for frac, daz, del_, sub_len in [(0.4, 50.0, 0.0, 1.2), (0.7, -60.0, 10.0, 0.9)]:
            start = limb.point_at(frac * limb.length)
            branches.append(_branch("lateral", _curved_axis(start, az + daz, el + del_,
                                                            sub_len, 0.0, n=6),
                                    0.05, 0.02))
    return TrueTree(tuple(branches))
