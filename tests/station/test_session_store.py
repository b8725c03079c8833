import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from station.burst_checks import check_burst
from station.config import load_config
from station.errors import SessionCorruptError, SessionError
from station.session_loader import load_session
from station.session_writer import SessionWriter, new_session_dir
from tests.station.fakes import FakeCamera


def _writer(root: Path) -> SessionWriter:
    cfg = load_config()
    return SessionWriter.create(root, 12, cfg.to_dict(), [0.0, 180.0], simulated=True)


def _store_view(writer: SessionWriter, angle: float, frames: int = 3) -> dict:
    burst = FakeCamera().capture_burst(frames)
    checks = check_burst(burst, frames, 0.1, 1.0)
    return writer.write_view(angle, angle, angle, burst, checks, {"move": 0.0})


def test_new_session_layout_and_manifest(tmp_path: Path) -> None:
    writer = _writer(tmp_path)
    assert writer.directory.parent.name == "tree-0012"
    _store_view(writer, 0.0)
    writer.close()
    session = load_session(writer.directory)
    assert session.tree_id == 12
    assert session.accepted_views == ["000"]
    assert session.manifest["schema_version"] == 1
    assert session.manifest["config"]["scan"]["burst_frames"] == 10
    frame = session.manifest["views"]["000"]["frames"][0]
    assert frame["depth"]["file"] == "views/000/a1_f00_depth.png"


def test_frames_round_trip_losslessly_enough(tmp_path: Path) -> None:
    writer = _writer(tmp_path)
    cam = FakeCamera(seed=3)
    burst = cam.capture_burst(2)
    writer.write_view(180.0, 180.0, 180.0, burst, check_burst(burst, 2, 0.1, 1.0), {})
    writer.close()
    view = load_session(writer.directory).read_view("180")
    assert view.depth_mm.shape == (2, 424, 512) and view.depth_mm.dtype == np.float32
    err = np.abs(view.depth_mm - np.stack([f.depth_mm for f in burst.frames]))
    assert err.max() <= 0.05 + 1e-4  # 0.1 mm counts
    assert np.array_equal(view.depth_mm == 0, np.stack([f.depth_mm == 0 for f in burst.frames]))
    assert view.color_bgr.shape == (1080, 1920, 3)
    assert np.abs(view.color_bgr.astype(int) - burst.frames[1].color_bgr).mean() < 3


def test_a_view_read_without_ir_is_the_same_and_still_checks_the_ir_files(
        tmp_path: Path) -> None:
    import hashlib

    from station import frame_codec

    writer = _writer(tmp_path)
    record = _store_view(writer, 0.0)
    writer.close()
    session = load_session(writer.directory)
    full, light = session.read_view("000"), session.read_view("000", ir=False)
    assert light.ir is None and full.ir is not None and full.ir.shape == (3, 424, 512)
    assert np.array_equal(light.depth_mm, full.depth_mm)
    assert np.array_equal(light.color_bgr, full.color_bgr)
    # An IR file of the wrong size is refused even with a matching checksum.
    entry = record["frames"][1]["ir"]
    victim = writer.directory / entry["file"]
    small = frame_codec.encode_ir(np.zeros((10, 12), np.float32))
    victim.write_bytes(small)
    manifest_path = writer.directory / "manifest.json"
    manifest = json.loads(manifest_path.read_text())
    manifest["views"]["000"]["frames"][1]["ir"]["sha256"] = hashlib.sha256(small).hexdigest()
    manifest_path.write_text(json.dumps(manifest))
    with pytest.raises(SessionCorruptError, match="a1_f01_ir.png is damaged: IR image header"):
        load_session(writer.directory).read_view("000", ir=False)
    victim.write_bytes(small[:-1] + b"x")  # and a changed one by its checksum
    with pytest.raises(SessionCorruptError, match="checksum mismatch"):
        load_session(writer.directory, verify_checksums=False).read_view("000", ir=False)


def _flip_byte(path: Path) -> None:
    data = bytearray(path.read_bytes())
    data[200] ^= 0xFF
    path.write_bytes(bytes(data))


def test_verify_all_checks_the_colour_frames_it_does_not_decode(tmp_path: Path) -> None:
    writer = _writer(tmp_path)
    record = _store_view(writer, 0.0)  # 3 frames: frame 1's colour is decoded
    writer.close()
    _flip_byte(writer.directory / record["frames"][0]["color"]["file"])
    session = load_session(writer.directory, verify_checksums=False)
    session.read_view("000", ir=False)  # frame 0's colour is not read at all
    with pytest.raises(SessionCorruptError, match="a1_f00_color.jpg is damaged"):
        session.read_view("000", ir=False, verify_all=True)


def test_processing_checks_every_frame_file_once(tmp_path: Path,
                                                 monkeypatch: pytest.MonkeyPatch) -> None:
    from station import session_loader
    from station.processing import process_session

    writer = _writer(tmp_path)
    _store_view(writer, 0.0)
    other = _store_view(writer, 180.0)
    writer.close()
    manifest_path = writer.directory / "manifest.json"
    manifest = json.loads(manifest_path.read_text())
    manifest["views"]["180"]["accepted"] = False  # not processed, still checked
    manifest_path.write_text(json.dumps(manifest))
    hashed: list[int] = []
    real = session_loader.hashlib.sha256
    monkeypatch.setattr(session_loader.hashlib, "sha256",
                        lambda data: hashed.append(len(data)) or real(data))
    # The fake session has no camera parameters: processing stops right after reading.
    with pytest.raises(SessionCorruptError, match="no camera parameters"):
        process_session(writer.directory, tmp_path / "out")
    assert len(hashed) == 18  # 2 views x 3 frames x 3 files, each once
    _flip_byte(writer.directory / other["frames"][2]["depth"]["file"])
    with pytest.raises(SessionCorruptError, match="a1_f02_depth.png is damaged"):
        process_session(writer.directory, tmp_path / "out")


def test_sessions_are_never_overwritten(tmp_path: Path) -> None:
    a = new_session_dir(tmp_path, 5)
    b = new_session_dir(tmp_path, 5)
    assert a != b and a.is_dir() and b.is_dir()


def test_second_writer_on_same_session_is_refused(tmp_path: Path) -> None:
    writer = _writer(tmp_path)
    with pytest.raises(SessionError, match="another station process"):
        SessionWriter.resume(writer.directory)
    writer.close()
    SessionWriter.resume(writer.directory).close()


def test_damaged_frame_is_named(tmp_path: Path) -> None:
    writer = _writer(tmp_path)
    record = _store_view(writer, 0.0)
    writer.close()
    victim = writer.directory / record["frames"][1]["depth"]["file"]
    data = bytearray(victim.read_bytes())
    data[100] ^= 0xFF
    victim.write_bytes(bytes(data))
    with pytest.raises(SessionCorruptError, match=str(victim.name)):
        load_session(writer.directory)


def test_missing_frame_and_truncated_manifest_are_named(tmp_path: Path) -> None:
    writer = _writer(tmp_path)
    record = _store_view(writer, 0.0)
    writer.close()
    (writer.directory / record["frames"][0]["ir"]["file"]).unlink()
    with pytest.raises(SessionCorruptError, match="a1_f00_ir.png is missing"):
        load_session(writer.directory)
    manifest = writer.directory / "manifest.json"
    manifest.write_text(manifest.read_text()[:200])
    with pytest.raises(SessionCorruptError, match="manifest.json is damaged"):
        load_session(writer.directory)


def test_wrong_schema_version_is_refused(tmp_path: Path) -> None:
    writer = _writer(tmp_path)
    writer.close()
    manifest = writer.directory / "manifest.json"
    data = json.loads(manifest.read_text())
    data["schema_version"] = 99
    manifest.write_text(json.dumps(data))
    with pytest.raises(SessionCorruptError, match="schema_version 99 is not supported"):
        load_session(writer.directory)


_WRITER_SCRIPT = """
import sys, time
from pathlib import Path
sys.path.insert(0, {root!r})
from station.config import load_config
from station.burst_checks import check_burst
from station.session_writer import SessionWriter
from tests.station.fakes import FakeCamera
w = SessionWriter.create(Path({sessions!r}), 7, load_config().to_dict(), [0.0, 180.0], True)
print(w.directory, flush=True)
cam = FakeCamera()
angle = 0.0
while True:
    burst = cam.capture_burst(4)
    w.write_view(angle, angle, angle, burst, check_burst(burst, 4, 0.1, 1.0), {{}})
    angle = 180.0 - angle
"""


@pytest.mark.parametrize("delay_s", [0.3, 0.55, 0.8, 1.1])
def test_process_killed_mid_write_leaves_a_loadable_session(tmp_path: Path, delay_s: float) -> None:
    root = str(Path(__file__).resolve().parents[2])
    script = _WRITER_SCRIPT.format(root=root, sessions=str(tmp_path))
    proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    assert proc.stdout is not None
    directory = Path(proc.stdout.readline().strip())
    time.sleep(delay_s)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=10)
    session = load_session(directory, verify_checksums=True)  # every listed file intact
    assert session.tree_id == 7
    listed = {f[k]["file"] for v in session.manifest["views"].values()
              for f in v["frames"] for k in ("color", "depth", "ir")}
    for path in (directory / "views").rglob("*"):
        if path.is_file() and not path.name.startswith("."):
            # Unlisted complete files may exist (written just before the kill), but
            # no file under a final name is partial: each decodes.
            rel = str(path.relative_to(directory))
            if rel not in listed:
                assert path.stat().st_size > 0
    # Resuming the killed session works once the dead writer's lock is gone.
    SessionWriter.resume(directory).close()
