"""`station process`: sessions (or a cloud from elsewhere) -> pruning points and report."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from station.cli import exit_codes
from station.cli.common import (
    ConfigOption,
    SetOption,
    err_console,
    expected_errors,
    fail,
    print_result_path,
    progress_status,
    setup_logging,
)
from station.disk_space import PROCESSING_BYTES, require_free_space

MAX_JOBS = 64
SCHEDULER_TIMEOUT_S = 10.0

if TYPE_CHECKING:
    from station.process_outcome import ProcessOutcome


def process(
    sources: Annotated[list[Path] | None, typer.Argument(
        help="Session directories, or sessions roots holding many.", show_default=False)] = None,
    cloud: Annotated[Path | None, typer.Option(
        "--cloud", help="A tree cloud (PLY, PCD, XYZ, text) in the station frame, metres.",
        show_default=False)] = None,
    out: Annotated[Path | None, typer.Option(
        "--out", help="Results directory (default: SESSION/results).", show_default=False)] = None,
    jobs: Annotated[int, typer.Option("--jobs", "-j",
                                      help=f"Sessions processed in parallel (1-{MAX_JOBS}): "
                                      "N > 1 starts a Dask LocalCluster of N worker "
                                      "processes.")] = 1,
    scheduler: Annotated[str | None, typer.Option(
        "--scheduler", help="Send one task per session to this running Dask scheduler "
        "(tcp://HOST:8786); sessions must be on a path every worker sees.",
        show_default=False)] = None,
    scheduler_timeout: Annotated[float, typer.Option(
        "--scheduler-timeout", help="Seconds to wait for the --scheduler to answer before "
        "giving up.")] = SCHEDULER_TIMEOUT_S,
    force: Annotated[bool, typer.Option(
        "--force", help="Reprocess sessions whose results are current for this "
        "configuration (batch runs skip them).")] = False,
    sweep: Annotated[list[str] | None, typer.Option(
        "--sweep", help="Process every value of a key, e.g. --sweep "
        "skeleton.search_radius=0.06,0.082,0.1 (repeatable: every combination); each "
        "variant writes SESSION/results-KEY=VALUE/ and a sweep CSV compares them.",
        show_default=False)] = None,
    config: ConfigOption = None,
    set_: SetOption = None,
    verbose: Annotated[bool, typer.Option("--verbose", "-v")] = False,
) -> None:
    """Find the pruning points: registered cloud, skeleton, model and report."""
    setup_logging(verbose)
    overrides = list(set_ or [])
    with expected_errors():
        if not 1 <= jobs <= MAX_JOBS:
            fail(f"--jobs {jobs}: give a number of parallel jobs from 1 to {MAX_JOBS}",
                 exit_codes.BAD_INPUT)
        if not scheduler_timeout > 0:
            fail(f"--scheduler-timeout {scheduler_timeout:g}: give a number of seconds > 0",
                 exit_codes.BAD_INPUT)
        _refuse_capture_overrides(overrides, cloud is not None)
        if cloud is not None:
            if sources:
                fail("give either --cloud FILE or session directories, not both",
                     exit_codes.BAD_INPUT)
            if out is None:
                fail("--cloud needs --out DIR for its results", exit_codes.BAD_INPUT)
            if sweep or scheduler:
                fail("--sweep and --scheduler take sessions, not --cloud", exit_codes.BAD_INPUT)
            if cloud.is_dir():
                fail(f"--cloud {cloud} is a directory: give a cloud file (PLY, PCD, XYZ, "
                     "text); for a session directory: station process DIR",
                     exit_codes.BAD_INPUT)
            require_free_space(out, PROCESSING_BYTES, "the results")
            from station.processing import process_cloud

            with progress_status("processing cloud") as status:
                outcome = process_cloud(cloud, out, config, overrides,
                                        lambda s: status.update(f"{cloud.name}: {s}"))
            _report(outcome)
            print_result_path(outcome.out_dir)
            raise typer.Exit(exit_codes.OK if outcome.ok else exit_codes.QUALITY)
        if not sources:
            fail("give a session directory (or --cloud FILE --out DIR)", exit_codes.BAD_INPUT)
        from station.session_index import find_session_dirs

        sessions: list[Path] = []
        for src in sources:
            if not src.is_dir():
                fail(f"{src} is not a directory", exit_codes.BAD_INPUT)
            found = find_session_dirs(src)
            if not found:
                fail(f"{src} holds no session (no manifest.json below it)", exit_codes.BAD_INPUT)
            sessions += found
        if out is not None and len(sessions) > 1:
            fail("--out takes one session; several write into their own results/",
                 exit_codes.BAD_INPUT)
        variants = None
        if sweep:
            from station.batch_runs import sweep_variants

            variants = sweep_variants(list(sweep))
        if out is not None and (variants or scheduler):
            fail("--out is for one session processed here; --sweep and --scheduler write "
                 "SESSION/results*/", exit_codes.BAD_INPUT)
        if len(sessions) == 1 and variants is None and scheduler is None:
            from station.processing import process_session

            require_free_space(out or sessions[0], PROCESSING_BYTES, "the results")

            with progress_status("processing") as status:
                outcome = process_session(sessions[0], out, config, overrides,
                                          lambda s: status.update(f"{sessions[0].name}: {s}"))
            _report(outcome)
            print_result_path(outcome.out_dir)
            raise typer.Exit(exit_codes.OK if outcome.ok else exit_codes.QUALITY)
    from station.cli.process_batch import run_batch

    table = None
    if variants is not None:
        root = sources[0] if sources else sessions[0]
        table = root / f"sweep-{'+'.join(sorted(variants[0].values))}.csv"
    with expected_errors():
        code = run_batch(sessions, config, overrides, jobs, scheduler, force, variants, table,
                         connect_timeout_s=scheduler_timeout)
    raise typer.Exit(code)


def _refuse_capture_overrides(overrides: list[str], cloud: bool) -> None:
    """A session's capture settings are what it was captured with: --set cannot change them."""
    from station.config import SESSION_FIXED_SECTIONS, fixed_section_of

    for text in overrides:
        section = fixed_section_of(text)
        if section is not None and not cloud:
            fail(f"--set {text}: the {section}.* keys are the session's (they describe its "
                 f"capture); station process takes processing keys only (not "
                 f"{', '.join(SESSION_FIXED_SECTIONS)})", exit_codes.BAD_INPUT)


def _report(outcome: ProcessOutcome) -> None:
    from station.cli.verdict_display import show_verdict

    show_verdict(err_console, outcome)
