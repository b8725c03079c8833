"""Every way a process is told to stop (Ctrl-C, SIGTERM, SIGHUP) takes the same path.

`install_stop_handlers()` (the CLI's first act) makes SIGTERM and SIGHUP (a dropped SSH
session, the console closing, `systemctl stop`, `timeout`) raise `StopSignal`, a
KeyboardInterrupt, exactly where Ctrl-C would: the scan stops the platform, closes the
devices and records the outcome. `stop_signals_deferred()` holds all three during
clean-up so a second signal cannot cut it short; it is re-delivered afterwards.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator
from types import FrameType

STOP_SIGNALS: tuple[signal.Signals, ...] = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)

_received: list[int] = []  # every stop signal this process was sent, in order
_reported = False  # the CLI has already said that it was interrupted


class StopSignal(KeyboardInterrupt):
    """The process was told to stop by `signum` (SIGINT, SIGTERM or SIGHUP)."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def describe(signum: int | None) -> str:
    """How the operator would name the signal: 'Ctrl-C', 'SIGTERM', 'SIGHUP: console closed'."""
    if signum is None or signum == signal.SIGINT:
        return "Ctrl-C"
    if signum == signal.SIGHUP:
        return "SIGHUP: console closed"
    return signal.Signals(signum).name


def signal_of(exc: BaseException) -> int:
    """The signal behind a KeyboardInterrupt (a bare one is Ctrl-C)."""
    return exc.signum if isinstance(exc, StopSignal) else int(signal.SIGINT)


def exit_code_for_signal(signum: int) -> int:
    """The shell's convention: 128 + the signal number (Ctrl-C: 130)."""
    return 128 + int(signum)


def first_received() -> int | None:
    return _received[0] if _received else None


def mark_reported() -> None:
    global _reported
    _reported = True


def was_reported() -> bool:
    return _reported


def _raise_stop(signum: int, _frame: FrameType | None) -> None:
    _received.append(signum)
    raise StopSignal(signum)


def install_stop_handlers() -> None:
    """SIGINT, SIGTERM and SIGHUP raise StopSignal in the main thread."""
    if threading.current_thread() is not threading.main_thread():
        return
    for sig in STOP_SIGNALS:
        signal.signal(sig, _raise_stop)


@contextlib.contextmanager
def stop_signals_deferred() -> Iterator[None]:
    """Hold the stop signals while the block runs; re-deliver the first one afterwards."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    pending: list[int] = []

    def _remember(signum: int, _frame: FrameType | None) -> None:
        _received.append(signum)
        pending.append(signum)

    previous = {sig: signal.signal(sig, _remember) for sig in STOP_SIGNALS}
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    if pending:
        raise StopSignal(pending[0])


sigint_deferred = stop_signals_deferred  # the earlier name
