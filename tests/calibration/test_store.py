"""The calibration store: versioned per-serial JSON files, history kept, damage named."""

import json
import re
from pathlib import Path

import pytest

from calibration.store import (
    CALIBRATION_SCHEMA_VERSION,
    CalibrationError,
    calibration_dir,
    list_calibrations,
    load_calibration,
    save_calibration,
    scan_calibrations,
)
from station import __version__
from station.cli import exit_codes
from station.cli.common import exit_code_for

SERIAL = "003726143247"
PAYLOAD = {"fx": 366.2, "fy": 366.5, "cx": 255.1, "cy": 206.0, "image_size": [512, 424]}


def test_round_trip_keeps_payload_and_metadata(tmp_path: Path) -> None:
    path = save_calibration(tmp_path, SERIAL, "intrinsics_ir", PAYLOAD)
    assert path == tmp_path / SERIAL / "intrinsics_ir.json"
    doc = json.loads(path.read_text())
    assert doc["schema_version"] == CALIBRATION_SCHEMA_VERSION == 1
    assert doc["software"] == {"name": "jujube-station", "version": __version__}
    assert re.fullmatch(r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d\.\d{3}Z", doc["created_utc"])
    record = load_calibration(tmp_path, SERIAL, "intrinsics_ir")
    assert record is not None
    assert (record.kind, record.serial, record.path) == ("intrinsics_ir", SERIAL, path)
    assert record.payload == PAYLOAD
    assert record.software_version == __version__
    assert record.created_utc == doc["created_utc"]
    assert not [p for p in path.parent.iterdir() if p.name.startswith(".")]  # no temp files


def test_absent_calibration_is_none(tmp_path: Path) -> None:
    assert load_calibration(tmp_path, SERIAL, "platform") is None
    save_calibration(tmp_path, SERIAL, "intrinsics_ir", PAYLOAD)
    assert load_calibration(tmp_path, SERIAL, "intrinsics_color") is None
    assert load_calibration(tmp_path, "other", "intrinsics_ir") is None


def test_saving_again_keeps_the_previous_one_as_history(tmp_path: Path) -> None:
    first = save_calibration(tmp_path, SERIAL, "depth_offset", {"depth_shift_mm": 18.0})
    first_text = first.read_text()
    first_created = json.loads(first_text)["created_utc"]
    save_calibration(tmp_path, SERIAL, "depth_offset", {"depth_shift_mm": 21.0})
    save_calibration(tmp_path, SERIAL, "depth_offset", {"depth_shift_mm": 24.0})
    record = load_calibration(tmp_path, SERIAL, "depth_offset")
    assert record is not None and record.payload == {"depth_shift_mm": 24.0}
    history = sorted((tmp_path / SERIAL).glob("depth_offset-*.json"))
    assert len(history) == 2  # within one second the second gets a -2 suffix: no overwrite
    compact = re.sub(r"[-:]|\.\d+", "", first_created)
    assert (tmp_path / SERIAL / f"depth_offset-{compact}.json").read_text() == first_text
    shifts = sorted(json.loads(p.read_text())["payload"]["depth_shift_mm"] for p in history)
    assert shifts == [18.0, 21.0]


def test_damaged_file_is_named(tmp_path: Path) -> None:
    path = save_calibration(tmp_path, SERIAL, "ir_to_color", {"translation_m": [0.052, 0, 0]})
    path.write_text('{"schema_version": 1, "kind": "ir_to')
    with pytest.raises(CalibrationError, match=re.escape(str(path))) as info:
        load_calibration(tmp_path, SERIAL, "ir_to_color")
    assert "damaged" in str(info.value)
    assert exit_code_for(info.value) == exit_codes.BAD_INPUT  # the CLI's one line, exit 2


def test_missing_field_is_named(tmp_path: Path) -> None:
    path = save_calibration(tmp_path, SERIAL, "platform", {"axis_xy_m": [0.0, 0.0]})
    doc = json.loads(path.read_text())
    del doc["payload"]
    path.write_text(json.dumps(doc))
    with pytest.raises(CalibrationError, match="payload missing"):
        load_calibration(tmp_path, SERIAL, "platform")


@pytest.mark.parametrize("version", [0, 2])
def test_other_schema_version_is_refused(tmp_path: Path, version: int) -> None:
    path = save_calibration(tmp_path, SERIAL, "intrinsics_color", PAYLOAD)
    doc = json.loads(path.read_text())
    doc["schema_version"] = version
    path.write_text(json.dumps(doc))
    with pytest.raises(CalibrationError, match=f"schema_version {version}"):
        load_calibration(tmp_path, SERIAL, "intrinsics_color")


def test_file_of_another_camera_or_kind_is_refused(tmp_path: Path) -> None:
    path = save_calibration(tmp_path, SERIAL, "intrinsics_ir", PAYLOAD)
    other = calibration_dir(tmp_path, "999")
    other.mkdir()
    (other / "intrinsics_ir.json").write_text(path.read_text())
    with pytest.raises(CalibrationError, match="belongs to camera '003726143247'"):
        load_calibration(tmp_path, "999", "intrinsics_ir")
    (path.parent / "intrinsics_color.json").write_text(path.read_text())
    with pytest.raises(CalibrationError, match="holds kind 'intrinsics_ir'"):
        load_calibration(tmp_path, SERIAL, "intrinsics_color")


def test_saving_over_a_damaged_file_keeps_it(tmp_path: Path) -> None:
    path = save_calibration(tmp_path, SERIAL, "platform", {"a": 1})
    path.write_text("garbage")
    save_calibration(tmp_path, SERIAL, "platform", {"a": 2})
    kept = list(path.parent.glob("platform-*-damaged.json"))
    assert len(kept) == 1 and kept[0].read_text() == "garbage"
    record = load_calibration(tmp_path, SERIAL, "platform")
    assert record is not None and record.payload == {"a": 2}


def test_list_shows_current_calibrations_only_and_reports_damage(tmp_path: Path) -> None:
    save_calibration(tmp_path, "B2", "intrinsics_ir", PAYLOAD)
    save_calibration(tmp_path, "B2", "intrinsics_ir", PAYLOAD)  # history, not listed
    save_calibration(tmp_path, "B2", "depth_offset", {"depth_shift_mm": 18.0})
    save_calibration(tmp_path, "A1", "platform", {"a": 1})
    broken = save_calibration(tmp_path, "C3", "intrinsics_color", PAYLOAD)
    broken.write_text("[]")
    records = list_calibrations(tmp_path)
    assert [(r.serial, r.kind) for r in records] == [
        ("A1", "platform"), ("B2", "depth_offset"), ("B2", "intrinsics_ir")]
    _, problems = scan_calibrations(tmp_path)
    assert len(problems) == 1 and str(broken) in str(problems[0])
    assert list_calibrations(tmp_path / "nowhere") == []


def test_serial_names_a_safe_folder(tmp_path: Path) -> None:
    assert calibration_dir(tmp_path, "003726143247") == tmp_path / "003726143247"
    unsafe = calibration_dir(tmp_path, "../../etc/x y")
    assert unsafe.parent == tmp_path and "/" not in unsafe.name and " " not in unsafe.name
    with pytest.raises(CalibrationError, match="cannot name"):
        calibration_dir(tmp_path, " .. ")


@pytest.mark.parametrize("kind", ["", "Intrinsics", "intrinsics-ir", "../x", "a b"])
def test_bad_kind_is_refused(tmp_path: Path, kind: str) -> None:
    with pytest.raises(CalibrationError, match="calibration kind"):
        save_calibration(tmp_path, SERIAL, kind, PAYLOAD)


def test_payload_that_is_not_json_is_refused(tmp_path: Path) -> None:
    with pytest.raises(CalibrationError, match="cannot be stored as JSON"):
        save_calibration(tmp_path, SERIAL, "platform", {"x": float("nan")})
    assert not (tmp_path / SERIAL / "platform.json").exists()
