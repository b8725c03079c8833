"""Scenarios from real GRBL 1.1h boards (issue 9), written once and run both against the
emulator (tests/drivers/test_grbl_board_behaviour.py) and, opt-in, against a real board
(tests/drivers/test_grbl_hardware.py, pytest --platform=PORT).

Each scenario puts the board into the state a user's board is found in (through its own
serial session, as a G-code sender would), connects the station's driver, checks what it
does, and restores what it changed in the board's EEPROM.
"""

from __future__ import annotations

import math
import re
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager

from drivers.errors import GrblAlarm
from drivers.grbl.platform import GrblPlatform
from drivers.grbl.protocol import GrblProtocol
from drivers.grbl.transport import SerialTransport

MakePlatform = Callable[..., GrblPlatform]
_OFFSET_RE = re.compile(r"^\[(G5[4-9]):([-0-9.,]+)\]$")
_STARTUP_RE = re.compile(r"^\$N(\d)=(.*)$")


@contextmanager
def board_session(port: str, timeout_s: float = 3.0) -> Iterator[GrblProtocol]:
    """A plain serial session with the board, as a G-code sender would open one."""
    protocol = GrblProtocol(SerialTransport(port))
    try:
        protocol.handshake(timeout_s)
        if protocol.locked:
            protocol.command("$X", timeout_s)
        yield protocol
    finally:
        protocol.close()


def stored_g54(port: str) -> tuple[float, ...]:
    with board_session(port) as board:
        for line in board.command("$#", 2.0):
            if (m := _OFFSET_RE.match(line)) is not None and m.group(1) == "G54":
                return tuple(float(v) for v in m.group(2).split(","))
    raise AssertionError("the board printed no [G54:...] for $#")


def startup_lines(port: str) -> list[str]:
    with board_session(port) as board:
        return [m.group(2) for line in board.command("$N", 2.0)
                if (m := _STARTUP_RE.match(line)) is not None]


def _move_through_driver(port: str, make: MakePlatform,
                         target_deg: float) -> tuple[float, list[str]]:
    """Connect, move to `target_deg` and back: (the position after the move in deg, the
    driver's notes on what it found on the board)."""
    platform = make(port)
    platform.connect()
    platform.move_to(math.radians(target_deg))
    position = math.degrees(platform.position())
    platform.move_to(0.0)
    platform.close()
    return position, list(platform.notes)


def with_stored_work_offset(port: str, make: MakePlatform, offset_deg: float,
                            target_deg: float) -> tuple[float, list[str]]:
    """G10 L2 P1 X<offset> on the board (one "zero X" in a sender), then a move through
    the driver: returns (the platform position after the move in deg, its notes)."""
    original = stored_g54(port)
    try:
        with board_session(port) as board:
            board.command(f"G10 L2 P1 X{offset_deg:.3f}", 2.0)
        return _move_through_driver(port, make, target_deg)
    finally:
        with board_session(port) as board:
            board.command("G10 L2 P1 " + " ".join(
                f"{axis}{value:.3f}" for axis, value in zip("XYZ", original, strict=False)
            ), 2.0)


def with_inch_startup_block(port: str, make: MakePlatform,
                            target_deg: float) -> tuple[float, list[str]]:
    """$N0=G20 stored on the board (it runs after every reset, echoed `>G20:ok`), then a
    move through the driver: returns (position after the move in deg, notes)."""
    original = startup_lines(port)
    try:
        with board_session(port) as board:
            board.command("$N0=G20", 2.0)
        return _move_through_driver(port, make, target_deg)
    finally:
        with board_session(port) as board:
            board.command(f"$N0={original[0] if original else ''}", 2.0)


def stop_after_soft_limit_alarm(platform: GrblPlatform, beyond_deg: float) -> float:
    """Drive the board into ALARM:2 with a target past its soft-limit travel (sent
    directly, as the driver itself refuses it), then stop(): returns the seconds stop()
    took. Needs a connected platform on a board with $20=1."""
    protocol = platform._protocol
    assert protocol is not None, "connect the platform first"
    axis = platform.settings.axis
    try:
        protocol.command(f"G21 G53 G0 {axis}{beyond_deg:.3f}", 2.0)
    except GrblAlarm as exc:
        assert exc.code == 2, f"expected ALARM:2 (soft limit), got ALARM:{exc.code}"
    else:
        raise AssertionError("the board accepted a target outside its soft-limit travel")
    started = time.monotonic()
    platform.stop()
    return time.monotonic() - started
