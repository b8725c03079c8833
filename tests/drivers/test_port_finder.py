import pytest

from drivers.errors import PortError, PortNotFoundError
from drivers.grbl.port_finder import PortCandidate, parse_usb_spec, resolve_port

PORTS = [
    PortCandidate("/dev/ttyACM0", "Arduino Uno", 0x2341, 0x0043, "75830333", "1-1:1.0"),
    PortCandidate("/dev/ttyUSB0", "CH340", 0x1A86, 0x7523, None, "1-2:1.0"),
    PortCandidate("/dev/ttyUSB1", "CH340", 0x1A86, 0x7523, None, "1-3:1.0"),
]


def test_paths_and_urls_pass_through() -> None:
    assert resolve_port("/dev/ttyACM3", PORTS) == "/dev/ttyACM3"
    assert resolve_port("socket://127.0.0.1:2000", PORTS) == "socket://127.0.0.1:2000"


def test_usb_ids_find_the_port_again() -> None:
    assert resolve_port("usb:2341:0043", PORTS) == "/dev/ttyACM0"
    assert resolve_port("usb:2341:0043:75830333", PORTS) == "/dev/ttyACM0"
    assert PORTS[0].spec == "usb:2341:0043:75830333" and PORTS[1].spec == "usb:1a86:7523"


def test_no_match_lists_what_is_connected() -> None:
    with pytest.raises(PortNotFoundError, match="no serial port matches usb:2341:0043:OTHER"):
        resolve_port("usb:2341:0043:OTHER", PORTS)
    with pytest.raises(PortNotFoundError, match="/dev/ttyACM0"):
        resolve_port("usb:dead:beef", PORTS)


def test_ambiguous_ids_ask_for_the_serial_number() -> None:
    with pytest.raises(PortError, match="2 ports match usb:1a86:7523"):
        resolve_port("usb:1a86:7523", PORTS)


def test_malformed_spec_is_explained() -> None:
    with pytest.raises(PortError, match="must look like usb:VID:PID"):
        parse_usb_spec("usb:arduino")
