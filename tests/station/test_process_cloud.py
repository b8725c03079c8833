"""`station process --cloud`: clouds from elsewhere, good and bad. Every bad input gives
one clear line and a non-zero status, in bounded time, never a traceback."""

from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from station.cli import exit_codes
from station.cli.app import app
from station.ply_io import write_cloud_ply
from tests.pipeline.synthetic_tree import jujube_tree, sample_cloud

runner = CliRunner()


def _cylinder(p0: list[float], p1: list[float], r: float, n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    a, b = np.array(p0, float), np.array(p1, float)
    d = (b - a) / np.linalg.norm(b - a)
    u = np.cross(d, [1.0, 0, 0] if abs(d[0]) < 0.9 else [0, 1.0, 0])
    u /= np.linalg.norm(u)
    v = np.cross(d, u)
    t, phi = rng.uniform(0, 1, n), rng.uniform(0, 2 * np.pi, n)
    return (a + np.outer(t * np.linalg.norm(b - a), d)
            + r * (np.outer(np.cos(phi), u) + np.outer(np.sin(phi), v)))


def _process(cloud: Path, out: Path) -> tuple[int, str, str]:
    result = runner.invoke(app, ["process", "--cloud", str(cloud), "--out", str(out)],
                           env={"COLUMNS": "400"})
    assert "Traceback" not in result.output
    return result.exit_code, result.stdout, result.stderr


def test_a_tree_cloud_in_text_with_a_header(tmp_path: Path) -> None:
    points = sample_cloud(jujube_tree(), seed=1)
    cloud = tmp_path / "tree.csv"
    np.savetxt(cloud, points, delimiter=",", header="x,y,z", comments="")
    code, out, err = _process(cloud, tmp_path / "out")
    assert code == 0, err
    results = Path(out.strip().splitlines()[-1])
    for name in ("merged.ply", "skeleton.json", "pruning_points.json", "pruning_points.csv",
                 "model.ply", "model_pruned.ply", "report.html"):
        assert (results / name).is_file()
    assert "3 primary branches" in err


@pytest.mark.parametrize(("name", "content", "message"), [
    ("missing.ply", None, "does not exist"),
    ("garbage.ply", b"\x00\x01 not a ply" * 50, "is not a PLY file"),
    ("empty.pcd", b"", "is empty"),
    ("allnan.xyz", b"nan nan nan\n" * 50, "holds no finite points"),
    ("words.txt", b"x y z\n1 2 3\nfoo bar baz\n", "line 3: not numbers"),
    ("cloud.las", b"LASF", "unknown extension"),
])
def test_unreadable_files_are_named(tmp_path: Path, name: str, content: bytes | None,
                                    message: str) -> None:
    cloud = tmp_path / name
    if content is not None:
        cloud.write_bytes(content)
    code, _, err = _process(cloud, tmp_path / "out")
    assert code == exit_codes.BAD_INPUT
    assert message in err and name in err
    assert not (tmp_path / "out").exists()


def test_ten_points(tmp_path: Path) -> None:
    cloud = tmp_path / "ten.xyz"
    np.savetxt(cloud, np.random.default_rng(0).uniform(0, 1, (10, 3)))
    code, _, err = _process(cloud, tmp_path / "out")
    # No tree in it: a FAIL of the quality check, not a bad file.
    assert code == exit_codes.QUALITY and "remain after cleaning" in err


def test_no_tree_in_the_cloud(tmp_path: Path) -> None:
    cloud = tmp_path / "noise.xyz"
    np.savetxt(cloud, np.random.default_rng(0).uniform(-1, 1, (20000, 3)) + np.array([0, 0, 1]))
    code, _, err = _process(cloud, tmp_path / "out")
    # Noise is refused before a skeleton is grown: exit 5 and one line.
    assert code == exit_codes.QUALITY and "not a tree" in err


def test_a_single_branch_has_no_primary(tmp_path: Path) -> None:
    cloud = tmp_path / "stick.ply"
    write_cloud_ply(cloud, _cylinder([0, 0, 0], [0, 0, 1.5], 0.03, 20000))
    code, _, err = _process(cloud, tmp_path / "out")
    assert code == exit_codes.QUALITY and "no primary branch found" in err
    assert (tmp_path / "out" / "report.html").is_file()  # the operator still sees it


def test_a_tree_lying_on_its_side(tmp_path: Path) -> None:
    cloud = tmp_path / "side.ply"
    write_cloud_ply(cloud, np.vstack([
        _cylinder([0, -0.5, 0.3], [0, 0.0, 0.3], 0.035, 6000, 1),
        _cylinder([0, 0, 0.3], [0.6, 0.7, 0.3], 0.02, 6000, 2),
        _cylinder([0, 0, 0.3], [-0.6, 0.7, 0.35], 0.02, 6000, 3)]))
    code, _, err = _process(cloud, tmp_path / "out")
    assert code == exit_codes.QUALITY and "lying on its side" in err


def test_nan_coordinates_are_dropped(tmp_path: Path) -> None:
    points = sample_cloud(jujube_tree(), seed=2)
    points[::9] = np.nan
    cloud = tmp_path / "nan.xyz"
    np.savetxt(cloud, points)
    code, _, err = _process(cloud, tmp_path / "out")
    assert code == 0, err


@pytest.mark.slow
def test_five_million_points_are_thinned_in_bounded_time(tmp_path: Path) -> None:
    tree = sample_cloud(jujube_tree(), seed=3)
    rng = np.random.default_rng(4)
    big = tree[rng.integers(0, len(tree), 5_000_000)] + rng.normal(0, 0.0015, (5_000_000, 3))
    cloud = tmp_path / "big.ply"
    write_cloud_ply(cloud, big)
    del big
    code, _, err = _process(cloud, tmp_path / "out")
    assert code == 0, err
    assert "thinned" in err and "5000000" in err


def test_min_spacing_thinning_keeps_fewer_points_of_a_dense_cloud(tmp_path: Path) -> None:
    """processing.thin_spacing drops the voxel centroids lying closer than it to a kept
    one: a dense cloud reaches cleaning with fewer points, still a tree; off by default."""
    import json

    from station.processing import process_cloud

    tree = sample_cloud(jujube_tree(), seed=5)
    rng = np.random.default_rng(6)
    dense = tree[rng.integers(0, len(tree), 8 * len(tree))] + rng.normal(0, 0.002,
                                                                          (8 * len(tree), 3))
    cloud = tmp_path / "dense.ply"
    write_cloud_ply(cloud, dense)
    cleaned = {}
    for spacing in ("0", "0.004"):
        out = tmp_path / f"out{spacing}"
        outcome = process_cloud(cloud, out, overrides=[f"processing.thin_spacing={spacing}"])
        assert outcome.verdict_level != "fail"
        cleaned[spacing] = json.loads((out / "result.json").read_text())["source"][
            "points_cleaned"]
        assert ("4.0 mm apart" in " ".join(outcome.notes)) == (spacing != "0")
    assert cleaned["0.004"] < 0.8 * cleaned["0"]
