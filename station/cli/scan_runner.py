"""What `station scan` and `station calibrate platform` share: choosing the devices,
opening a session for them, and running the scan with the operator's display."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from station.cli.common import err_console

if TYPE_CHECKING:
    from station.config import StationConfig
    from station.device_wiring import StationDevices
    from station.scan_controller import ScanOutcome
    from station.session_writer import SessionWriter


def build_devices(cfg: StationConfig, tree_id: int, scene: Path | None, sim_platform: bool,
                  sim_camera: bool) -> StationDevices:
    """The real devices, or (any --sim flag) the simulated ones; nothing is touched yet."""
    if sim_platform or sim_camera:
        from station.cli.sim_wiring import SceneError, sim_devices
        from station.errors import ConfigError

        try:
            return sim_devices(cfg, tree_id, scene, sim_platform, sim_camera)
        except SceneError as exc:
            # The simulated station is built from the operator's settings and scene file:
            # a scene it cannot build is bad input (exit 2), not a device fault.
            raise ConfigError(f"simulated station: {exc}") from None
    from station.device_wiring import real_devices

    return real_devices(cfg)


def new_session(cfg: StationConfig, devices: StationDevices, tree_id: int,
                root: Path, purpose: str = "tree") -> SessionWriter:
    from station.session_writer import SessionWriter

    return SessionWriter.create(
        root, tree_id, cfg.to_dict(), list(cfg.scan.view_angles_deg),
        simulated=devices.simulated,
        simulation=devices.manifest_extra if devices.simulated else None, purpose=purpose,
    )


def run_with_display(cfg: StationConfig, devices: StationDevices, writer: SessionWriter,
                     title: str, resumed: bool = False) -> ScanOutcome:
    """Capture the session's missing views; the writer is closed afterwards, the devices
    are left to the caller (it shuts them down)."""
    from station.cli.scan_display import RichScanDisplay
    from station.scan_controller import FanOut, ScanPlan, run_scan

    try:
        devices.on_session(writer)
        display = RichScanDisplay(err_console)
        err_console.print(
            f"[bold]{title}[/]: views {', '.join(lbl for lbl, _ in writer.missing_views())}"
            f"{' (simulated station)' if devices.simulated else ''} -> {writer.directory}",
            soft_wrap=True,
        )
        outcome = run_scan(devices.platform, devices.camera, writer, ScanPlan.from_config(cfg),
                           FanOut(display, *devices.observers), resumed=resumed)
    finally:
        writer.close()
    display.outcome(outcome)
    return outcome
