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
