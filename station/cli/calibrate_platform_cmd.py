"""`station calibrate platform`: scan the target balls at several platform angles, fit
the rotation axis and the view-0 camera pose, store them as the "platform" calibration.

Joins the `station calibrate` group through calibrate_cmd.py.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from station.cli import exit_codes
from station.cli.common import (
    ConfigOption,
    SessionsOption,
    SetOption,
    SimOption,
    TraceSerialOption,
    err_console,
    escape,
    expected_errors,
    fail,
    load_station_config,
    parse_tree_id,
    print_result_path,
    setup_logging,
)

if TYPE_CHECKING:
    from calibration.platform_fit import PlatformCalibration
    from station.config import StationConfig

DEFAULT_ANGLES = "0,60,120,180,240,300"
SESSIONS_SUBDIR = "calibration"  # calibration scans stay apart from the trees' sessions


def parse_angles(text: str) -> list[float]:
    """'0,60,120' -> [0.0, 60.0, 120.0]: at least 3 distinct angles in [0, 360), 0 among
    them (view 0 is the reference)."""
    try:
        angles = [float(part) for part in text.replace(" ", "").split(",") if part]
    except ValueError:
        fail(f"--angles {text!r} must be degrees separated by commas, e.g. {DEFAULT_ANGLES}",
             exit_codes.BAD_INPUT)
    if any(not 0.0 <= a < 360.0 for a in angles):
        fail(f"--angles {text!r}: every angle must be in 0-360 deg", exit_codes.BAD_INPUT)
    if len({round(a) for a in angles}) != len(angles):
        fail(f"--angles {text!r} repeats an angle (to the whole degree)", exit_codes.BAD_INPUT)
    if len(angles) < 3:
        fail(f"--angles {text!r}: the axis needs at least 3 platform angles",
             exit_codes.BAD_INPUT)
    if 0.0 not in angles:
        fail(f"--angles {text!r} must include 0 (the view-0 camera pose is calibrated)",
             exit_codes.BAD_INPUT)
    return angles


def platform(
    angles: Annotated[str, typer.Option(
        "--angles", help="Platform angles to scan, degrees, comma-separated (0 included).")
    ] = DEFAULT_ANGLES,
    sim: SimOption = False,
    tree: Annotated[str, typer.Option(
        "--tree", help="With --sim: the simulated orchard scene (a tree id).")] = "1",
    config: ConfigOption = None,
    set_: SetOption = None,
    sessions: SessionsOption = None,
    verbose: Annotated[bool, typer.Option("--verbose", "-v", help="Log device traffic.")
                       ] = False,
    trace_serial: TraceSerialOption = None,
) -> None:
    """Calibrate the platform: scan the three target balls at several platform angles,
    fit the rotation axis and the view-0 camera pose, and store them for this camera.

    The saved calibration file's path is the last line of stdout.
    """
    setup_logging(verbose, trace_serial)
    with expected_errors():
        angle_list = parse_angles(angles)
        tree_id = parse_tree_id(tree)
        sets = [*(set_ or []), f"scan.view_angles_deg={json.dumps(angle_list)}"]
        cfg = load_station_config(config, sets, sessions)
        session_dir = _scan(cfg, sim, tree_id)
        from calibration.store import save_calibration
        from station.platform_calibration import (
            calibrate_platform_from_session,
            platform_payload,
        )

        with err_console.status("fitting the platform axis"):
            result = calibrate_platform_from_session(session_dir, cfg.targets.ball_radius, cfg,
                                                     cfg.platform_fit)
        serial = str(result.source.get("camera_serial") or "")
        if not serial:
            fail(f"session {session_dir} does not record the camera's serial: the "
                 "calibration cannot be stored", exit_codes.BAD_INPUT)
        _show(result, serial)
        path = save_calibration(cfg.calibration.root_path(), serial, "platform",
                                platform_payload(result))
        err_console.print(f"saved the platform calibration of camera {serial} "
                          f"(scan: {session_dir})", soft_wrap=True)
    print_result_path(path)


def _scan(cfg: StationConfig, sim: bool, tree_id: int) -> Path:
    """One calibration session with the normal scan machinery; its directory."""
    from station.cli.scan_runner import build_devices, new_session, run_with_display

    devices = build_devices(cfg, tree_id, None, sim, sim)
    try:
        writer = new_session(cfg, devices, tree_id,
                             Path(cfg.storage.sessions_root) / SESSIONS_SUBDIR,
                             purpose="platform calibration")
        outcome = run_with_display(cfg, devices, writer, "platform calibration")
    finally:
        devices.shutdown()
    if outcome.outcome == "interrupted":
        from station.interrupts import exit_code_for_signal, mark_reported

        mark_reported()
        fail(f"calibration scan interrupted: {outcome.reason}",
             exit_code_for_signal(outcome.signum or exit_codes.INTERRUPTED - 128))
    if not outcome.ok:
        fail(f"calibration scan incomplete ({outcome.session_dir}): {outcome.reason}",
             exit_codes.DEVICE if outcome.device_missing else exit_codes.SCAN_INCOMPLETE)
    return outcome.session_dir


def _mm(v: float) -> str:
    return f"{v * 1000:.2f} mm"


def _show(result: PlatformCalibration, serial: str) -> None:
    from rich.table import Table

    summary = Table(title=f"platform calibration of camera {serial}", title_justify="left",
                    show_header=False)
    summary.add_column("what")
    summary.add_column("value", overflow="fold")
    p, d = result.axis.point, result.axis.direction
    summary.add_row("axis tilt from the camera's vertical",
                    f"{result.axis_tilt_from_camera_vertical_deg:.3f} deg")
    summary.add_row("axis tilt from the ground normal",
                    f"{result.axis_tilt_from_ground_normal_deg:.3f} deg")
    summary.add_row("axis (camera frame)",
                    f"through ({p[0]:+.4f}, {p[1]:+.4f}, {p[2]:+.4f}) m, "
                    f"direction ({d[0]:+.4f}, {d[1]:+.4f}, {d[2]:+.4f})")
    c = result.view0_pose[:3, 3]
    summary.add_row("view-0 camera (station frame)",
                    f"({c[0]:+.4f}, {c[1]:+.4f}, {c[2]:+.4f}) m, "
                    f"{float((c[:2] ** 2).sum() ** 0.5):.4f} m from the axis")
    summary.add_row("ball residuals", f"RMS {_mm(result.rms_residual_m)}, "
                                      f"max {_mm(result.max_residual_m)}")
    err_console.print(summary)
    angles = Table(title="platform angles", title_justify="left")
    for column in ("view", "commanded", "estimated", "error", "balls", "max residual"):
        angles.add_column(column, justify="right")
    for v in result.views:
        if v.estimated_deg is None:
            angles.add_row(v.label, f"{v.commanded_deg:.2f}°", "not used", "", str(v.balls), "")
            continue
        angles.add_row(v.label, f"{v.commanded_deg:.2f}°", f"{v.estimated_deg:.3f}°",
                       f"{v.error_deg:+.3f}°", str(v.balls),
                       _mm(max(v.residuals_m)) if v.residuals_m else "")
    err_console.print(angles)
    for note in result.notes:
        err_console.print(f"[yellow]note:[/] {escape(note)}", soft_wrap=True)
