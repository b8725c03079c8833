"""The `station` command: scan trees, check devices, list sessions, the orchard view."""

from __future__ import annotations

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
app.command()(scan)
app.command()(process)
app.command()(doctor)
app.command("sessions")(sessions)
app.command()(orchard)
app.add_typer(calibrate_app, name="calibrate")


def main() -> None:
    app()


if __name__ == "__main__":
    main()
