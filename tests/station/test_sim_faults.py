"""Faults during a simulated scan: the views already captured are kept, the scan records
why it ended, and --resume captures only what is missing."""

import os
import signal
import subprocess
import sys
import threading
from pathlib import Path

from drivers.sim.grbl_emulator import DisconnectAfter, Fault
from station.cli.sim_wiring import sim_devices
from station.config import load_config
from station.scan_controller import ScanPlan, run_scan
from station.session_loader import load_session
from station.session_writer import SessionWriter
from tests.sim_speed import quick_scan_keys

FAST = quick_scan_keys(2)


def _scan_with_fault(root: Path, fault: Fault | DisconnectAfter) -> tuple[Path, str]:
    cfg = load_config(overrides=FAST)
    devices = sim_devices(cfg, 5, None)
    writer = SessionWriter.create(root, 5, cfg.to_dict(), [0.0, 180.0], simulated=True)
    devices.on_session(writer)

    class FaultBeforeSecondView:
        def step(self, text: str) -> None:
            # The turn toward 180 deg starts while view 000 is stored (the controller
            # overlaps them): the fault is armed just before.
            if text.startswith("view 000: store"):
                assert devices.emulator is not None
                devices.emulator.inject(fault)

        def step_done(self, text: str) -> None: ...
        def warning(self, text: str) -> None: ...
        def checks(self, *args: object) -> None: ...
        def view_stored(self, *args: object) -> None: ...

    from station.scan_controller import FanOut

    try:
        outcome = run_scan(devices.platform, devices.camera, writer, ScanPlan.from_config(cfg),
                           FanOut(FaultBeforeSecondView(), *devices.observers))
    finally:
        writer.close()
        devices.shutdown()
    assert outcome.outcome == "failed"
    assert outcome.captured == ["000"] and outcome.missing == ["180"]
    return writer.directory, outcome.reason


def test_disconnect_mid_move_keeps_view_0_and_resume_completes(tmp_path: Path) -> None:
    session, reason = _scan_with_fault(tmp_path, DisconnectAfter(60.0))
    assert "view 180" in reason
    m = load_session(session).manifest
    assert m["status"] == "incomplete" and m["views"]["000"]["accepted"]

    cfg = load_config(overrides=FAST, base=m["config"])
    devices = sim_devices(cfg, 5, None)
    writer = SessionWriter.resume(session)
    devices.on_session(writer)
    try:
        outcome = run_scan(devices.platform, devices.camera, writer, ScanPlan.from_config(cfg),
                           devices.observers[0], resumed=True)
    finally:
        writer.close()
        devices.shutdown()
    assert outcome.ok and outcome.captured == ["000", "180"]
    m = load_session(session).manifest
    assert [r["outcome"] for r in m["runs"]] == ["failed", "complete"]
    truth = (session / "ground_truth.json").read_text()
    assert '"000"' in truth and '"180"' in truth  # truth of both runs' views


def test_alarm_mid_scan_is_reported_with_its_meaning(tmp_path: Path) -> None:
    _, reason = _scan_with_fault(tmp_path, Fault.HARD_LIMIT_ALARM)
    assert "ALARM:1" in reason and "limit" in reason.lower()


def test_ctrl_c_during_a_move_stops_and_records_it(tmp_path: Path) -> None:
    # A slow platform so the signal lands mid-move; a real process and a real SIGINT.
    cmd = [sys.executable, "-m", "station.cli.app", "scan", "--tree", "8", "--sim",
           "--no-process", "--sessions", str(tmp_path), "--set", "scan.burst_frames=2",
           "--set", "sim.max_rate_deg_per_min=900", "--set", "sim.accel_deg_per_s2=60",
           "--set", "scan.settle_s=0"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "COLUMNS": "120"})
    assert proc.stderr is not None
    watchdog = threading.Timer(120.0, proc.kill)  # a hung scan fails the test, never hangs it
    watchdog.start()
    seen: list[str] = []
    try:
        for line in proc.stderr:  # the display announces each step (no terminal: one a line)
            seen.append(line)
            if "view 180: move to" in line:  # the 12 s turn toward 180 deg has begun
                proc.send_signal(signal.SIGINT)
                break
        out, rest = proc.communicate(timeout=60)
    finally:
        watchdog.cancel()
    err = "".join(seen) + rest
    assert any("view 180: move to" in line for line in seen), err
    manifest = next(tmp_path.glob("tree-0008/*/manifest.json"))
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    m = load_session(manifest.parent).manifest
    run = m["runs"][-1]
    assert run["outcome"] == "interrupted" and "Ctrl-C" in run["reason"]
    assert "view 180" in run["reason"]
    assert m["views"]["000"]["accepted"] and "180" not in m["views"]
    assert out.strip().splitlines()[-1] == str(manifest.parent)
