"""`station doctor` on the real path, with the Kinect library stood in for."""

import pytest

from drivers.kinect import freenect2_camera
from station import doctor
from station.config import CameraConfig
from tests.drivers.fake_pylibfreenect2 import make_module


def test_without_the_library_it_says_what_to_install(monkeypatch: pytest.MonkeyPatch) -> None:
    findings = doctor.camera_findings(CameraConfig())
    assert not findings[0].ok and "pylibfreenect2" in findings[0].detail
    assert "docs/hardware.md" in findings[0].advice


def test_lists_serials_and_takes_one_frame(monkeypatch: pytest.MonkeyPatch) -> None:
    module = make_module(serials=(b"000111", b"000222"))
    monkeypatch.setattr(freenect2_camera, "load_module", lambda: module)
    findings = doctor.camera_findings(CameraConfig(serial="000222"))
    by_item = {f.item: f for f in findings}
    assert by_item["Kinect V2 serials"].detail == "000111, 000222"
    frame = by_item["Kinect V2 000222"]
    assert frame.ok and "serial 000222" in frame.detail


def test_no_device_enumerated(monkeypatch: pytest.MonkeyPatch) -> None:
    module = make_module(serials=())
    monkeypatch.setattr(freenect2_camera, "load_module", lambda: module)
    findings = doctor.camera_findings(CameraConfig())
    assert not findings[-1].ok and "udev" in findings[-1].advice


def test_serial_ports_show_the_spec_to_find_them_again(monkeypatch: pytest.MonkeyPatch) -> None:
    from drivers.grbl import port_finder

    monkeypatch.setattr(port_finder, "list_candidates", lambda: [
        port_finder.PortCandidate("/dev/ttyACM0", "Arduino", 0x2341, 0x0043, "A1", None)])
    (finding,) = doctor.serial_port_findings()
    assert "2341:0043" in finding.detail and "platform.port=usb:2341:0043:A1" in finding.advice


def test_platform_finding_reports_what_the_board_had_and_what_was_done() -> None:
    from drivers.grbl.platform import GrblPlatform, GrblPlatformSettings
    from drivers.sim.grbl_emulator import GrblEmulator

    with GrblEmulator(max_rate_deg_per_min=360000, accel_deg_per_s2=100000) as board:
        board.configure(startup_lines=["G20"], offsets={0: (30.0,)})
        platform = GrblPlatform(GrblPlatformSettings(port=board.port, banner_timeout_s=1.0))
        finding = doctor.platform_finding(platform, "platform", try_move=True)
    assert finding.ok, finding.detail
    assert "startup block 'G20'" in finding.detail and "G21" in finding.detail
    assert "inch mode" in finding.detail
    assert "G54 X30.000" in finding.detail and "G53" in finding.detail
    assert "test move ok, now at 0.00°" in finding.detail
