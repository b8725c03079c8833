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
    expected_errors,
    fail,
    fail_line,
    load_station_config,
    parse_tree_id,
    print_result_path,
    resume_command,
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

    The session's path is the last line of stdout, however the scan ends once its
    directory exists.
    """
    from station.interrupts import stop_signals_deferred

    setup_logging(verbose, trace_serial)
    set_ = [*(set_ or []), *device_overrides(camera, pipeline)]
    session: list[Path] = []  # the session directory, once it exists
    try:
        with expected_errors():
            outcome = _scan(tree, (sim or sim_platform, sim or sim_camera), scene, resume,
                            config, set_, sessions, session)
        code = _scan_exit_code(outcome)
        if code == exit_codes.OK and process:
            code = _process(outcome, config, set_)
    finally:
        # The contract holds on every way out; a second signal waits until it is written.
        with stop_signals_deferred():
            if session:
                print_result_path(session[0])
    raise typer.Exit(code)


def _scan_exit_code(outcome: ScanOutcome) -> int:
    """How the scan ended, as an exit status, with the way forward on stderr."""
    from station.interrupts import exit_code_for_signal, mark_reported

    if outcome.ok:
        return exit_codes.OK
    if outcome.missing:
        forward = f"resume it: {resume_command(outcome.session_dir, outcome.simulated)}"
    else:  # every view is in (the fault came on the way back to 0 deg)
        forward = f"every view is stored; process it: station process {outcome.session_dir}"
    fail_line(f"scan {outcome.outcome}: {outcome.reason}; {forward}")
    if outcome.outcome == "interrupted":
        mark_reported()
        return exit_code_for_signal(outcome.signum or 2)
    return exit_codes.DEVICE if outcome.device_missing else exit_codes.SCAN_INCOMPLETE


def _process(outcome: ScanOutcome, config: Path | None, set_: list[str] | None) -> int:
    """Process the new session (with the same --config/--set); the capture is kept
    whatever happens here."""
    from calibration.errors import CalibrationError
    from drivers.errors import DeviceError
    from station.cli.verdict_display import show_verdict
    from station.errors import StationError, StorageError
    from station.processing import process_session

    session_dir = outcome.session_dir
    keep = f"the capture is kept: station process {session_dir}"
    try:
        if outcome.simulated:
            from station.cli.sim_wiring import enter_phase

            enter_phase("processing")
        from station.config import fixed_section_of
        from station.disk_space import PROCESSING_BYTES, require_free_space

        require_free_space(session_dir, PROCESSING_BYTES, "the results")
        # The capture keys were applied to the capture; processing takes the rest.
        overrides = [o for o in set_ or [] if fixed_section_of(o) is None]
        with err_console.status("processing") as status:
            result = process_session(session_dir, None, config, overrides,
                                     progress=lambda s: status.update(f"processing: {s}"))
    except (StationError, CalibrationError, StorageError, DeviceError) as exc:
        fail_line(f"processing failed: {exc}; {keep}")
        return exit_codes.QUALITY
    except KeyboardInterrupt as exc:
        from station.interrupts import describe, exit_code_for_signal, mark_reported, signal_of

        mark_reported()
        fail_line(f"interrupted ({describe(signal_of(exc))}) while processing; {keep}")
        return exit_code_for_signal(signal_of(exc))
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
    session: list[Path],
) -> ScanOutcome:
    from station.cli.scan_runner import build_devices, new_session, run_with_display
    from station.config import load_config
    from station.disk_space import SCAN_BYTES_PER_VIEW, require_free_space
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
    if scene is not None and scene.suffix.lower() not in (".ply", ".obj"):
        fail(f"scene file {scene} must be a PLY or OBJ triangle mesh", exit_codes.BAD_INPUT)

    existing = None
    if resume is not None:
        if resume.is_dir():
            session.append(resume)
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

    if existing is not None:
        done = _already_complete(existing.directory)
        if done is not None:
            return done
        views = len(SessionWriter.missing_of(existing.manifest))
        require_free_space(existing.directory, views * SCAN_BYTES_PER_VIEW,
                           f"the {views} missing view(s)")
    else:
        views = len(cfg.scan.view_angles_deg)
        require_free_space(Path(cfg.storage.sessions_root), views * SCAN_BYTES_PER_VIEW,
                           f"a scan of {views} view(s)")
    devices = build_devices(cfg, tree_id, scene, sim_platform, sim_camera)
    try:
        if existing is not None:
            writer = SessionWriter.resume(existing.directory)
        else:
            writer = new_session(cfg, devices, tree_id, Path(cfg.storage.sessions_root))
            session.append(writer.directory)
        outcome = run_with_display(cfg, devices, writer, f"tree {tree_id}",
                                   resumed=existing is not None)
    finally:
        devices.shutdown()
    return outcome


def _already_complete(directory: Path) -> ScanOutcome | None:
    """A resumed session with every view: its status is repaired (a scan killed after
    its last view stays in_progress) and it goes on to processing."""
    from station.scan_controller import ScanOutcome
    from station.session_writer import SessionWriter

    writer = SessionWriter.resume(directory)
    try:
        if writer.missing_views():
            return None
        writer.mark_complete()
    finally:
        writer.close()
    captured = [lbl for lbl, v in writer.manifest["views"].items() if v["accepted"]]
    err_console.print(f"session {directory} already has every view"
                      f"{'; its status is repaired' if writer.repaired else ''}",
                      soft_wrap=True, markup=False)
    return ScanOutcome("complete", "every view was already captured", directory, captured,
                       [], simulated=bool(writer.manifest.get("simulated")))
