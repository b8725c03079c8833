"""`station doctor`: list ports and cameras, try to connect, say what to do."""

from __future__ import annotations

from typing import Annotated

import typer

from station.cli import exit_codes
from station.cli.common import (
    CameraSerialOption,
    ConfigOption,
    PipelineOption,
    SetOption,
    SimOption,
    TraceSerialOption,
    device_overrides,
    err_console,
    escape,
    expected_errors,
    load_station_config,
    setup_logging,
)


def doctor(
    sim: SimOption = False,
    config: ConfigOption = None,
    set_: SetOption = None,
    camera: CameraSerialOption = None,
    pipeline: PipelineOption = None,
    verbose: Annotated[bool, typer.Option("--verbose", "-v", help="Log device traffic.")
                       ] = False,
    trace_serial: TraceSerialOption = None,
) -> None:
    """Check the station's devices (or, with --sim, the simulated pair)."""
    from rich.console import Console
    from rich.table import Table

    from station import doctor as checks

    setup_logging(verbose, trace_serial)
    with expected_errors():
        cfg = load_station_config(config, [*(set_ or []), *device_overrides(camera, pipeline)])
        findings: list[checks.Finding] = []
        if sim:
            from station.cli.sim_wiring import sim_devices

            devices = sim_devices(cfg, tree_id=1, scene_path=None)
            try:
                findings.append(checks.platform_finding(
                    devices.platform, "simulated platform (GRBL emulator on a pty)", True))
                findings.append(checks.camera_finding(devices.camera, "simulated Kinect V2"))
            finally:
                devices.shutdown()
        else:
            from drivers.grbl.platform import GrblPlatform
            from station.device_wiring import grbl_settings

            findings += checks.serial_port_findings()
            findings.append(checks.platform_finding(
                GrblPlatform(grbl_settings(cfg.platform)),
                f"platform at {cfg.platform.port}", False))
            findings += checks.camera_findings(cfg.camera)
    table = Table(title="station doctor" + (" (simulated)" if sim else ""),
                  title_justify="left")
    for column in ("item", "", "detail", "what to do"):
        table.add_column(column, overflow="fold")
    for f in findings:
        table.add_row(escape(f.item), "[green]ok[/]" if f.ok else "[red]no[/]",
                      escape(f.detail), escape(f.advice))
    Console().print(table)
    if not all(f.ok for f in findings):
        err_console.print("[yellow]some checks failed: see 'what to do'[/]")
        raise typer.Exit(exit_codes.DEVICE)
