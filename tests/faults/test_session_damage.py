"""Every kind of session damage: `station sessions` lists it as damaged, naming the file,
without hiding the other sessions; `station process` and `station scan --resume` refuse
it with one line naming the file (exit 2), never a traceback."""

from __future__ import annotations

import hashlib
import json
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest
from typer.testing import CliRunner

from station.cli import exit_codes
from station.cli.app import app

runner = CliRunner()
Damage = Callable[[Path], str]  # damages a session, returns what the message must name


@pytest.fixture(scope="module")
def good_session(quick_session_6: Path) -> Path:
    return quick_session_6  # scanned once per test run (tests/conftest.py); copied here


def _edit(fn: Callable[[dict[str, Any]], None]) -> Damage:
    def damage(session: Path) -> str:
        path = session / "manifest.json"
        m = json.loads(path.read_text())
        fn(m)
        path.write_text(json.dumps(m))
        return "manifest.json"
    return damage


def _raw(text: bytes) -> Damage:
    def damage(session: Path) -> str:
        (session / "manifest.json").write_bytes(text)
        return "manifest.json"
    return damage


def _frame(m: dict[str, Any], kind: str = "depth") -> dict[str, Any]:
    return m["views"]["180"]["frames"][0][kind]


def _replace_frame(data: Callable[[bytes], bytes], rehash: bool) -> Damage:
    def damage(session: Path) -> str:
        path = session / "manifest.json"
        m = json.loads(path.read_text())
        entry = _frame(m)
        file = session / entry["file"]
        new = data(file.read_bytes())
        file.write_bytes(new)
        if rehash:
            entry["sha256"] = hashlib.sha256(new).hexdigest()
            path.write_text(json.dumps(m))
        return Path(entry["file"]).name
    return damage


def _huge_png(_old: bytes) -> bytes:
    _ok, buf = cv2.imencode(".png", np.zeros((4, 4), np.uint16))
    data = bytearray(buf.tobytes())
    data[16:24] = (60000).to_bytes(4, "big") + (60000).to_bytes(4, "big")  # IHDR w, h
    return bytes(data)


def _flip(data: bytes) -> bytes:
    return data[:100] + bytes([data[100] ^ 0xFF]) + data[101:]


def _set_file(value: Any) -> Damage:
    return _edit(lambda m: _frame(m).__setitem__("file", value))


def _remove_frame(session: Path) -> str:
    m = json.loads((session / "manifest.json").read_text())
    (session / _frame(m)["file"]).unlink()
    return Path(_frame(m)["file"]).name


DAMAGE: dict[str, Damage] = {
    "truncated-json": lambda s: _raw((s / "manifest.json").read_bytes()[:300])(s),
    "not-utf8": _raw(b'{"schema_version": 1, "kind": "\xff\xfe"}'),
    "a-list": _raw(b"[1, 2, 3]"),
    "empty-file": _raw(b""),
    "schema-99": _edit(lambda m: m.__setitem__("schema_version", 99)),
    "runs-x": _edit(lambda m: m.__setitem__("runs", ["x"])),
    "devices-x": _edit(lambda m: m.__setitem__("devices", "x")),
    "frames-empty": _edit(lambda m: m["views"]["180"].__setitem__("frames", [])),
    "frame-file-null": _set_file(None),
    "frame-file-number": _set_file(12),
    "frame-file-outside": _set_file("../../../etc/passwd"),
    "frame-file-absolute": _set_file("/etc/passwd"),
    "planned-views-bad": _edit(lambda m: m.__setitem__("planned_views", [1, "x"])),
    "angle-1e308": _edit(lambda m: m["views"]["180"].__setitem__("angle_deg", 1e308)),
    "angle-inf": lambda s: _raw((s / "manifest.json").read_bytes().replace(
        b'"angle_deg": 180.0', b'"angle_deg": Infinity', 1))(s),
    "reported-nan": lambda s: _raw((s / "manifest.json").read_bytes().replace(
        b'"reported_angle_deg": ', b'"reported_angle_deg": NaN, "x": ', 1))(s),
    "tree-id-negative": _edit(lambda m: m.__setitem__("tree_id", -4)),
    "status-unknown": _edit(lambda m: m.__setitem__("status", "great")),
    "camera-params-x": _edit(lambda m: m.__setitem__("camera_params", [1])),
    "frame-missing": _remove_frame,
    "frame-checksum": _replace_frame(_flip, rehash=False),
}
# Damage a checksum cannot see (the bytes match their hash but are not a frame): listed
# as captured, refused by processing naming the file.
UNDECODABLE: dict[str, Damage] = {
    "frame-not-an-image": _replace_frame(lambda _d: b"not a png at all", rehash=True),
    "frame-header-60000x60000": _replace_frame(_huge_png, rehash=True),
}


def _copy(good: Path, tmp: Path) -> Path:
    session = tmp / "sessions" / "tree-0006" / good.name
    shutil.copytree(good, session)
    return session


def _one_error(stderr: str) -> str:
    lines = [ln for ln in stderr.strip().splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error:"), stderr
    return lines[0]


@pytest.mark.parametrize("kind", sorted(DAMAGE))
def test_damaged_session(kind: str, good_session: Path, tmp_path: Path) -> None:
    session = _copy(good_session, tmp_path)
    other = tmp_path / "sessions" / "tree-0008" / good_session.name
    shutil.copytree(good_session, other)
    named = DAMAGE[kind](session)

    listed = runner.invoke(app, ["sessions", "--sessions", str(tmp_path / "sessions")])
    assert listed.exit_code == 0, listed.output
    rows = {ln.split("│")[-2].strip(): ln for ln in listed.stdout.splitlines()
            if ln.count("│") >= 6}
    assert "damaged" in rows[str(session)] and named in rows[str(session)], listed.stdout
    assert "complete" in rows[str(other)]  # one bad session hides no other

    processed = runner.invoke(app, ["process", str(session)])
    assert processed.exit_code == exit_codes.BAD_INPUT, processed.output
    assert named in _one_error(processed.stderr)

    resumed = runner.invoke(app, ["scan", "--resume", str(session), "--sim", "--no-process"])
    assert resumed.exit_code == exit_codes.BAD_INPUT, resumed.output
    assert named in _one_error(resumed.stderr)


@pytest.mark.parametrize("kind", sorted(UNDECODABLE))
def test_frame_that_matches_its_checksum_but_is_not_a_frame(kind: str, good_session: Path,
                                                            tmp_path: Path) -> None:
    session = _copy(good_session, tmp_path)
    named = UNDECODABLE[kind](session)
    processed = runner.invoke(app, ["process", str(session)])
    assert processed.exit_code == exit_codes.BAD_INPUT, processed.output
    line = _one_error(processed.stderr)
    assert named in line and "damaged" in line
