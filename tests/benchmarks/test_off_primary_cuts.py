"""The off-primary classifier on a hand-made truth with known answers."""

from __future__ import annotations

import numpy as np

from benchmarks.off_primary_cuts import classify_cut, path_owners


def _line(a, b, n: int) -> list[list[float]]:
    return np.linspace(a, b, n).tolist()


def _truth() -> dict:
    """Trunk 0-0.5 m (radius 5 cm), a primary 0.9 m along +x from its top (1 cm), a
    lateral 0.3 m along +y from 0.4 m out on it (5 mm)."""
    return {"branches": [
        {"id": 0, "kind": "trunk", "polyline": _line([0, 0, 0], [0, 0, 0.5], 26),
         "radii": [0.05] * 26},
        {"id": 1, "kind": "primary", "polyline": _line([0, 0, 0.5], [0.9, 0, 0.5], 46),
         "radii": [0.01] * 46},
        {"id": 2, "kind": "lateral", "polyline": _line([0.4, 0, 0.5], [0.4, 0.3, 0.5], 16),
         "radii": [0.005] * 16},
    ]}


def test_a_cut_on_the_lateral_a_leaf_cluster_and_beside_the_primary() -> None:
    truth = _truth()
    leaves = {"gap_leaves": np.array([[0.7, 0.0, 0.6]])}
    label, d = classify_cut(np.array([0.4, 0.2, 0.5]), truth, leaves)
    assert label == "lateral" and d < 0.0  # on its axis: inside the wood
    label, d = classify_cut(np.array([0.7, 0.0, 0.59]), truth, leaves)
    assert label == "gap_leaves" and abs(d - 0.01) < 1e-9
    label, d = classify_cut(np.array([0.8, 0.0, 0.53]), truth, leaves)
    assert label == "beside primary" and abs(d - 0.02) < 1e-9


def test_a_path_turning_from_the_primary_into_the_lateral() -> None:
    path = np.array(_line([0.1, 0, 0.5], [0.4, 0, 0.5], 4)
                    + _line([0.4, 0.1, 0.5], [0.4, 0.3, 0.5], 3) + [[0.4, 0.5, 0.5]])
    assert path_owners(path, _truth()) == "b1x4 b2x3 xx1"
