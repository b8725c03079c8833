"""Registration end to end on one simulated scan (`station scan --sim`'s simulator)
against its true platform transform: by the balls, and with the balls ignored (the
platform fallback and its refinement), through `station process` into
registration.json."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from benchmarks.sim_sessions import scan_tree
from benchmarks.truth_metrics import registration_error
from geometry.station_pose import view0_camera_pose
from pipeline.ball_registration import platform_transform
from pipeline.image_edge import edge_distance_px
from pipeline.reconstruction import Reconstruction, ViewInput, reconstruct
from pipeline.registration import RegistrationConfig
from station.config import capture_part, load_config
from station.processing import process_session
from station.session_loader import load_session

pytestmark = pytest.mark.slow

TREE = 1  # four cylinders in the band: trunk and three stands


@pytest.fixture(scope="module")
def session(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return scan_tree(TREE, tmp_path_factory.mktemp("sessions"), frames=4)


def _truth(session: Path) -> np.ndarray:
    truth = json.loads((session / "ground_truth.json").read_text())
    return np.array(truth["views"]["180"]["transform"])


def _reconstruct(session: Path, registration: RegistrationConfig | None = None
                 ) -> Reconstruction:
    s = load_session(session, verify_checksums=False)
    cfg = load_config(base=capture_part(s.manifest["config"]))
    views = []
    for label in sorted(s.accepted_views):
        vf = s.read_view(label)
        views.append(ViewInput(label, math.radians(vf.angle_deg), vf.depth_mm, vf.color_bgr))
    pose = view0_camera_pose(cfg.rig.camera_position_m, math.radians(cfg.rig.camera_pitch_deg))
    return reconstruct(views, s.camera_params(), pose, cfg.targets.ball_radius, cfg.fusion,
                       cfg.cleaning, registration or cfg.registration, seed=0)


def test_three_visible_balls_register_within_issue_8s_targets(session: Path) -> None:
    rec = _reconstruct(session)
    reg = rec.registrations["180"]
    assert reg.method == "balls" and reg.fallback_reason == ""
    assert len(reg.ball_pairs) == 3 and reg.triangle_misfit < 0.0005
    mean, worst = registration_error(reg.transform, _truth(session), rec.views["180"].points)
    assert mean <= 0.001 and worst <= 0.003


def test_with_the_balls_ignored_the_refined_fallback_is_near_the_truth(session: Path) -> None:
    rec = _reconstruct(session, RegistrationConfig(use_balls=False))
    reg = rec.registrations["180"]
    assert reg.method == "platform+refined"
    assert reg.refinement is not None and reg.refinement.angle_estimated
    points = rec.views["180"].points
    mean, worst = registration_error(reg.transform, _truth(session), points)
    # What the commanded rotation alone would have left, on the same points:
    nominal_points = (points - reg.transform[:3, 3]) @ reg.transform[:3, :3]
    nominal = platform_transform(math.pi)
    placed = nominal_points @ nominal[:3, :3].T + nominal[:3, 3]
    nominal_mean, _ = registration_error(nominal, _truth(session), placed)
    assert nominal_mean > 0.004
    assert mean <= 0.002 and worst <= 0.003


def test_registration_json_says_why_it_fell_back(session: Path, tmp_path: Path) -> None:
    outcome = process_session(session, tmp_path / "r", overrides=["registration.use_balls=false"])
    assert outcome.verdict_level == "check" and "fell back to the platform" in outcome.verdict
    reg = json.loads((tmp_path / "r" / "registration.json").read_text())
    view = reg["views"]["180"]
    assert view["method"] == "platform+refined"
    assert view["fallback_reason"].startswith("the balls are ignored")
    assert view["refinement"]["used"] and view["refinement"]["cylinders"] >= 2
    assert view["accuracy"].startswith("not measured")
    assert set(reg["transforms"]) == {"0", "180"}  # the contract's keys are still there


def test_each_views_points_lie_inside_its_own_picture(session: Path) -> None:
    # The pictures the flags use (pipeline.image_edge) place each view's camera as
    # registered: every point a view saw projects back into that view's depth picture.
    rec = _reconstruct(session)
    assert [p.label for p in rec.pictures] == sorted(rec.views)
    for picture in rec.pictures:
        own = edge_distance_px(rec.views[picture.label].points, picture)
        assert own.min() > -1.0  # registration error: under a pixel
        assert np.array_equal(picture.points, rec.views[picture.label].points)
