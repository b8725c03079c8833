"""`station sessions`: what has been captured, and how each scan ended."""

from __future__ import annotations

from pathlib import Path

from station.cli.common import (
    ConfigOption,
    SessionsOption,
    SetOption,
    err_console,
    expected_errors,
    load_station_config,
)


def sessions(
    sessions: SessionsOption = None, config: ConfigOption = None, set_: SetOption = None
) -> None:
    """List the sessions: tree, time, status, how the scan ended, views captured."""
    from rich.console import Console
    from rich.table import Table

    from station.session_index import list_sessions

    with expected_errors():
        cfg = load_station_config(config, set_, sessions)
        root = Path(cfg.storage.sessions_root)
        if not root.is_dir():
            err_console.print(f"no sessions yet: {root} does not exist")
            return
        rows = list_sessions(root)
    if not rows:
        err_console.print(f"no sessions under {root}")
        return
    table = Table(title=f"sessions under {root}", title_justify="left")
    for column in ("tree", "captured (UTC)", "status", "views", "ended", "path"):
        table.add_column(column, overflow="fold")
    colours = {"complete": "green", "incomplete": "yellow", "damaged": "red"}
    for r in rows:
        style = colours.get(r.status, "")
        table.add_row(
            "-" if r.tree_id is None else str(r.tree_id) + (" (sim)" if r.simulated else ""),
            r.created_utc, f"[{style}]{r.status}[/]" if style else r.status, r.views, r.ended,
            str(r.directory),
        )
    Console().print(table)
