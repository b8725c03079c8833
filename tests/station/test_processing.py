"""`station process` on a simulated session: every contract file, quality against the
simulator's truth, captured data untouched, reprocessing with other parameters."""

import csv
import hashlib
import json
from pathlib import Path

import numpy as np
import open3d as o3d
import pytest
from typer.testing import CliRunner

from benchmarks.truth_metrics import registration_error, score_tree
from station.cli import exit_codes
from station.cli.app import app
from station.processing import process_session

runner = CliRunner()
CONTRACT_FILES = ("view_000.ply", "view_180.ply", "merged.ply", "registration.json",
                  "skeleton.json", "pruning_points.json", "pruning_points.csv", "model.ply",
                  "model_pruned.ply", "report.html", "report.png", "result.json")


def _digest(session: Path) -> dict[str, str]:
    return {str(p.relative_to(session)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(session.rglob("*")) if p.is_file() and "results" not in p.parts}


@pytest.fixture(scope="module")
def session(sim_session_12: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    import shutil

    copy = tmp_path_factory.mktemp("own") / "tree-0012" / sim_session_12.name
    shutil.copytree(sim_session_12, copy)
    return copy


@pytest.fixture(scope="module")
def processed(session: Path) -> tuple[Path, dict[str, str], dict[str, str]]:
    before = _digest(session)
    result = runner.invoke(app, ["process", str(session)])
    assert result.exit_code == 0, result.stderr
    assert result.stdout.strip().splitlines()[-1] == str(session / "results")
    return session / "results", before, _digest(session)


def test_every_contract_file_is_written(processed: tuple[Path, dict, dict]) -> None:
    results, _, _ = processed
    for name in CONTRACT_FILES:
        assert (results / name).is_file(), name
    assert not [p for p in results.parent.iterdir() if ".tmp-" in p.name or ".old-" in p.name]


def test_captured_data_is_never_modified(processed: tuple[Path, dict, dict]) -> None:
    _, before, after = processed
    assert before == after


def test_registration_json_and_its_accuracy(processed: tuple[Path, dict, dict],
                                            session: Path) -> None:
    results, _, _ = processed
    reg = json.loads((results / "registration.json").read_text())
    assert reg["schema_version"] == 1 and set(reg["transforms"]) == {"0", "180"}
    assert np.allclose(reg["transforms"]["0"], np.eye(4))
    assert reg["method"] in ("balls", "balls+fine")
    assert max(reg["residuals"]["180"]["ball_centres_m"]) < 0.005
    truth = json.loads((session / "ground_truth.json").read_text())
    view = np.asarray(o3d.io.read_point_cloud(str(results / "view_180.ply")).points)
    mean, worst = registration_error(np.array(reg["transforms"]["180"]),
                                     np.array(truth["views"]["180"]["transform"]), view)
    assert mean < 0.003 and worst < 0.005  # issue 3's targets, on this tree


def test_skeleton_and_pruning_points_match_the_truth(processed: tuple[Path, dict, dict],
                                                     session: Path) -> None:
    results, _, _ = processed
    skeleton = json.loads((results / "skeleton.json").read_text())
    n = len(skeleton["nodes"])
    assert len(skeleton["parent"]) == len(skeleton["label"]) == len(skeleton["radius"]) == n
    assert skeleton["parent"].count(-1) == 1
    assert set(skeleton["label"]) <= {"trunk", "primary", "lateral"}
    pruning = json.loads((results / "pruning_points.json").read_text())
    assert pruning["frame"] == "station" and pruning["units"] == "m"
    for p in pruning["points"]:
        assert set(p) >= {"id", "branch_id", "position", "direction", "branch_radius",
                          "distance_from_branch_start", "branch_length"}
        assert abs(np.linalg.norm(p["direction"]) - 1.0) < 1e-3
        # At 2/3 of the branch, or moved at most cut_max_shift (6 cm) to clear a fork.
        assert abs(p["distance_from_branch_start"] - 2 / 3 * p["branch_length"]) <= 0.06 + 1e-6
        assert 0.002 < p["branch_radius"] < 0.05
    assert {b["kind"] for b in pruning["branches"]} == {"trunk", "primary"}
    truth = json.loads((session / "ground_truth.json").read_text())
    score = score_tree(truth, skeleton, pruning)
    assert score.precision == 1.0 and score.recall == 1.0
    assert score.pruning_on_primary == score.pruning_points == score.true_primaries
    assert np.median(score.along_errors) < 0.03
    assert score.skeleton_mean_distance < 0.01
    rows = list(csv.DictReader((results / "pruning_points.csv").open()))
    assert len(rows) == len(pruning["points"])
    assert float(rows[0]["x"]) == pytest.approx(pruning["points"][0]["position"][0])


def test_models_and_clouds_open_in_open3d(processed: tuple[Path, dict, dict]) -> None:
    results, _, _ = processed
    model = o3d.io.read_triangle_mesh(str(results / "model.ply"))
    pruned = o3d.io.read_triangle_mesh(str(results / "model_pruned.ply"))
    assert len(model.triangles) > len(pruned.triangles) > 0
    # The pruned model ends at the cuts: nothing of it is higher than the tree's top.
    assert np.asarray(pruned.vertices)[:, 2].max() <= np.asarray(model.vertices)[:, 2].max()
    merged = o3d.io.read_point_cloud(str(results / "merged.ply"))
    assert len(merged.points) > 2000 and merged.has_colors()


def test_result_records_the_resolved_config(processed: tuple[Path, dict, dict]) -> None:
    results, _, _ = processed
    result = json.loads((results / "result.json").read_text())
    assert result["config"]["skeleton"]["search_radius"] == pytest.approx(0.082)
    assert result["outcome"]["verdict_level"] in ("ok", "check")
    assert result["source"]["kind"] == "session"


def test_reprocessing_with_other_parameters(session: Path, tmp_path: Path) -> None:
    out = tmp_path / "r2"
    outcome = process_session(session, out, overrides=["skeleton.search_radius=0.09",
                                                       "skeleton.step=0.05"])
    result = json.loads((out / "result.json").read_text())
    assert result["config"]["skeleton"]["search_radius"] == 0.09
    assert outcome.primaries >= 3
    # And again into the same place: replaced whole, never mixed.
    process_session(session, out)
    assert json.loads((out / "result.json").read_text())["config"]["skeleton"]["step"] == 0.04


def test_out_dir_with_foreign_files_is_refused(session: Path, tmp_path: Path) -> None:
    (tmp_path / "notes.txt").write_text("mine")
    result = runner.invoke(app, ["process", str(session), "--out", str(tmp_path)])
    assert result.exit_code == exit_codes.BAD_INPUT
    assert "holds other files" in result.stderr
    assert (tmp_path / "notes.txt").read_text() == "mine"


def test_reprocessing_takes_todays_processing_defaults(session: Path, tmp_path: Path) -> None:
    """The session's capture sections are the base; a processing value saved at capture
    time does not pin later reprocessing (methods improve), an override does."""
    import shutil

    old = tmp_path / "old"
    shutil.copytree(session, old, ignore=shutil.ignore_patterns("results"))
    manifest_path = old / "manifest.json"
    saved = json.loads(manifest_path.read_text())
    saved["config"]["skeleton"]["search_radius"] = 0.3  # as an older version saved it
    saved["config"]["rig"]["camera_pitch_deg"] = 0.0
    manifest_path.write_text(json.dumps(saved))
    process_session(old, tmp_path / "r")
    result = json.loads((tmp_path / "r" / "result.json").read_text())
    assert result["config"]["skeleton"]["search_radius"] == pytest.approx(0.082)
    assert result["config"]["rig"] == saved["config"]["rig"]  # capture: from the session
    assert result["config"]["targets"] == saved["config"]["targets"]
