"""`station scan`: capture a tree's views into a new session (or resume one)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

if TYPE_CHECKING:
    from station.scan_controller import ScanOutcome

from station.cli import exit_codes
from station.cli.common import (
    CameraSerialOption,
    ConfigOption,
    PipelineOption,
    SessionsOption,
    SetOption,
    SimOption,
    TraceSerialOption,
    device_overrides,
    err_console,
    escape,
    expected_errors,
    fail,
    load_station_config,
    parse_tree_id,
    print_result_path,
    setup_logging,
)


def scan(
    tree: Annotated[str | None, typer.Option("--tree", help="Tree id: a positive integer.",
                                             show_default=False)] = None,
    sim: SimOption = False,
    sim_platform: Annotated[bool, typer.Option(
        "--sim-platform", help="Simulated platform only (bench test with a real camera).")
    ] = False,
    sim_camera: Annotated[bool, typer.Option(
        "--sim-camera", help="Simulated camera only (bench test with a real platform).")
    ] = False,
    scene: Annotated[Path | None, typer.Option(
        "--scene", help="With --sim: render this triangle mesh (PLY/OBJ, station frame, m).",
        show_default=False)] = None,
    resume: Annotated[Path | None, typer.Option(
        "--resume", help="Capture only the missing views of this session.",
        show_default=False)] = None,
    config: ConfigOption = None,
    set_: SetOption = None,
    sessions: SessionsOption = None,
    camera: CameraSerialOption = None,
    pipeline: PipelineOption = None,
    process: Annotated[bool, typer.Option(
        "--process/--no-process", help="Process the session once every view is in.")] = True,
    verbose: Annotated[bool, typer.Option("--verbose", "-v", help="Log device traffic.")] = False,
    trace_serial: TraceSerialOption = None,
) -> None:
    """Scan one tree: turn the platform, capture every view, store a session, and (unless
    --no-process) find its pruning points.

    The session's path is the last line of stdout.
    """
    setup_logging(verbose, trace_serial)
    set_ = [*(set_ or []), *device_overrides(camera, pipeline)]
    with expected_errors():
        outcome = _scan(tree, (sim or sim_platform, sim or sim_camera), scene, resume, config,
                        set_, sessions)
    if outcome is None:
        return
    if outcome.outcome == "interrupted":
        print_result_path(outcome.session_dir)
        raise typer.Exit(exit_codes.INTERRUPTED)
    if not outcome.ok:
        print_result_path(outcome.session_dir)
        raise typer.Exit(exit_codes.DEVICE if outcome.device_missing
                         else exit_codes.SCAN_INCOMPLETE)
    code = _process(outcome.session_dir, config, set_) if process else exit_codes.OK
    print_result_path(outcome.session_dir)
    raise typer.Exit(code)


def _process(session_dir: Path, config: Path | None, set_: list[str] | None) -> int:
    """Process the new session (with the same --config/--set); the capture is kept
    whatever happens here."""
    from calibration.errors import CalibrationError
    from drivers.errors import DeviceError
    from station.cli.verdict_display import show_verdict
    from station.errors import StationError
    from station.processing import process_session

    try:
        with err_console.status("processing") as status:
            result = process_session(session_dir, None, config, list(set_ or []),
                                     progress=lambda s: status.update(f"processing: {s}"))
    except (StationError, CalibrationError, DeviceError) as exc:
        err_console.print(f"[bold red]error:[/] processing failed: {escape(str(exc))}",
                          soft_wrap=True)
        err_console.print(f"the capture is kept: station process {escape(str(session_dir))}")
        return exit_codes.QUALITY
    show_verdict(err_console, result)
    return exit_codes.OK if result.ok else exit_codes.QUALITY


def _scan(
    tree: str | None,
    simulated: tuple[bool, bool],
    scene: Path | None,
    resume: Path | None,
    config: Path | None,
    set_: list[str] | None,
    sessions: Path | None,
) -> ScanOutcome | None:
    from station.cli.scan_runner import build_devices, new_session, run_with_display
    from station.config import load_config
    from station.session_loader import load_session
    from station.session_writer import SessionWriter

    # Everything the operator typed is checked before any device is touched.
    if tree is None and resume is None:
        fail("--tree is required (for example: station scan --tree 12 --sim)",
             exit_codes.BAD_INPUT)
    tree_id = parse_tree_id(tree) if tree is not None else None
    sim_platform, sim_camera = simulated
    sim = sim_platform or sim_camera
    if scene is not None and not sim_camera:
        fail("--scene renders a simulated scene: add --sim", exit_codes.BAD_INPUT)
    if scene is not None and not scene.is_file():
        fail(f"scene file {scene} does not exist", exit_codes.BAD_INPUT)

    existing = None
    if resume is not None:
        existing = load_session(resume, verify_checksums=True)
        if tree_id is not None and tree_id != existing.tree_id:
            fail(f"--tree {tree_id} does not match session {resume} (tree {existing.tree_id})",
                 exit_codes.BAD_INPUT)
        tree_id = existing.tree_id
        sim_info = existing.manifest.get("simulation") or {}
        if existing.manifest.get("simulated") and not sim:
            fail(f"session {resume} was captured on the simulated station: add --sim",
                 exit_codes.BAD_INPUT)
        if scene is None and sim_info.get("sim_scene", "procedural") != "procedural":
            scene = Path(sim_info["sim_scene"])
        overrides = list(set_ or [])
        if sessions is not None:
            overrides.append(f"storage.sessions_root={json.dumps(str(sessions))}")
        cfg = load_config(config, overrides, base=existing.manifest["config"])
    else:
        cfg = load_station_config(config, set_, sessions)
    assert tree_id is not None

    devices = build_devices(cfg, tree_id, scene, sim_platform, sim_camera)
    try:
        if existing is not None:
            writer = SessionWriter.resume(existing.directory)
            if not writer.missing_views():
                writer.close()
                err_console.print(f"session {existing.directory} already has every view")
                print_result_path(existing.directory)
                return None
        else:
            writer = new_session(cfg, devices, tree_id, Path(cfg.storage.sessions_root))
        outcome = run_with_display(cfg, devices, writer, f"tree {tree_id}",
                                   resumed=existing is not None)
    finally:
        devices.shutdown()
    return outcome
