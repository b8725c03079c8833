"""`station orchard`: one table of every tree under a sessions root (CSV and HTML)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from station.cli.common import err_console, expected_errors, print_result_path


def orchard(
    root: Annotated[Path, typer.Argument(help="Sessions root (tree-NNNN/<time>/ sessions).",
                                         show_default=False)],
    out: Annotated[Path | None, typer.Option(
        "--out", help="Directory for orchard.csv and orchard.html (default: ROOT).",
        show_default=False)] = None,
) -> None:
    """Write orchard.csv and orchard.html: one row per tree, the ones to check first."""
    from station.orchard import write_orchard

    with expected_errors():
        csv_path, html_path, rows = write_orchard(root, out)
    second_look = sum(1 for r in rows if r.verdict != "ok")
    err_console.print(f"{len(rows)} trees, {second_look} need a second look; {csv_path}")
    print_result_path(html_path)
