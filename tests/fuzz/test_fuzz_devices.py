"""Fuzz: the GRBL line parser (every line a board sends) and the iai_kinect2 YAML import."""

from __future__ import annotations

from pathlib import Path

from hypothesis import given
from hypothesis import strategies as st

from calibration.errors import CalibrationError
from calibration.iai_import import COLOR_FILE, IR_FILE, POSE_FILE, read_iai_calibration
from drivers.grbl.protocol import GrblLine, classify_line, parse_status
from tests.fuzz.conftest import bounded_memory, one_line

GRBL_PIECES = st.sampled_from([
    "<", ">", "|", ":", ",", "Idle", "Run", "Hold:0", "Hold:9", "Alarm", "Door:3", "MPos",
    "WPos", "WCO", "Bf", "FS", "Pn", "Ov", "0.000", "-1e309", "nan", "1" * 5000, "ok",
    "error:", "ALARM:", "[MSG:", "]", "Grbl 1.1h ['$' for help]", "$130=360", ">G20:ok",
    "\x00", "\xff", " ", "\r",
])


@given(st.one_of(st.binary(max_size=200),
                 st.lists(GRBL_PIECES, max_size=12).map(lambda p: "".join(p).encode())))
def test_grbl_lines(raw: bytes) -> None:
    with bounded_memory(16 * 1024 * 1024):
        line = classify_line(raw)
        assert isinstance(line, GrblLine)
        parse_status(raw.decode("latin-1"))


YAML_VALUES = st.one_of(
    st.sampled_from(["1.0", "-1", ".nan", ".inf", "1e400", "[]", "x", '"s"', "{}"]),
    st.floats(allow_nan=True, allow_infinity=True).map(repr))


@st.composite
def opencv_yaml(draw: st.DrawFn) -> str:
    lines = ["%YAML:1.0"] if draw(st.booleans()) else []
    for key in draw(st.lists(st.sampled_from(
            ["cameraMatrix", "distortionCoefficients", "rotation", "projection",
             "translation", "essential", "fundamental", "depthShift", "other"]), max_size=5)):
        if draw(st.booleans()):
            rows, cols = draw(st.integers(0, 9)), draw(st.integers(0, 9))
            n = draw(st.sampled_from([rows * cols, rows * cols + 1, 0]))
            values = ", ".join(draw(st.lists(YAML_VALUES, min_size=n, max_size=n)))
            dt = draw(st.sampled_from(["d", "f", "i", "u", "x"]))
            lines.append(f"{key}: !!opencv-matrix\n   rows: {rows}\n   cols: {cols}\n"
                         f"   dt: {dt}\n   data: [ {values} ]")
        else:
            lines.append(f"{key}: {draw(YAML_VALUES)}")
    return "\n".join(lines) + "\n"


@given(color=st.one_of(opencv_yaml(), st.text(max_size=200)),
       ir=st.one_of(opencv_yaml(), st.binary(max_size=100).map(lambda b: b.decode("latin-1"))),
       pose=st.one_of(st.none(), opencv_yaml()))
def test_iai_kinect2_yaml(color: str, ir: str, pose: str | None, tmp_path_factory) -> None:
    folder: Path = tmp_path_factory.mktemp("iai")
    (folder / COLOR_FILE).write_text(color, encoding="latin-1", errors="replace")
    (folder / IR_FILE).write_text(ir, encoding="latin-1", errors="replace")
    if pose is not None:
        (folder / POSE_FILE).write_text(pose)
    with bounded_memory(64 * 1024 * 1024):
        try:
            payloads = read_iai_calibration(folder)
        except CalibrationError as exc:
            one_line(exc)
            return
    assert {"intrinsics_color", "intrinsics_ir"} <= payloads.keys()
