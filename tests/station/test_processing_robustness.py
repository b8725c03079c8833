"""Bad sessions and bad views: a clear error or a stated fallback, never a traceback."""

import math
import shutil
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from geometry.station_pose import view0_camera_pose
from pipeline.burst_fusion import FusionConfig
from pipeline.cleaning import CleaningConfig
from pipeline.errors import ReconstructionError
from pipeline.reconstruction import ViewInput, reconstruct
from pipeline.registration import RegistrationConfig
from station.cli import exit_codes
from station.cli.app import app
from station.processing import process_session
from station.session_loader import load_session

runner = CliRunner()


def _views(session: Path) -> tuple[list[ViewInput], object]:
    s = load_session(session)
    views = []
    for label in ("000", "180"):
        vf = s.read_view(label)
        views.append(ViewInput(label, math.radians(vf.angle_deg), vf.depth_mm.copy(),
                               vf.color_bgr))
    return views, s.camera_params()


def _reconstruct(views: list[ViewInput], params: object) -> object:
    return reconstruct(views, params, view0_camera_pose((0.0, -2.0, 0.9), 0.0), 0.08,
                       FusionConfig(), CleaningConfig(), RegistrationConfig())


def test_nan_and_inf_depth_are_no_data(sim_session_12: Path) -> None:
    views, params = _views(sim_session_12)
    views[1].depth_frames_mm[:, ::7, ::5] = np.nan
    views[1].depth_frames_mm[:, 3::11, ::3] = np.inf
    rec = _reconstruct(views, params)
    assert np.isfinite(rec.points).all()
    assert rec.registrations["180"].method.startswith("balls")


def test_an_all_invalid_view_is_named(sim_session_12: Path) -> None:
    views, params = _views(sim_session_12)
    views[1].depth_frames_mm[:] = 0.0
    with pytest.raises(ReconstructionError, match="view 180 has no valid depth"):
        _reconstruct(views, params)


def test_without_balls_registration_falls_back_and_says_so(sim_session_12: Path,
                                                           tmp_path: Path) -> None:
    # Balls of the wrong size are not balls: the platform's rotation is the fallback.
    outcome = process_session(sim_session_12, tmp_path / "r",
                              overrides=["targets.ball_radius=0.05"])
    assert outcome.registration.startswith("platform")
    assert outcome.verdict_level == "check"
    assert "fell back to the platform" in outcome.verdict
    assert any("platform" in n for n in outcome.notes)


def test_a_tree_outside_the_box(sim_session_12: Path, tmp_path: Path) -> None:
    result = runner.invoke(app, ["process", str(sim_session_12), "--out", str(tmp_path / "r"),
                                 "--set", "cleaning.box_min=[3.0, 3.0, 0.0]",
                                 "--set", "cleaning.box_max=[4.0, 4.0, 1.0]"])
    assert result.exit_code == exit_codes.BAD_INPUT
    assert "inside the pass-through box" in result.stderr
    assert "Traceback" not in result.output


def test_missing_and_damaged_frame_files(sim_session_12: Path, tmp_path: Path) -> None:
    broken = tmp_path / "s"
    shutil.copytree(sim_session_12, broken, ignore=shutil.ignore_patterns("results"))
    victim = broken / "views" / "000" / "a1_f01_depth.png"
    victim.unlink()
    result = runner.invoke(app, ["process", str(broken)])
    assert result.exit_code == exit_codes.BAD_INPUT
    assert "a1_f01_depth.png is missing" in result.stderr
    assert not (broken / "results").exists()


def test_views_built_on_two_threads_give_the_same_reconstruction(sim_session_12: Path) -> None:
    views, params = _views(sim_session_12)
    pose = view0_camera_pose((0.0, -2.0, 0.9), 0.0)
    one, two = (reconstruct(views, params, pose, 0.08, FusionConfig(), CleaningConfig(),
                            RegistrationConfig(), threads=n) for n in (1, 2))
    assert np.array_equal(one.points, two.points) and np.array_equal(one.colors, two.colors)
    for label in ("000", "180"):
        assert one.views[label].counts == two.views[label].counts
        assert np.array_equal(one.views[label].transform, two.views[label].transform)
    assert set(two.timings_s) == set(one.timings_s)


def test_on_two_threads_the_first_failing_view_is_named(sim_session_12: Path) -> None:
    views, params = _views(sim_session_12)
    views[0].depth_frames_mm[:] = 0.0
    views[1].depth_frames_mm[:] = 0.0
    with pytest.raises(ReconstructionError, match="view 000 has no valid depth"):
        reconstruct(views, params, view0_camera_pose((0.0, -2.0, 0.9), 0.0), 0.08,
                    FusionConfig(), CleaningConfig(), RegistrationConfig(), threads=2)
