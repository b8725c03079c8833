"""The synthetic jujube tree with natural tips (test code only).

`jujube_tree()` ends its primaries at 8 mm radius, as if cut; a dormant primary tapers
to about 4-5 mm (the simulator's trees end at 5 mm), and the pruning-point flags call a
thick, little-tapered end "far end unseen". Here primaries taper to 4 mm, laterals to
3 mm, with the same axes."""

from __future__ import annotations

import numpy as np

from tests.pipeline.synthetic_tree import TrueBranch, TrueTree, jujube_tree

TIP_RADIUS = {"primary": 0.004, "lateral": 0.003}


def tapered_tree(z_scale: float = 1.0) -> TrueTree:
    branches = []
    for b in jujube_tree().branches:
        radius = b.radius
        if b.kind in TIP_RADIUS:
            radius = np.linspace(b.radius[0], TIP_RADIUS[b.kind], len(b.radius))
        branches.append(TrueBranch(b.kind, b.axis * (1.0, 1.0, z_scale), radius))
    return TrueTree(tuple(branches))
