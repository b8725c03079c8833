"""`station calibrate`: intrinsics from a folder, iai_kinect2 import, list, clear refusals."""

import json
from pathlib import Path

import cv2
import numpy as np
import pytest
import typer
from typer.testing import CliRunner

from calibration.intrinsics import PatternSpec
from calibration.store import load_calibration
from station.cli import exit_codes
from station.cli.calibrate_cmd import calibrate_app
from tests.calibration.synthetic_boards import IR_CAMERA, as_ir, render_views
from tests.calibration.test_iai_import import write_iai_folder

# The one line app.py registers the group with.
app = typer.Typer()
app.add_typer(calibrate_app, name="calibrate")
runner = CliRunner()
SERIAL = "003726143247"
SPEC = PatternSpec("chessboard", 9, 6, 0.03)
BOARD = ["--pattern", "chessboard", "--columns", "9", "--rows", "6", "--spacing", "0.03"]


@pytest.fixture(scope="module")
def ir_folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Eight IR views saved as the 16-bit PNGs a Kinect IR recorder writes."""
    folder = tmp_path_factory.mktemp("ir_views")
    for i, grey in enumerate(render_views(SPEC, IR_CAMERA, 8, seed=11)):
        ir16 = as_ir(grey, seed=i).astype(np.uint16)
        assert cv2.imwrite(str(folder / f"ir_{i:02d}.png"), ir16)
    (folder / "notes.txt").write_text("not an image: ignored")
    return folder


def _root_args(root: Path) -> list[str]:
    return ["--set", f"calibration.root={json.dumps(str(root))}"]


def _one_line(stderr: str) -> None:
    assert stderr.strip().count("\n") <= 2, stderr  # one line (rich may wrap once or twice)


def test_intrinsics_from_folder_saves_and_prints_the_path_last(
    ir_folder: Path, tmp_path: Path
) -> None:
    root = tmp_path / "calibration"
    result = runner.invoke(app, ["calibrate", "intrinsics", "--images", str(ir_folder),
                                 "--camera", "ir", "--serial", SERIAL, *BOARD,
                                 *_root_args(root)])
    assert result.exit_code == 0, result.output
    path = Path(result.stdout.strip().splitlines()[-1])
    assert path == root / SERIAL / "intrinsics_ir.json" and path.is_file()
    assert "RMS reprojection" in result.stderr and "good" in result.stderr
    record = load_calibration(root, SERIAL, "intrinsics_ir")
    assert record is not None
    assert record.payload["fx"] == pytest.approx(366.0, rel=0.01)
    assert record.payload["n_views"] == 8
    assert record.payload["images_used"][0] == "ir_00.png"


def test_folder_without_the_pattern_is_one_clear_line(tmp_path: Path) -> None:
    folder = tmp_path / "blank"
    folder.mkdir()
    for i in range(3):
        cv2.imwrite(str(folder / f"b{i}.png"), np.full((424, 512), 128, np.uint8))
    result = runner.invoke(app, ["calibrate", "intrinsics", "--images", str(folder),
                                 "--camera", "ir", "--serial", SERIAL,
                                 *_root_args(tmp_path / "cal")])
    assert result.exit_code == exit_codes.BAD_INPUT
    assert "found in 0 of 3 images" in result.stderr
    _one_line(result.stderr)
    assert "Traceback" not in result.output
    assert not (tmp_path / "cal").exists()


@pytest.mark.parametrize(("args", "message"), [
    (["--images", "/nonexistent/views", "--camera", "ir", "--serial", "1"],
     "is not a directory"),
    (["--images", ".", "--camera", "ir"], "--images needs --serial"),
    (["--images", ".", "--serial", "1"], "--camera ir|color is required"),
    (["--camera", "ir"], "give either --images DIR or --live"),
    (["--live", "--sim", "--camera", "ir"], "holds no calibration pattern"),
    (["--images", ".", "--camera", "ir", "--serial", "1", "--pattern", "dots"], "not one of"),
])
def test_bad_arguments_are_refused(args: list[str], message: str, tmp_path: Path) -> None:
    result = runner.invoke(app, ["calibrate", "intrinsics", *args,
                                 *_root_args(tmp_path / "cal")])
    assert result.exit_code == exit_codes.BAD_INPUT, result.output
    assert message in result.stderr
    assert "Traceback" not in result.output


def test_live_without_a_camera_driver_is_a_device_error(tmp_path: Path) -> None:
    result = runner.invoke(app, ["calibrate", "intrinsics", "--live", "--camera", "color",
                                 *_root_args(tmp_path / "cal")])
    assert result.exit_code == exit_codes.DEVICE
    assert "--sim" in result.stderr or "camera" in result.stderr


def test_import_iai_then_list(tmp_path: Path) -> None:
    root = tmp_path / "calibration"
    iai = write_iai_folder(tmp_path / "iai")
    result = runner.invoke(app, ["calibrate", "import-iai", str(iai), "--serial", SERIAL,
                                 *_root_args(root)])
    assert result.exit_code == 0, result.output
    assert Path(result.stdout.strip().splitlines()[-1]) == root / SERIAL
    for kind in ("intrinsics_color", "intrinsics_ir", "ir_to_color", "depth_offset"):
        assert (root / SERIAL / f"{kind}.json").is_file()
        assert kind in result.stderr
    listed = runner.invoke(app, ["calibrate", "list", *_root_args(root)],
                           env={"COLUMNS": "160"})
    assert listed.exit_code == 0, listed.output
    out = " ".join(listed.stdout.split())
    assert SERIAL in out and "fx 1063.9" in out and "depth shift -18.4 mm" in out
    assert "t (-52.1, 0.3, 1.1) mm" in out


def test_import_iai_of_a_bad_folder_is_one_clear_line(tmp_path: Path) -> None:
    (tmp_path / "calib_color.yaml").write_text("%YAML:1.0\n")
    result = runner.invoke(app, ["calibrate", "import-iai", str(tmp_path), "--serial", SERIAL,
                                 *_root_args(tmp_path / "cal")])
    assert result.exit_code == exit_codes.BAD_INPUT
    assert "calib_ir.yaml is missing" in result.stderr
    _one_line(result.stderr)
    missing_serial = runner.invoke(app, ["calibrate", "import-iai", str(tmp_path)])
    assert missing_serial.exit_code == exit_codes.BAD_INPUT
    assert "--serial is required" in missing_serial.stderr


def test_list_without_calibrations_says_so(tmp_path: Path) -> None:
    result = runner.invoke(app, ["calibrate", "list", *_root_args(tmp_path / "none")])
    assert result.exit_code == 0
    assert "no calibrations yet" in result.stderr


def test_views_of_the_other_camera_are_refused(ir_folder: Path, tmp_path: Path) -> None:
    result = runner.invoke(app, ["calibrate", "intrinsics", "--images", str(ir_folder),
                                 "--camera", "color", "--serial", SERIAL, *BOARD,
                                 *_root_args(tmp_path / "cal")])
    assert result.exit_code == exit_codes.BAD_INPUT
    assert "a Kinect V2 ir image: use --camera ir" in result.stderr
