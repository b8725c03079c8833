from pathlib import Path

from station.config import load_config
from station.scan_controller import ScanPlan, run_scan
from station.session_loader import load_session
from station.session_writer import SessionWriter
from tests.station.fakes import FakeCamera, FakePlatform

PLAN = ScanPlan(burst_frames=3, settle_s=0.0, capture_retries=1)


def _writer(root: Path) -> SessionWriter:
    return SessionWriter.create(root, 3, load_config().to_dict(), [0.0, 180.0], simulated=True)


def test_complete_scan_visits_each_view_and_returns_to_zero(tmp_path: Path) -> None:
    platform, camera, writer = FakePlatform(), FakeCamera(), _writer(tmp_path)
    outcome = run_scan(platform, camera, writer, PLAN)
    writer.close()
    assert outcome.ok and outcome.captured == ["000", "180"] and outcome.missing == []
    assert platform.moves == [0.0, 180.0, 0.0]
    assert platform.stopped == 0 and platform.closed >= 1 and camera.closed == 1
    m = load_session(writer.directory).manifest
    assert m["status"] == "complete"
    assert m["runs"][-1]["outcome"] == "complete"
    assert m["devices"]["camera"]["serial"] == "FAKE01"
    assert m["camera_params"]["ir"]["fx"] > 300
    assert {c["name"] for c in m["views"]["180"]["checks"]} >= {
        "platform_position", "valid_depth_fraction", "sequence_continuous", "color_not_blank"}
    assert set(m["views"]["180"]["timing_s"]) >= {"move", "capture", "checks", "write"}


def test_device_fault_keeps_captured_views_and_stops_platform(tmp_path: Path) -> None:
    platform, camera, writer = FakePlatform(fail_at_deg=180.0), FakeCamera(), _writer(tmp_path)
    outcome = run_scan(platform, camera, writer, PLAN)
    writer.close()
    assert outcome.outcome == "failed" and "ALARM:1" in outcome.reason
    assert "view 180" in outcome.reason
    assert outcome.captured == ["000"] and outcome.missing == ["180"]
    assert platform.stopped == 1 and camera.closed == 1
    m = load_session(writer.directory).manifest
    assert m["status"] == "incomplete" and m["runs"][-1]["outcome"] == "failed"


def test_ctrl_c_is_recorded_and_resume_captures_only_missing_views(tmp_path: Path) -> None:
    platform, writer = FakePlatform(interrupt_at_deg=180.0), _writer(tmp_path)
    outcome = run_scan(platform, FakeCamera(), writer, PLAN)
    writer.close()
    assert outcome.outcome == "interrupted" and "Ctrl-C" in outcome.reason
    assert platform.stopped == 1

    again = FakePlatform()
    writer2 = SessionWriter.resume(writer.directory)
    outcome2 = run_scan(again, FakeCamera(seed=1), writer2, PLAN, resumed=True)
    writer2.close()
    assert outcome2.ok
    assert again.moves == [180.0, 0.0]  # view 000 was not captured again
    m = load_session(writer.directory).manifest
    assert [r["outcome"] for r in m["runs"]] == ["interrupted", "complete"]
    assert m["runs"][1]["resumed"] is True


def test_failed_checks_retry_then_accept(tmp_path: Path) -> None:
    camera, writer = FakeCamera(blank_bursts=1), _writer(tmp_path)
    outcome = run_scan(FakePlatform(), camera, writer, PLAN)
    writer.close()
    assert outcome.ok
    view = load_session(writer.directory).manifest["views"]["000"]
    assert view["attempt"] == 2
    assert view["earlier_attempts"][0]["attempt"] == 1
    failed = [c for c in view["earlier_attempts"][0]["checks"] if not c["passed"]]
    assert [c["name"] for c in failed] == ["color_not_blank"]


def test_checks_failing_every_retry_end_the_scan_incomplete(tmp_path: Path) -> None:
    camera, writer = FakeCamera(blank_bursts=10), _writer(tmp_path)
    outcome = run_scan(FakePlatform(), camera, writer, PLAN)
    writer.close()
    assert outcome.outcome == "failed"
    assert "failed their checks" in outcome.reason and "contrast" in outcome.reason
    assert outcome.missing == ["000", "180"]


def test_platform_in_the_wrong_place_is_not_accepted(tmp_path: Path) -> None:
    writer = _writer(tmp_path)
    outcome = run_scan(FakePlatform(report_offset_deg=2.0), FakeCamera(), writer, PLAN)
    writer.close()
    assert not outcome.ok and "platform reports" in outcome.reason
