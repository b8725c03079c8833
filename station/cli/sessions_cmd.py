"""`station sessions`: what has been captured, and how each scan ended."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from station.cli import exit_codes
from station.cli.common import (
    ConfigOption,
    SessionsOption,
    SetOption,
    err_console,
    expected_errors,
    fail,
    load_station_config,
    table_console,
)


def sessions(
    sessions: SessionsOption = None, config: ConfigOption = None, set_: SetOption = None,
    quick: Annotated[bool, typer.Option(
        "--quick", help="Skip the frame checksums (fast on many sessions; damaged frames "
        "then show when a session is processed).")] = False,
) -> None:
    """List the sessions: tree, time, status, how the scan ended, views captured.

    Status: complete, incomplete (resume it), scanning (being written now), killed (its
    process died mid-scan: resume it) or damaged (the damaged file is named).
    """
    from rich.markup import escape
    from rich.table import Table

    from station.session_index import PURPOSE_TREE, list_sessions

    with expected_errors():
        cfg = load_station_config(config, set_, sessions)
        root = Path(cfg.storage.sessions_root)
        if root.exists() and not root.is_dir():
            fail(f"sessions root {root} is a file, not a directory", exit_codes.BAD_INPUT)
        if not root.is_dir():
            err_console.print(f"no sessions yet: {root} does not exist", soft_wrap=True)
            return
        rows = list_sessions(root, verify_checksums=not quick)
    if not rows:
        err_console.print(f"no sessions under {root}", soft_wrap=True)
        return
    console = table_console()
    table = Table(title=f"sessions under {escape(str(root))}", title_justify="left")
    for column in ("tree", "captured (UTC)", "status", "views", "ended"):
        table.add_column(column, overflow="fold")
    # A path is copied by hand into the next command: never broken over lines.
    table.add_column("path", no_wrap=True, overflow="ignore")
    colours = {"complete": "green", "incomplete": "yellow", "killed": "yellow",
               "damaged": "red"}
    for r in rows:
        style = colours.get(r.status, "")
        what = "-" if r.tree_id is None else str(r.tree_id)
        if r.purpose != PURPOSE_TREE:
            what = r.purpose
        table.add_row(
            what + (" (sim)" if r.simulated else ""),
            r.created_utc, f"[{style}]{r.status}[/]" if style else r.status, r.views,
            escape(r.ended), escape(str(r.directory)),
        )
    console.print(table)
