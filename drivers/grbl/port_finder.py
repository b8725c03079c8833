"""Finding the platform's serial port so a USB adapter is found again after a reboot.

`platform.port` takes a device path (/dev/ttyACM0), a pyserial URL (socket://..., rfc2217://,
spy://...), or `usb:VID:PID[:SERIAL]` (hex ids, as `station doctor` prints them), which is
matched against serial.tools.list_ports.comports() every time the station connects.
"""

from __future__ import annotations

from dataclasses import dataclass

from serial.tools import list_ports

from drivers.errors import PortError, PortNotFoundError

USB_PREFIX = "usb:"


@dataclass(frozen=True)
class PortCandidate:
    device: str
    description: str
    vid: int | None
    pid: int | None
    serial_number: str | None
    location: str | None

    @property
    def spec(self) -> str:
        """The `platform.port` value that finds this port again."""
        if self.vid is None or self.pid is None:
            return self.device
        base = f"{USB_PREFIX}{self.vid:04x}:{self.pid:04x}"
        return f"{base}:{self.serial_number}" if self.serial_number else base


def list_candidates() -> list[PortCandidate]:
    return [
        PortCandidate(p.device, p.description or "", p.vid, p.pid, p.serial_number, p.location)
        for p in sorted(list_ports.comports(), key=lambda p: p.device)
    ]


def parse_usb_spec(spec: str) -> tuple[int, int, str | None]:
    parts = spec[len(USB_PREFIX):].split(":", 2)
    try:
        vid, pid = int(parts[0], 16), int(parts[1], 16)
    except (IndexError, ValueError):
        raise PortError(
            f"platform.port {spec!r} must look like usb:VID:PID or usb:VID:PID:SERIAL with "
            "hex ids (e.g. usb:2341:0043); station doctor lists the ports"
        ) from None
    return vid, pid, parts[2] if len(parts) > 2 and parts[2] else None


def resolve_port(spec: str, candidates: list[PortCandidate] | None = None) -> str:
    """The device path or URL to open for `spec`."""
    if not spec.startswith(USB_PREFIX):
        return spec
    vid, pid, serial_number = parse_usb_spec(spec)
    found = candidates if candidates is not None else list_candidates()
    matches = [c for c in found if c.vid == vid and c.pid == pid
               and (serial_number is None or c.serial_number == serial_number)]
    if not matches:
        listed = ", ".join(f"{c.device} ({c.spec})" for c in found) or "none"
        raise PortNotFoundError(
            f"no serial port matches {spec} (connected: {listed}); plug the platform in or "
            "correct platform.port"
        )
    if len(matches) > 1:
        listed = ", ".join(f"{c.device} ({c.spec})" for c in matches)
        raise PortError(
            f"{len(matches)} ports match {spec}: {listed}; add the serial number "
            "(usb:VID:PID:SERIAL) to choose one"
        )
    return matches[0].device
