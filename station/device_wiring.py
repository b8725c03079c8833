"""Builds the real devices from the configuration (the `--sim` twin is in
station/cli/sim_wiring.py and is imported only when --sim is given)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from drivers.errors import PortNotFoundError
from drivers.grbl.platform import GrblPlatform, GrblPlatformSettings
from drivers.grbl.port_finder import USB_PREFIX, resolve_port
from drivers.protocols import Camera, Platform
from station.config import PlatformConfig, StationConfig
from station.session_writer import SessionWriter


@dataclass
class StationDevices:
    platform: Platform
    camera: Camera
    observers: list[Any] = field(default_factory=list)  # extra ScanObservers
    simulated: bool = False
    manifest_extra: dict[str, Any] = field(default_factory=dict)

    def on_session(self, writer: SessionWriter) -> None:
        """Called once the session exists (the sim records its ground truth there)."""

    def shutdown(self) -> None:
        """Release anything the wiring started (the emulator's thread for --sim)."""


def grbl_settings(cfg: PlatformConfig, port: str | None = None) -> GrblPlatformSettings:
    return GrblPlatformSettings(
        port=port or cfg.port, baudrate=cfg.baudrate, axis=cfg.axis,
        steps_per_degree=cfg.steps_per_degree, homing=cfg.homing,
        unlock_alarm=cfg.unlock_alarm, response_timeout_s=cfg.response_timeout_s,
        banner_timeout_s=cfg.banner_timeout_s, motion_timeout_s=cfg.motion_timeout_s,
        homing_timeout_s=cfg.homing_timeout_s, origin_deg=cfg.origin_deg,
        status_poll_s=cfg.status_poll_s, banner_settle_s=cfg.banner_settle_s,
    )


def real_camera(cfg: StationConfig) -> Camera:
    """The Kinect V2 over pylibfreenect2; fails here, before any device is touched, when
    the library is missing (the message says what to install)."""
    from drivers.kinect.freenect2_camera import Freenect2Camera, Freenect2Settings, load_module

    module = load_module()
    return Freenect2Camera(
        Freenect2Settings(serial=cfg.camera.serial, pipeline=cfg.camera.pipeline,
                          frame_timeout_s=cfg.camera.frame_timeout_s),
        module=module,
    )


def real_platform(cfg: StationConfig) -> Platform:
    """The GRBL platform; a port that is not there fails here, before a session exists."""
    port = cfg.platform.port
    if port.startswith(USB_PREFIX):
        resolve_port(port)  # raises PortNotFoundError listing what is connected
    elif "://" not in port and not Path(port).exists():
        raise PortNotFoundError(
            f"serial port {port} does not exist: plug the platform in, or set platform.port "
            "(station doctor lists the ports)"
        )
    return GrblPlatform(grbl_settings(cfg.platform))


def real_devices(cfg: StationConfig) -> StationDevices:
    camera = real_camera(cfg)  # fails before any device is touched
    return StationDevices(platform=real_platform(cfg), camera=camera)
