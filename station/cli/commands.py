"""The `station` command's Typer app: scan trees, check devices, list sessions, the orchard
view."""

from __future__ import annotations

from typing import Annotated

import typer

from station.cli.calibrate_cmd import calibrate_app
from station.cli.doctor_cmd import doctor
from station.cli.orchard_cmd import orchard
from station.cli.process_cmd import process
from station.cli.scan_cmd import scan
from station.cli.sessions_cmd import sessions

app = typer.Typer(
    name="station",
    help="Jujube Station: scan a jujube tree and find its pruning points.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


def _show_version(value: bool) -> None:
    if value:
        from station import __version__

        typer.echo(f"jujube-station {__version__}")
        raise typer.Exit(0)


@app.callback()
def _root(
    version: Annotated[bool, typer.Option(
        "--version", help="Print the version and exit.", callback=_show_version,
        is_eager=True)] = False,
) -> None:
    """Jujube Station: scan a jujube tree and find its pruning points."""


app.command()(scan)
app.command()(process)
app.command()(doctor)
app.command("sessions")(sessions)
app.command()(orchard)
app.add_typer(calibrate_app, name="calibrate")
