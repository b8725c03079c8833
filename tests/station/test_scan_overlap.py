"""The platform turns to the next angle while a view is stored (station/scan_controller.py,
station/background_motion.py): the view is on disk before the next step starts, and a
failure or a stop signal during the overlap keeps what was captured."""

from __future__ import annotations

import math
import os
import signal
import threading
from pathlib import Path
from typing import Any

import pytest

from fileio.errors import StorageError
from station.burst_checks import CheckResult
from station.config import load_config
from station.interrupts import install_stop_handlers
from station.scan_controller import ScanPlan, run_scan
from station.session_loader import load_session
from station.session_writer import SessionWriter
from tests.station.fakes import FakeCamera, FakePlatform

PLAN = ScanPlan(burst_frames=3, settle_s=0.0, capture_retries=1)


def _writer(root: Path) -> SessionWriter:
    return SessionWriter.create(root, 3, load_config().to_dict(), [0.0, 180.0], simulated=True)


class GatedPlatform(FakePlatform):
    """Records in which thread each move ran and what the manifest on disk held when it
    started; move number `hold_move` (1-based) lasts until stop()."""

    def __init__(self, directory: Path, hold_move: int = 0, **kw: Any) -> None:
        super().__init__(**kw)
        self.directory = directory
        self.hold_move = hold_move
        self.released = threading.Event()
        self.move_threads: list[str] = []
        self.stored_when_moving: list[list[str]] = []

    def move_to(self, angle_rad: float) -> None:
        self.move_threads.append(threading.current_thread().name)
        views = load_session(self.directory).manifest["views"]
        self.stored_when_moving.append(sorted(views))
        if len(self.move_threads) == self.hold_move:
            assert self.released.wait(10.0)
        super().move_to(angle_rad)

    def stop(self) -> None:
        super().stop()
        self.released.set()


class StepLog:
    """Records, at each step, which views the manifest on disk names."""

    def __init__(self, directory: Path) -> None:
        self.directory = directory
        self.seen: list[tuple[str, list[str]]] = []

    def step(self, text: str) -> None:
        self.seen.append((text, sorted(load_session(self.directory).manifest["views"])))

    def step_done(self, text: str) -> None: ...
    def warning(self, text: str) -> None: ...
    def checks(self, label: str, attempt: int, results: list[CheckResult]) -> None: ...
    def view_stored(self, label: str, record: dict[str, Any]) -> None: ...


class StoredLog(StepLog):
    def __init__(self) -> None:
        self.labels: list[str] = []

    def step(self, text: str) -> None: ...

    def view_stored(self, label: str, record: dict[str, Any]) -> None:
        self.labels.append(label)


def test_the_next_move_starts_before_the_view_is_stored(tmp_path: Path) -> None:
    writer = _writer(tmp_path)
    platform = GatedPlatform(writer.directory)
    log = StepLog(writer.directory)
    outcome = run_scan(platform, FakeCamera(), writer, PLAN, log)
    writer.close()
    assert outcome.ok and platform.moves == [0.0, 180.0, 0.0]
    # The first move (nothing to store yet) runs in the controller's thread; the turn to
    # 180 deg and the return start while views 000 and 180 are still being written.
    assert platform.move_threads[0] == threading.main_thread().name
    assert platform.move_threads[1:] == ["platform-move", "platform-move"]
    assert platform.stored_when_moving == [[], [], ["000"]]
    # ...but every step after a view's storing sees that view on disk.
    steps = dict(log.seen)
    assert steps["view 180: move to 180°"] == ["000"]
    assert steps["return platform to 0°"] == ["000", "180"]


def test_retries_stay_where_they_are(tmp_path: Path) -> None:
    writer = _writer(tmp_path)
    platform = GatedPlatform(writer.directory)
    outcome = run_scan(platform, FakeCamera(blank_bursts=1), writer, PLAN)
    writer.close()
    assert outcome.ok and platform.moves == [0.0, 180.0, 0.0]  # no move between attempts
    assert load_session(writer.directory).manifest["views"]["000"]["attempt"] == 2


def test_a_move_failing_in_the_background_is_reported_at_that_view(tmp_path: Path) -> None:
    writer = _writer(tmp_path)
    platform = FakePlatform(fail_at_deg=180.0)
    outcome = run_scan(platform, FakeCamera(), writer, PLAN)
    writer.close()
    assert outcome.outcome == "failed" and "ALARM:1" in outcome.reason
    assert outcome.reason.startswith("view 180: move to 180°")
    assert outcome.captured == ["000"] and platform.stopped == 1


def test_a_full_disk_while_turning_stops_the_platform_and_keeps_earlier_views(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    writer = _writer(tmp_path)
    platform = GatedPlatform(writer.directory, hold_move=3)  # the return, until stop()
    real_write_view = writer.write_view

    def write_view(angle_deg: float, *args: Any, **kw: Any) -> dict[str, Any]:
        if angle_deg == 180.0:
            writer.abandon_burst(kw["store"])
            raise StorageError("cannot write x: the disk is full (no space left on device)")
        return real_write_view(angle_deg, *args, **kw)

    monkeypatch.setattr(writer, "write_view", write_view)
    outcome = run_scan(platform, FakeCamera(), writer, PLAN)
    writer.close()
    assert outcome.outcome == "failed" and "disk is full" in outcome.reason
    assert outcome.reason.startswith("view 180: store frames")
    assert outcome.captured == ["000"] and platform.stopped == 1
    assert platform.moves == [0.0, 180.0, 0.0]  # the return had begun; stop() ended it
    assert not [t for t in threading.enumerate() if t.name == "platform-move"]
    m = load_session(writer.directory, verify_checksums=True).manifest
    assert m["status"] == "incomplete" and "180" not in m["views"]


@pytest.mark.skipif(threading.current_thread() is not threading.main_thread(),
                    reason="signals reach the main thread only")
def test_a_stop_signal_while_turning_keeps_the_view_being_stored(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    previous = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)}
    install_stop_handlers()
    try:
        writer = _writer(tmp_path)
        platform = FakePlatform()
        real_write_view = writer.write_view

        def write_view(angle_deg: float, *args: Any, **kw: Any) -> dict[str, Any]:
            if angle_deg == 0.0:  # the turn to 180 deg is under way
                os.kill(os.getpid(), signal.SIGTERM)
            return real_write_view(angle_deg, *args, **kw)

        monkeypatch.setattr(writer, "write_view", write_view)
        stored = StoredLog()
        outcome = run_scan(platform, FakeCamera(), writer, PLAN, stored)
        writer.close()
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    assert outcome.outcome == "interrupted" and "SIGTERM" in outcome.reason
    assert outcome.captured == ["000"] and platform.stopped == 1
    assert stored.labels == ["000"]  # reported too (the simulator's truth is written there)
    m = load_session(writer.directory, verify_checksums=True).manifest
    assert m["views"]["000"]["accepted"] and m["status"] == "incomplete"
    assert math.isclose(m["views"]["000"]["angle_deg"], 0.0)
