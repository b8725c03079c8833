"""The `station` command's entry point.

The stop signals (Ctrl-C, SIGTERM, SIGHUP) are taken over before anything heavy is
imported, so a signal at any moment, even during start-up or a lazy import, ends in one
line on stderr and exit 128 + the signal, never in a traceback.
"""

from __future__ import annotations

import sys
from typing import Any


def main(argv: list[str] | None = None) -> None:
    from station import interrupts

    interrupts.install_stop_handlers()
    code: int | str | None
    try:
        from station.cli.commands import app as typer_app

        typer_app(args=argv)
        code = 0
    except SystemExit as exc:
        code = exc.code
    except BaseException as exc:
        # A signal can surface as another exception (an import it cut short reports an
        # ImportError); with a signal received, it was the signal that ended the run.
        if interrupts.first_received() is None and not isinstance(exc, KeyboardInterrupt):
            raise
        code = None
    signum = interrupts.first_received()
    if signum is not None:
        if not interrupts.was_reported():
            sys.stderr.write(f"error: interrupted ({interrupts.describe(signum)})\n")
        code = interrupts.exit_code_for_signal(signum)
    sys.exit(code)


def __getattr__(name: str) -> Any:
    # `from station.cli.app import app` (tests, CliRunner) without paying for it at start-up.
    if name == "app":
        from station.cli.commands import app

        return app
    raise AttributeError(name)


if __name__ == "__main__":
    main()
