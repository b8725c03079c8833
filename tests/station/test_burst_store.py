"""Frames written while the burst is captured (station/burst_store.py): the same files and
records as writing after the capture, and nothing left by a burst that is not recorded."""

from __future__ import annotations

from pathlib import Path

import pytest

from drivers.errors import CameraError
from drivers.kinect.frames import Burst
from drivers.protocols import FrameSink
from station.burst_checks import check_burst
from station.config import load_config
from station.scan_controller import ScanPlan, run_scan
from station.session_loader import load_session
from station.session_writer import SessionWriter
from tests.station.fakes import FakeCamera, FakePlatform


def _writer(root: Path) -> SessionWriter:
    return SessionWriter.create(root, 3, load_config().to_dict(), [0.0, 180.0], simulated=True)


def _frame_files(writer: SessionWriter) -> list[str]:
    return sorted(p.name for p in (writer.directory / "views").rglob("a*_f*_*.*"))


def test_frames_handed_over_during_capture_are_recorded_as_after_it(tmp_path: Path) -> None:
    early, late = _writer(tmp_path / "early"), _writer(tmp_path / "late")
    handed: list[int] = []
    store = early.begin_burst(180.0)

    def sink(index: int, frame: object) -> None:
        handed.append(index)
        store.add(index, frame)  # type: ignore[arg-type]

    burst = FakeCamera(seed=4).capture_burst(3, on_frame=sink)
    checks = check_burst(burst, 3, 0.1, 1.0)
    a = early.write_view(180.0, 180.0, 180.0, burst, checks, {}, store=store)
    b = late.write_view(180.0, 180.0, 180.0, FakeCamera(seed=4).capture_burst(3), checks, {})
    early.close()
    late.close()
    assert handed == [0, 1, 2]
    assert a["frames"] == b["frames"]  # names, checksums, sizes, order of keys
    assert [list(f) for f in a["frames"]] == [list(f) for f in b["frames"]]
    view = load_session(early.directory).read_view("180")
    assert view.depth_mm.shape == (3, 424, 512)


def test_a_store_for_another_view_or_attempt_is_refused(tmp_path: Path) -> None:
    writer = _writer(tmp_path)
    burst = FakeCamera().capture_burst(2)
    store = writer.begin_burst(0.0)
    with pytest.raises(ValueError, match="view 000"):
        writer.write_view(180.0, 180.0, 180.0, burst, check_burst(burst, 2, 0.1, 1.0), {},
                          store=store)
    writer.abandon_burst(store)
    writer.close()
    assert _frame_files(writer) == []


class FailingCamera(FakeCamera):
    """Hands over `good` frames, then the device fails mid-burst."""

    def __init__(self, good: int) -> None:
        super().__init__()
        self.good = good

    def capture_burst(self, n_frames: int, on_frame: FrameSink | None = None) -> Burst:
        burst = super().capture_burst(self.good, on_frame)
        assert len(burst) == self.good
        raise CameraError("the Kinect stopped streaming")


def test_a_capture_that_fails_mid_burst_leaves_no_frame_files(tmp_path: Path) -> None:
    writer = _writer(tmp_path)
    outcome = run_scan(FakePlatform(), FailingCamera(good=2), writer,
                       ScanPlan(burst_frames=3, settle_s=0.0, capture_retries=0))
    writer.close()
    assert outcome.outcome == "failed" and "stopped streaming" in outcome.reason
    assert _frame_files(writer) == []  # the two frames written during the capture are gone
    assert load_session(writer.directory).manifest["views"] == {}


def test_ctrl_c_during_the_checks_leaves_no_frame_files(tmp_path: Path,
                                                        monkeypatch: pytest.MonkeyPatch) -> None:
    from station import scan_controller

    def interrupted(*_args: object) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(scan_controller, "check_burst", interrupted)
    writer = _writer(tmp_path)
    outcome = run_scan(FakePlatform(), FakeCamera(), writer,
                       ScanPlan(burst_frames=3, settle_s=0.0, capture_retries=0))
    writer.close()
    assert outcome.outcome == "interrupted"
    assert _frame_files(writer) == []


def test_a_finished_store_takes_no_more_frames(tmp_path: Path) -> None:
    writer = _writer(tmp_path)
    store = writer.begin_burst(0.0)
    burst = FakeCamera().capture_burst(1)
    writer.write_view(0.0, 0.0, 0.0, burst, check_burst(burst, 1, 0.1, 1.0), {}, store=store)
    writer.close()
    with pytest.raises(RuntimeError, match="finished or abandoned"):
        store.add(0, burst.frames[0])
