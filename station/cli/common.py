"""Options and error handling shared by the commands."""

from __future__ import annotations

import json
import logging
import re
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, NoReturn

import typer
from rich.console import Console
from rich.markup import escape

from calibration.errors import CalibrationError
from station.cli import exit_codes
from station.errors import ConfigError, InvalidTreeIdError, StationError, StorageError

if TYPE_CHECKING:
    from station.config import StationConfig

err_console = Console(stderr=True, highlight=False)


class _QuietStatus:
    """What `Console.status` gives, for a console that is not a terminal."""

    def update(self, status: str) -> None:
        pass


@contextmanager
def progress_status(text: str) -> Iterator[Any]:
    """A spinner on stderr while a long step runs, updated with `.update(text)`. Where
    stderr is not a terminal (a script, a batch, CI) rich's transient spinner shows
    nothing, so neither it (rich.status, rich.live: ~12 ms of imports) nor its refresh
    thread is started."""
    if not err_console.is_terminal:
        yield _QuietStatus()
        return
    with err_console.status(text) as status:
        yield status

ConfigOption = Annotated[
    Path | None,
    typer.Option("--config", help="TOML file overriding the defaults.", show_default=False),
]
SetOption = Annotated[
    list[str] | None,
    typer.Option(
        "--set", help="Override one key, e.g. --set scan.burst_frames=5 (repeatable).",
        show_default=False,
    ),
]
SessionsOption = Annotated[
    Path | None,
    typer.Option("--sessions", help="Sessions root (default: storage.sessions_root).",
                 show_default=False),
]
SimOption = Annotated[
    bool, typer.Option("--sim", help="Use the simulated platform and camera.")
]

CameraSerialOption = Annotated[
    str | None,
    typer.Option("--camera", help="Kinect serial to use when several are connected "
                 "(camera.serial).", show_default=False),
]
PipelineOption = Annotated[
    str | None,
    typer.Option("--pipeline", help="libfreenect2 pipeline: auto, cuda, cl, gl or cpu "
                 "(camera.pipeline).", show_default=False),
]


def device_overrides(camera: str | None, pipeline: str | None) -> list[str]:
    """--camera / --pipeline as the configuration overrides they stand for."""
    out = []
    if camera is not None:
        out.append(f"camera.serial={json.dumps(camera)}")
    if pipeline is not None:
        out.append(f"camera.pipeline={json.dumps(pipeline)}")
    return out


_TREE_ID = re.compile(r"[0-9]{1,12}")
MAX_TREE_ID = 999_999  # six digits; directories are tree-NNNN (wider ids widen them)


def parse_tree_id(text: str) -> int:
    """A tree id is a positive integer of at most 6 digits (1 to 999999)."""
    stripped = text.strip()
    if not _TREE_ID.fullmatch(stripped) or not 0 < int(stripped) <= MAX_TREE_ID:
        raise InvalidTreeIdError(
            f"tree id {text!r} must be a positive integer from 1 to {MAX_TREE_ID} "
            "(for example --tree 12)"
        )
    return int(stripped)


def fail(message: str, code: int) -> NoReturn:
    """One line on stderr; `message` is plain text (brackets are printed as they are)."""
    err_console.print(f"[bold red]error:[/] {escape(message)}", soft_wrap=True)
    raise typer.Exit(code)


def fail_line(message: str) -> None:
    """The one error line, without leaving (the caller decides the exit status)."""
    from rich.markup import escape

    err_console.print(f"[bold red]error:[/] {escape(message)}", soft_wrap=True)


def resume_command(session_dir: Path, simulated: bool) -> str:
    """The command that captures a session's missing views (--sim for a simulated one)."""
    return f"station scan --resume {session_dir}{' --sim' if simulated else ''}"


def table_console() -> Console:
    """stdout for tables: at a terminal its width; piped, wide enough that no line wraps."""
    if sys.stdout.isatty():
        return Console()
    return Console(width=10_000, no_color=True, highlight=False)


def interrupted(exc: BaseException) -> NoReturn:
    """The one line for a process told to stop; exit 128 + the signal (Ctrl-C: 130)."""
    from station.interrupts import describe, exit_code_for_signal, mark_reported, signal_of

    signum = signal_of(exc)
    mark_reported()
    fail(f"interrupted ({describe(signum)})", exit_code_for_signal(signum))


def exit_code_for(exc: BaseException) -> int:
    from drivers.errors import DeviceError

    if isinstance(exc, DeviceError):
        return exit_codes.DEVICE
    if getattr(exc, "exit_code", None) is not None:  # e.g. no tree in the cloud: QUALITY
        return int(exc.exit_code)  # type: ignore[attr-defined]
    if isinstance(exc, (ConfigError, InvalidTreeIdError, StationError, CalibrationError,
                        StorageError)):
        return exit_codes.BAD_INPUT
    return exit_codes.INTERNAL


@contextmanager
def expected_errors() -> Iterator[None]:
    """Turn the library's typed exceptions into one line on stderr and an exit code."""
    from drivers.errors import DeviceError

    try:
        yield
    except (StationError, CalibrationError, StorageError, DeviceError) as exc:
        fail(str(exc), exit_code_for(exc))
    except KeyboardInterrupt as exc:
        interrupted(exc)


TraceSerialOption = Annotated[
    Path | None,
    typer.Option("--trace-serial", help="Write every line sent to and received from the "
                 "GRBL board to FILE, with timestamps (to send with a bug report).",
                 show_default=False, metavar="FILE"),
]
SERIAL_TRACE_LOGGER = "drivers.grbl.serial"  # drivers/grbl/protocol.py logs every line here
# libfreenect2's own messages ([Info] ...) go through this logger; shown with -v only.
KINECT_LIBRARY_LOGGER = "drivers.kinect.libfreenect2"


def setup_logging(verbose: bool, trace_serial: Path | None = None) -> None:
    """WARNING and up on stderr (everything with -v, the serial trace included); with
    `trace_serial`, the serial trace also goes to that file, timestamped."""
    from rich.logging import RichHandler

    handler = RichHandler(console=err_console, show_time=verbose, show_path=False,
                          markup=False)
    handler.setLevel(logging.DEBUG if verbose else logging.WARNING)
    handlers: list[logging.Handler] = [handler]
    trace = logging.getLogger(SERIAL_TRACE_LOGGER)
    for old in [h for h in trace.handlers if getattr(h, "_station_trace", False)]:
        trace.removeHandler(old)
        old.close()
    if trace_serial is not None:
        try:
            file_handler = logging.FileHandler(trace_serial, mode="w", encoding="utf-8")
        except OSError as exc:
            fail(f"cannot write the serial trace {escape(str(trace_serial))}: "
                 f"{escape(str(exc))}", exit_codes.BAD_INPUT)
        file_handler.setFormatter(logging.Formatter("%(asctime)s.%(msecs)03d %(message)s",
                                                    datefmt="%Y-%m-%dT%H:%M:%S"))
        file_handler._station_trace = True  # type: ignore[attr-defined]
        trace.addHandler(file_handler)
    trace.setLevel(logging.DEBUG if (verbose or trace_serial is not None) else logging.INFO)
    logging.basicConfig(
        level=logging.DEBUG if verbose else logging.WARNING, handlers=handlers, force=True,
        format="%(message)s",
    )


def load_station_config(
    config: Path | None, overrides: list[str] | None, sessions: Path | None = None
) -> StationConfig:
    from station.config import load_config

    sets = list(overrides or [])
    if sessions is not None:
        sets.append(f"storage.sessions_root={json.dumps(str(sessions))}")
    return load_config(config, sets)


def print_result_path(path: Path) -> None:
    """The contract: the session or result path is the last line of stdout."""
    try:
        sys.stdout.write(f"{path}\n")
        sys.stdout.flush()
    except OSError:  # the console is gone (SIGHUP): nobody is left to read it
        pass
