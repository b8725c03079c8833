"""The benchmark's truth metrics on small hand-made cases with known answers."""

from __future__ import annotations

import numpy as np
import pytest

from benchmarks.truth_metrics import (
    cut_records,
    reference_skeleton_score,
    view_registration_error,
    wood_score,
)


def _line(a, b, n: int) -> list[list[float]]:
    return np.linspace(a, b, n).tolist()


def _truth() -> dict:
    """A vertical trunk 0-0.5 m (radius 5 cm) and one horizontal primary 0.9 m along +x
    from its top (radius 1 cm); the true cut at 2/3 of the primary."""
    trunk = {"id": 0, "kind": "trunk", "polyline": _line([0, 0, 0], [0, 0, 0.5], 26),
             "radii": [0.05] * 26}
    prim = {"id": 1, "kind": "primary", "polyline": _line([0, 0, 0.5], [0.9, 0, 0.5], 46),
            "radii": [0.01] * 46}
    return {"branches": [trunk, prim],
            "pruning_points": [{"position": [0.6, 0.0, 0.5]}]}


def _cylinder(z0: float, z1: float, r: float, n: int = 2000) -> np.ndarray:
    rng = np.random.default_rng(0)
    phi = rng.uniform(0, 2 * np.pi, n)
    return np.stack([r * np.cos(phi), r * np.sin(phi), rng.uniform(z0, z1, n)], axis=1)


def _skeleton(points: list[list[float]]) -> dict:
    return {"nodes": points, "parent": [-1, *range(len(points) - 1)]}


def test_completeness_counts_only_seen_wood_and_allows_for_the_radius() -> None:
    truth = _truth()
    wood = _cylinder(0.0, 0.5, 0.05)  # the trunk's surface, 5 cm from its axis
    clutter = np.random.default_rng(1).uniform(1.0, 2.0, (500, 3))  # not wood
    cloud = np.vstack([wood, clutter])
    full = wood_score(truth, cloud, _skeleton(_line([0, 0, 0], [0, 0, 0.5], 11)))
    assert full.seen_wood_points == len(wood)
    assert full.completeness == pytest.approx(1.0)
    assert full.precision == pytest.approx(1.0)
    half = wood_score(truth, cloud, _skeleton(_line([0, 0, 0], [0, 0, 0.25], 6)))
    # Covered: z up to 0.25 + 3 cm of the 0.5 m seen (the axis is within 3 cm there).
    assert half.completeness == pytest.approx(0.28 / 0.5, abs=0.03)


def test_skeleton_precision_drops_for_a_skeleton_off_the_wood() -> None:
    truth = _truth()
    cloud = _cylinder(0.0, 0.5, 0.05)
    # 0.5 m on the trunk axis, then 0.5 m out into the air along -y.
    skel = _skeleton(_line([0, 0, 0], [0, 0, 0.5], 11) + _line([0, -0.05, 0.5],
                                                               [0, -0.5, 0.5], 10))
    score = wood_score(truth, cloud, skel)
    # Within 3 cm of the wood surface: the trunk part and about 3 cm of the air part
    # beyond the primary's surface (1 cm radius) and the trunk's top.
    assert 0.45 <= score.precision <= 0.62


def test_cut_records_along_error_distance_and_flags() -> None:
    truth = _truth()
    primary = {"id": 7, "kind": "primary", "polyline": _line([0, 0, 0.5], [0.88, 0, 0.5], 45)}
    pruning = {"branches": [primary], "points": [
        {"branch_id": 7, "position": [0.6, 0.0, 0.5]},
        {"branch_id": 7, "position": [0.45, 0.0, 0.5], "flags": ["gap_bridged"]},
        {"branch_id": 99, "position": [0.0, 0.3, 1.2]},
    ]}
    rec = cut_records(truth, pruning)
    assert [r.on_primary for r in rec] == [True, True, False]
    assert rec[0].along_error == pytest.approx(0.0, abs=1e-9)
    assert rec[1].along_error == pytest.approx(0.15, abs=1e-9)
    assert rec[2].along_error is None  # its branch matches no true primary
    assert [r.flagged for r in rec] == [False, True, False]
    assert rec[1].cut_distance == pytest.approx(0.15)
    assert rec[2].cut_distance == pytest.approx(np.linalg.norm([0.6, -0.3, -0.7]))


def test_registration_error_of_a_known_offset_and_rotation() -> None:
    rng = np.random.default_rng(2)
    pts = rng.uniform(-1, 1, (100, 3))
    true = np.eye(4)
    est = np.eye(4)
    est[:3, 3] = [0.01, 0.0, 0.0]  # 1 cm off everywhere
    placed = pts + est[:3, 3]
    mean, worst = view_registration_error(est, true, placed)
    assert mean == pytest.approx(0.01) and worst == pytest.approx(0.01)
    angle = np.radians(0.5)  # a rotation about z: error grows with the distance from it
    est = np.eye(4)
    est[:2, :2] = [[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]]
    placed = pts @ est[:3, :3].T
    mean, worst = view_registration_error(est, true, placed)
    radial = np.hypot(pts[:, 0], pts[:, 1])
    assert worst == pytest.approx(2 * np.sin(angle / 2) * radial.max(), rel=1e-6)
    assert view_registration_error(est, true, np.zeros((0, 3))) == (0.0, 0.0)


def test_reference_skeleton_score_uses_the_seen_part_of_the_reference() -> None:
    ref = np.array(_line([0, 0, 0], [0, 0, 2.0], 401))
    cloud = _cylinder(0.0, 1.0, 0.02)  # only the lower metre was scanned
    skel = _skeleton(_line([0, 0, 0], [0, 0, 1.0], 21))
    completeness, precision, seen = reference_skeleton_score(ref, cloud, skel)
    # 0-1.0 m, plus sqrt(5^2 - 2^2) = 4.6 cm above the top (the cloud lies 2 cm out).
    assert seen == pytest.approx(1 + 1.0458 / 0.005, abs=1.5)
    assert completeness >= 0.97 and precision == pytest.approx(1.0)
    wrong = _skeleton(_line([0.5, 0, 0], [0.5, 0, 1.0], 21))
    completeness, precision, _ = reference_skeleton_score(ref, cloud, wrong)
    assert completeness == 0.0 and precision == 0.0
