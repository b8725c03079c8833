"""A whole simulated scan: the real controller, GRBL driver and pyserial on the emulator's
pseudo-terminal, the simulated Kinect, the session store; checked against the truth."""

import json
import math
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from station.cli import exit_codes
from station.cli.app import app
from station.session_loader import load_session
from tests.sim_speed import quick_scan_options

FAST = quick_scan_options(3)
runner = CliRunner()


def _scan(tmp_path: Path, *extra: str) -> tuple[int, str, str]:
    result = runner.invoke(
        app, ["scan", "--tree", "12", "--sim", "--no-process", "--sessions", str(tmp_path),
              *FAST, *extra],
    )
    return result.exit_code, result.stdout, result.stderr


@pytest.fixture(scope="module")
def scanned(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("sessions")
    code, out, err = _scan(root)
    assert code == 0, err
    return Path(out.strip().splitlines()[-1])


def test_session_path_is_the_last_line_of_stdout(scanned: Path) -> None:
    assert scanned.is_dir() and scanned.parent.name == "tree-0012"


def test_manifest_is_valid_and_complete(scanned: Path) -> None:
    session = load_session(scanned, verify_checksums=True)
    m = session.manifest
    assert m["status"] == "complete" and m["runs"][-1]["outcome"] == "complete"
    assert m["simulated"] is True
    assert m["devices"]["platform"]["firmware"].startswith("1.1")
    assert m["devices"]["camera"]["serial"]
    assert m["config"]["scan"]["burst_frames"] == 3
    assert set(m["views"]) == {"000", "180"}
    for view in m["views"].values():
        assert view["accepted"] and all(c["passed"] for c in view["checks"])


def test_frames_have_the_sensor_shapes_and_types(scanned: Path) -> None:
    view = load_session(scanned).read_view("180")
    assert view.depth_mm.shape == (3, 424, 512) and view.depth_mm.dtype == np.float32
    assert view.ir.shape == (3, 424, 512)
    assert view.color_bgr.shape == (1080, 1920, 3) and view.color_bgr.dtype == np.uint8
    valid = view.depth_mm[view.depth_mm > 0]
    assert valid.min() >= 500 and valid.max() <= 4500
    assert not np.array_equal(view.depth_mm[0], view.depth_mm[1])  # independent noise


def test_angles_agree_with_the_ground_truth(scanned: Path) -> None:
    m = load_session(scanned).manifest
    truth = json.loads((scanned / "ground_truth.json").read_text())
    for label, view in m["views"].items():
        true = truth["views"][label]["true_angle_deg"]
        # The firmware reports the commanded angle (to a step); the true angle differs by
        # the platform's hidden error: at most ~0.5 deg, and none at home.
        assert abs(view["reported_angle_deg"] - view["commanded_angle_deg"]) < 0.12
        assert abs(true - view["commanded_angle_deg"]) <= 0.55
        t = np.array(truth["views"][label]["transform"])
        assert math.isclose(math.degrees(math.atan2(t[1, 0], t[0, 0])) % 360, true % 360,
                            abs_tol=1e-6)
    assert truth["views"]["000"]["true_angle_deg"] == pytest.approx(0.0, abs=1e-9)
    assert abs(truth["views"]["180"]["true_angle_deg"] - 180.0) > 0.05  # a real error
    assert len(truth["balls"]) == 3 and len(truth["pruning_points"]) >= 3


def test_same_tree_same_scene(tmp_path: Path, scanned: Path) -> None:
    code, out, _ = _scan(tmp_path)
    assert code == 0
    again = json.loads((Path(out.strip().splitlines()[-1]) / "ground_truth.json").read_text())
    first = json.loads((scanned / "ground_truth.json").read_text())
    assert again["branches"] == first["branches"]
    assert again["views"]["180"]["transform"] == first["views"]["180"]["transform"]


def test_sessions_lists_the_scan(scanned: Path) -> None:
    result = runner.invoke(app, ["sessions", "--sessions", str(scanned.parents[1])])
    assert result.exit_code == 0
    assert "complete" in result.stdout and "2/2" in result.stdout


def test_doctor_sim_checks_the_simulated_pair() -> None:
    result = runner.invoke(app, ["doctor", "--sim"])
    assert result.exit_code == 0, result.output
    assert "simulated platform" in result.stdout and "simulated Kinect" in result.stdout


def test_a_view_that_fails_its_checks_ends_incomplete_then_resumes(tmp_path: Path) -> None:
    # An impossible depth requirement: every burst fails, the scan ends incomplete.
    code, out, err = _scan(tmp_path, "--set", "scan.min_valid_depth_fraction=0.99",
                           "--set", "scan.capture_retries=0")
    assert code == exit_codes.SCAN_INCOMPLETE
    session = Path(out.strip().splitlines()[-1])
    assert "failed their checks" in err
    m = load_session(session).manifest
    assert m["status"] == "incomplete" and m["views"]["000"]["accepted"] is False
    # Resume with a sane requirement captures both views (none was accepted).
    result = runner.invoke(app, ["scan", "--resume", str(session), "--sim", "--no-process",
                                 "--set", "scan.min_valid_depth_fraction=0.15"])
    assert result.exit_code == 0, result.stderr
    m = load_session(session).manifest
    assert m["status"] == "complete"
    assert [r["outcome"] for r in m["runs"]] == ["failed", "complete"]
    assert m["views"]["000"]["attempt"] == 2  # the failed burst's files are kept
    assert (session / "views" / "000" / "a1_f00_depth.png").is_file()


def test_scene_from_a_mesh_file(tmp_path: Path) -> None:
    """--scene renders any triangle mesh in the station frame (here: ground, a trunk-like
    cylinder and three balls); the session's truth then has no branches."""
    import open3d as o3d

    parts = [o3d.geometry.TriangleMesh.create_box(4.0, 4.0, 0.01).translate((-2, -2, -0.01)),
             o3d.geometry.TriangleMesh.create_cylinder(0.04, 1.5).translate((0, 0, 0.75))]
    for centre in ((0.9, 0.1, 0.8), (-0.85, 0.3, 0.6), (0.7, -0.5, 1.0)):
        parts.append(o3d.geometry.TriangleMesh.create_sphere(0.08).translate(centre))
    mesh = parts[0]
    for p in parts[1:]:
        mesh += p
    path = tmp_path / "scene.ply"
    o3d.io.write_triangle_mesh(str(path), mesh)
    code, out, err = _scan(tmp_path / "s", "--scene", str(path))
    assert code == 0, err
    session = Path(out.strip().splitlines()[-1])
    m = load_session(session).manifest
    assert m["simulation"]["sim_scene"] == str(path)
    truth = json.loads((session / "ground_truth.json").read_text())
    assert truth["branches"] == [] and set(truth["views"]) == {"000", "180"}
    depth = load_session(session).read_view("000").depth_mm
    assert (depth > 0).mean() > 0.2  # the ground and the objects are seen


def test_missing_scene_file_is_refused(tmp_path: Path) -> None:
    code, _, err = _scan(tmp_path, "--scene", str(tmp_path / "nope.ply"))
    assert code == exit_codes.BAD_INPUT and "does not exist" in err
