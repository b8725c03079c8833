"""`station doctor`: what devices are there, what works, and what to do about the rest."""

from __future__ import annotations

import contextlib
import math
from dataclasses import dataclass

from drivers.errors import DeviceError, PortBusyError, PortNotFoundError
from drivers.protocols import Camera, Platform
from station.config import CameraConfig


@dataclass(frozen=True)
class Finding:
    item: str
    ok: bool
    detail: str
    advice: str = ""


def serial_port_findings() -> list[Finding]:
    from drivers.grbl.port_finder import list_candidates

    ports = list_candidates()
    if not ports:
        return [Finding("serial ports", False, "no serial ports found",
                        "plug in the platform's USB cable; check `dmesg` for the board")]
    findings = []
    for p in ports:
        ids = f"VID:PID {p.vid:04X}:{p.pid:04X}" if p.vid is not None else "no USB ids"
        findings.append(Finding(
            f"port {p.device}", True,
            f"{p.description or '?'}; {ids}; serial {p.serial_number or '-'}",
            f"to find it again after a reboot: --set platform.port={p.spec}",
        ))
    return findings


def camera_findings(cam_cfg: CameraConfig) -> list[Finding]:
    """The Kinect library, the enumerated serials, and one frame from the chosen one."""
    from drivers.errors import CameraUnavailableError
    from drivers.kinect.freenect2_camera import (
        Freenect2Camera,
        Freenect2Settings,
        available_pipelines,
        list_kinects,
        load_module,
    )

    try:
        module = load_module()
    except CameraUnavailableError:
        return [Finding("Kinect V2 library", False, "pylibfreenect2 cannot be imported",
                        "build libfreenect2, then pip install 'jujube-station[kinect]' "
                        "(docs/hardware.md); or use --sim")]
    findings = [Finding("Kinect V2 library", True,
                        "pylibfreenect2; pipelines " + ", ".join(available_pipelines(module)))]
    serials = list_kinects(module)
    if not serials:
        findings.append(Finding("Kinect V2", False, "no Kinect V2 enumerated",
                                "USB 3 port, udev rule 90-kinect2.rules then replug, "
                                "permissions (docs/hardware.md)"))
        return findings
    findings.append(Finding("Kinect V2 serials", True, ", ".join(serials),
                            "choose one with --set camera.serial=SERIAL"))
    camera = Freenect2Camera(Freenect2Settings(
        serial=cam_cfg.serial, pipeline=cam_cfg.pipeline,
        frame_timeout_s=cam_cfg.frame_timeout_s), module=module)
    findings.append(camera_finding(camera, f"Kinect V2 {cam_cfg.serial or serials[0]}"))
    return findings


def platform_finding(platform: Platform, label: str, try_move: bool) -> Finding:
    try:
        identity = platform.connect()
        detail = f"{identity.model} {identity.firmware} at {identity.address}"
        if try_move:
            platform.move_to(math.radians(5.0))
            platform.move_to(0.0)
            detail += f"; test move ok, now at {math.degrees(platform.position()):.2f}°"
        # What the driver found on the board (startup blocks, work offsets, inch mode)
        # and what it did about it.
        notes = "; ".join(getattr(platform, "notes", []))
        warnings = "; ".join(platform.warnings)
        if notes:
            detail += f"; found: {notes}"
        return Finding(label, True, detail + (f" (warning: {warnings})" if warnings else ""),
                       "clear the startup block ($N0=) or the offset in your G-code sender "
                       "if the board is shared; the station needs neither" if notes else "")
    except PortNotFoundError as exc:
        return Finding(label, False, str(exc),
                       "check the cable, or set platform.port (station doctor lists ports)")
    except PortBusyError as exc:
        return Finding(label, False, str(exc), "close the other program using the port")
    except DeviceError as exc:
        return Finding(label, False, str(exc),
                       "check the board runs GRBL 1.1 at 115200 baud and is not in alarm")
    finally:
        with contextlib.suppress(DeviceError):
            platform.close()


def camera_finding(camera: Camera, label: str) -> Finding:
    try:
        identity = camera.open()
        burst = camera.capture_burst(1)
        depth = burst.frames[0].depth_mm
        share = float((depth > 0).mean())
        return Finding(label, share > 0.05,
                       f"{identity.model} serial {identity.serial}; one frame with depth on "
                       f"{share:.0%} of pixels",
                       "" if share > 0.05 else "point the camera at the tree, 0.5-4.5 m away")
    except DeviceError as exc:
        return Finding(label, False, str(exc), "see docs/hardware.md")
    finally:
        with contextlib.suppress(DeviceError):
            camera.close()
