"""The GRBL 1.1 line protocol over any ByteTransport: handshake, send-response commands,
real-time bytes, status reports and the push messages that can arrive at any time.

It knows nothing about serial ports (transport.py) or turntables (platform.py). Every wait
is bounded; malformed lines are logged and skipped, never fatal, because corrupted lines
do occur on real links.
"""

from __future__ import annotations

import logging
import re
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from enum import Enum

from drivers.errors import DeviceTimeoutError, GrblAlarm, GrblError, PlatformError
from drivers.grbl.codes import alarm_meaning, error_meaning
from drivers.grbl.transport import ByteTransport

log = logging.getLogger(__name__)
# Every line sent and received, at DEBUG: `-v` shows it, `--trace-serial FILE` keeps it.
trace = logging.getLogger("drivers.grbl.serial")

SOFT_RESET = b"\x18"
STATUS_QUERY = b"?"
FEED_HOLD = b"!"
CYCLE_START = b"~"
JOG_CANCEL = b"\x85"
MAX_LINE_CHARS = 80  # GRBL's line buffer; longer lines answer error:11

STATES = ("Idle", "Run", "Hold", "Jog", "Alarm", "Door", "Check", "Home", "Sleep")
_SUBSTATE_LIMITS = {"Hold": 1, "Door": 3}
UNLOCK_REQUIRED_MSG = "'$H'|'$X' to unlock"
CRITICAL_ALARMS = (1, 2)  # hard and soft limit: no status report until a reset
_REALTIME_NAMES = {SOFT_RESET: "0x18 (soft reset)", STATUS_QUERY: "?", FEED_HOLD: "!",
                   CYCLE_START: "~", JOG_CANCEL: "0x85 (jog cancel)"}

_BANNER_RE = re.compile(r"Grbl (\d+\.\d+[a-z]?) \['\$' for help\]")
_FEEDBACK_RE = re.compile(r"^\[([A-Za-z][A-Za-z0-9]*):(.*)\]$")  # [MSG:..], [G54:..]
_SETTING_RE = re.compile(r"^\$N?\d+=.*$")
_ERROR_RE = re.compile(r"^error:(\d{1,9})$")  # bounded: int() refuses 4300+ digits
_ALARM_RE = re.compile(r"^ALARM:(\d{1,9})$")
# report_execute_startup_message (report.c): `>` block `:` ok or error:N
_STARTUP_RE = re.compile(r"^>(.*):(ok|error:\d{1,9})$")
_FIELD_NAME_RE = re.compile(r"^[A-Za-z]+$")


class CommandInterrupted(PlatformError):
    """A wait was abandoned because stop() was requested from another thread."""


@dataclass(frozen=True)
class GrblStatus:
    """One parsed status report `<State|MPos:...|...>`."""

    state: str  # as reported: "Idle", "Run", "Hold:0", "Door:1", ...
    mpos: tuple[float, ...] | None = None
    wpos: tuple[float, ...] | None = None
    fields: dict[str, str] = field(default_factory=dict)  # FS, Bf, Ln, Pn, WCO, Ov, A ...

    @property
    def base_state(self) -> str:
        """The state without its sub-state: "Hold" for "Hold:0"."""
        return self.state.split(":", 1)[0]


def _floats(text: str) -> tuple[float, ...] | None:
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        return None
    return values if values else None


def _valid_state(state: str) -> bool:
    base, sep, sub = state.partition(":")
    if base not in STATES:
        return False
    if not sep:
        return True
    limit = _SUBSTATE_LIMITS.get(base)
    return limit is not None and sub.isdigit() and len(sub) <= 3 and int(sub) <= limit


def parse_status(line: str) -> GrblStatus | None:
    """Parse a status report; None when the line is not a well-formed one."""
    if len(line) < 3 or line[0] != "<" or line[-1] != ">":
        return None
    parts = line[1:-1].split("|")
    state = parts[0]
    if not _valid_state(state):
        return None
    mpos: tuple[float, ...] | None = None
    wpos: tuple[float, ...] | None = None
    fields: dict[str, str] = {}
    for part in parts[1:]:
        name, sep, value = part.partition(":")
        if not sep or not _FIELD_NAME_RE.match(name) or name in fields:
            return None
        if name in ("MPos", "WPos", "WCO"):
            values = _floats(value)
            if values is None:
                return None
            if name == "MPos":
                mpos = values
            elif name == "WPos":
                wpos = values
        fields[name] = value
    if (mpos is None) == (wpos is None):  # exactly one position field
        return None
    return GrblStatus(state=state, mpos=mpos, wpos=wpos, fields=fields)


class LineKind(Enum):
    OK = "ok"
    ERROR = "error"
    ALARM = "alarm"
    STATUS = "status"
    BANNER = "banner"
    FEEDBACK = "feedback"  # [MSG:...], [GC:...], [VER:...], [OPT:...], ...
    SETTING = "setting"  # $N=value, $Nn=startup line
    STARTUP = "startup"  # >G20:ok, a startup block run after a reset
    EMPTY = "empty"
    GARBLED = "garbled"


@dataclass(frozen=True)
class GrblLine:
    """One received line, classified."""

    kind: LineKind
    text: str
    code: int | None = None  # error:N / ALARM:N
    status: GrblStatus | None = None
    version: str | None = None  # banner's firmware version


def classify_line(raw: bytes) -> GrblLine:
    """Classify one line (terminator already removed)."""
    text = raw.decode("ascii", errors="replace").strip()
    banner = _BANNER_RE.search(text)  # found even behind noise on its line
    if banner:
        return GrblLine(LineKind.BANNER, banner.group(0), version=banner.group(1))
    if not text:
        return GrblLine(LineKind.EMPTY, text)
    if "\ufffd" in text or not text.isprintable():
        return GrblLine(LineKind.GARBLED, text)
    if text == "ok":
        return GrblLine(LineKind.OK, text)
    for regex, kind in ((_ERROR_RE, LineKind.ERROR), (_ALARM_RE, LineKind.ALARM)):
        match = regex.match(text)
        if match:
            return GrblLine(kind, text, code=int(match.group(1)))
    if text.startswith("<"):
        status = parse_status(text)
        kind = LineKind.STATUS if status is not None else LineKind.GARBLED
        return GrblLine(kind, text, status=status)
    if _FEEDBACK_RE.match(text):
        return GrblLine(LineKind.FEEDBACK, text)
    if _STARTUP_RE.match(text):
        return GrblLine(LineKind.STARTUP, text)
    if _SETTING_RE.match(text):
        return GrblLine(LineKind.SETTING, text)
    return GrblLine(LineKind.GARBLED, text)


class GrblProtocol:
    """Send-response GRBL 1.1 over a ByteTransport, with push-message bookkeeping.

    Attributes kept up to date from whatever arrives: `last_status`, `wco` (last work
    coordinate offset seen), `locked` (in alarm, G-code refused), `alarm_code` (last
    ALARM:N while locked), `in_critical_alarm` (ALARM:1/2 until the next banner: no
    status reports), `banner_version`, `messages` (recent [MSG:...] texts),
    `startup_blocks` (the `>block:ok` echoes since the last banner).
    """

    _SLICE_S = 0.1  # longest blocking read, so stop() from another thread is seen soon

    def __init__(
        self, transport: ByteTransport, *, settle_s: float = 0.15, status_poll_s: float = 0.2
    ) -> None:
        self._transport = transport
        self._settle_s = settle_s
        self._status_poll_s = status_poll_s
        self._write_lock = threading.Lock()
        self._interrupt = threading.Event()
        self.last_status: GrblStatus | None = None
        self.wco: tuple[float, ...] | None = None
        self.locked = False
        self.alarm_code: int | None = None
        self.banner_version: str | None = None
        self.messages: deque[str] = deque(maxlen=50)
        self.garbled_count = 0
        # After ALARM:1/2 until the next banner: GRBL answers nothing, not even `?`.
        self.in_critical_alarm = False
        # (block, "ok" | "error:N") of the startup blocks echoed since the last banner
        self.startup_blocks: list[tuple[str, str]] = []

    # -- sending -----------------------------------------------------------------------
    def realtime(self, byte: bytes) -> None:
        """Send one real-time byte (`?`, `!`, `~`, 0x18, 0x85 ...); GRBL acts at once."""
        if len(byte) != 1:
            raise ValueError(f"a real-time command is one byte, got {byte!r}")
        trace.debug("> %s", _REALTIME_NAMES.get(byte, repr(byte)))
        with self._write_lock:
            self._transport.write(byte)

    def _send_line(self, line: str) -> None:
        if "\n" in line or "\r" in line:
            raise ValueError(f"command {line!r} must be a single line without terminators")
        if len(line) > MAX_LINE_CHARS:
            raise PlatformError(
                f"command {line!r} has {len(line)} characters; GRBL accepts at most "
                f"{MAX_LINE_CHARS}"
            )
        try:
            data = (line + "\n").encode("ascii")
        except UnicodeEncodeError as exc:
            raise ValueError(f"command {line!r} is not ASCII") from exc
        trace.debug("> %s", line)
        with self._write_lock:
            self._transport.write(data)

    # -- stop() support ----------------------------------------------------------------
    def interrupt(self) -> None:
        """Make a command waiting for its answer (in another thread, or the one a signal
        handler interrupted) raise CommandInterrupted, until clear_interrupt()."""
        self._interrupt.set()

    def clear_interrupt(self) -> None:
        self._interrupt.clear()

    # -- exchanges ---------------------------------------------------------------------
    def handshake(self, timeout_s: float) -> str:
        """Soft-reset the board and wait for its banner; returns the firmware version."""
        self.realtime(SOFT_RESET)
        return self.wait_for_banner(timeout_s)

    def wait_for_banner(self, timeout_s: float) -> str:
        """Wait for `Grbl 1.1x ['$' for help]`, skipping noise, then for the lines that
        follow it (a lock message) until the link is quiet for a moment."""
        deadline = time.monotonic() + timeout_s
        while True:
            line = self._next(deadline)
            if line is None:
                raise DeviceTimeoutError(
                    f"no GRBL banner within {timeout_s:.1f} s (is this a GRBL 1.1 board, "
                    "at the configured baud rate?)"
                )
            if line.kind is LineKind.BANNER:
                break
            log.debug("before the banner, skipped %r", line.text)
        quiet_until = time.monotonic() + self._settle_s
        while (line := self._next(quiet_until)) is not None:
            if line.kind is not LineKind.EMPTY:
                log.debug("after the banner: %r", line.text)
            quiet_until = time.monotonic() + self._settle_s
        return self.banner_version or ""

    def command(
        self, line: str, timeout_s: float,
        confirm: Callable[[GrblStatus], bool] | None = None,
    ) -> list[str]:
        """Send one line; return the informational lines received before its `ok`.

        With `confirm`, an unreadable line while waiting may have been the answer: a status
        query follows, and a report that `confirm` accepts stands for the `ok` (also
        checked once more before a timeout is raised).

        Raises GrblError on error:N, GrblAlarm on ALARM:N, PlatformError when the board
        resets meanwhile, DeviceTimeoutError when no answer comes within `timeout_s`.
        """
        self._drain()
        self._send_line(line)
        deadline = time.monotonic() + timeout_s
        info: list[str] = []
        garbled = False
        while True:
            reply = self._next(deadline, interruptible=True)
            if reply is None:
                if garbled and confirm is not None and self._confirmed(confirm):
                    log.warning("the answer to %r was unreadable; a status report confirms "
                                "it was carried out", line)
                    return info
                raise DeviceTimeoutError(f"GRBL did not answer {line!r} within {timeout_s:.1f} s")
            if reply.kind is LineKind.GARBLED and confirm is not None:
                garbled = True
                self.realtime(STATUS_QUERY)  # what state is the board really in?
                continue
            if (garbled and confirm is not None and reply.kind is LineKind.STATUS
                    and reply.status is not None and confirm(reply.status)):
                log.warning("the answer to %r was unreadable; the board's status %r "
                            "confirms it was carried out", line, reply.text)
                return info
            if reply.kind is LineKind.OK:
                if line.strip().upper() in ("$X", "$H"):
                    self._unlocked()
                return info
            if reply.kind is LineKind.ERROR:
                code = reply.code or 0
                raise GrblError(code, error_meaning(code), line)
            self._raise_on_alarm_or_reset(reply, f"waiting for the answer to {line!r}")
            if reply.kind in (LineKind.FEEDBACK, LineKind.SETTING):
                info.append(reply.text)

    def status(self, timeout_s: float) -> GrblStatus:
        """Send `?` and return the first status report received after it (re-polling at
        the poll interval, since a corrupted report is dropped). After a limit alarm GRBL
        sends none until reset: GrblAlarm at once instead of a timeout."""
        self._drain()
        if self.in_critical_alarm and self.alarm_code is not None:
            raise GrblAlarm(self.alarm_code, alarm_meaning(self.alarm_code))
        deadline = time.monotonic() + timeout_s
        while True:
            self.realtime(STATUS_QUERY)
            poll_end = min(deadline, time.monotonic() + self._status_poll_s)
            while (reply := self._next(poll_end)) is not None:
                if reply.kind is LineKind.STATUS and reply.status is not None:
                    return reply.status
                self._raise_on_alarm_or_reset(reply, "waiting for a status report")
                if reply.kind in (LineKind.OK, LineKind.ERROR):
                    log.warning("stray %r while waiting for a status report", reply.text)
            if time.monotonic() >= deadline:
                raise DeviceTimeoutError(f"GRBL sent no status report within {timeout_s:.1f} s")

    def _confirmed(self, confirm: Callable[[GrblStatus], bool]) -> bool:
        try:
            return confirm(self.status(self._status_poll_s * 3))
        except DeviceTimeoutError:
            return False

    def wait_for_state(self, states: set[str], timeout_s: float,
                       report_timeout_s: float | None = None) -> GrblStatus:
        """Poll status (at the poll interval) until its state, full ("Hold:0") or base
        ("Idle"), is one of `states`. `report_timeout_s` bounds the wait for each report:
        GRBL answers `?` in real time even mid-move (protocol.c, protocol_exec_rt_system),
        so a board that stays silent that long will not answer later either."""
        deadline = time.monotonic() + timeout_s
        while True:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                raise DeviceTimeoutError(
                    f"GRBL did not reach {sorted(states)} within {timeout_s:.1f} s"
                )
            if report_timeout_s is not None:
                remaining = min(remaining, report_timeout_s)
            report = self.status(remaining)
            if report.state in states or report.base_state in states:
                return report
            time.sleep(min(self._status_poll_s, max(0.0, deadline - time.monotonic())))

    def machine_position(self, report: GrblStatus) -> tuple[float, ...]:
        """Machine coordinates from a report: MPos, or WPos plus the last WCO seen."""
        if report.mpos is not None:
            return report.mpos
        assert report.wpos is not None  # parse_status guarantees one of them
        offset = self.wco or (0.0,) * len(report.wpos)
        return tuple(w + o for w, o in zip(report.wpos, offset, strict=False))

    def close(self) -> None:
        self._transport.close()

    # -- receiving ---------------------------------------------------------------------
    def _next(self, deadline: float, interruptible: bool = False) -> GrblLine | None:
        """The next line before `deadline` (bookkeeping done), or None."""
        while True:
            if interruptible and self._interrupt.is_set():
                raise CommandInterrupted("GRBL exchange interrupted by stop()")
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return None
            raw = self._transport.read_line(min(remaining, self._SLICE_S))
            if raw is not None:
                trace.debug("< %s", raw.decode("ascii", errors="backslashreplace"))
                return self._note(classify_line(raw))

    def _note(self, line: GrblLine) -> GrblLine:
        """Keep the state that push messages carry, wherever they arrive."""
        if line.kind is LineKind.STATUS and line.status is not None:
            self.last_status = line.status
            if "WCO" in line.status.fields:
                self.wco = _floats(line.status.fields["WCO"])
            if line.status.base_state == "Alarm":
                self.locked = True
            elif self.locked and line.status.base_state in ("Idle", "Run", "Jog", "Hold"):
                self._unlocked()
        elif line.kind is LineKind.ALARM:
            self.locked = True
            self.alarm_code = line.code
            self.in_critical_alarm = line.code in CRITICAL_ALARMS
            log.warning("GRBL %s (%s)", line.text, alarm_meaning(line.code or 0))
        elif line.kind is LineKind.BANNER:
            self.banner_version = line.version
            self.locked = False  # a lock message follows if it still is
            self.in_critical_alarm = False  # a reset ends the critical-event loop
            self.startup_blocks = []
        elif line.kind is LineKind.STARTUP:
            match = _STARTUP_RE.match(line.text)
            assert match is not None  # classify_line matched it
            block, result = match.group(1), match.group(2)
            self.startup_blocks.append((block, result))
            log.info("GRBL ran its startup block %r: %s", block, result)
        elif line.kind is LineKind.FEEDBACK and line.text.startswith("[MSG:"):
            message = line.text[5:-1]
            self.messages.append(message)
            if message == UNLOCK_REQUIRED_MSG:
                self.locked = True
            elif message == "Caution: Unlocked":
                self._unlocked()
            log.info("GRBL message: %s", message)
        elif line.kind is LineKind.GARBLED:
            self.garbled_count += 1
            log.warning("skipped a garbled line from GRBL: %r", line.text)
        return line

    def _unlocked(self) -> None:
        self.locked = False
        self.alarm_code = None
        self.in_critical_alarm = False

    def _drain(self) -> None:
        """Handle lines that arrived between exchanges: pushes are noted, stale answers
        dropped; a banner means the board reset behind our back."""
        while (raw := self._transport.read_line(0.0)) is not None:
            trace.debug("< %s", raw.decode("ascii", errors="backslashreplace"))
            line = self._note(classify_line(raw))
            if line.kind is LineKind.BANNER:
                raise PlatformError(
                    "GRBL reset unexpectedly between commands (banner received); its "
                    "position may be lost: reconnect and home"
                )
            if line.kind in (LineKind.OK, LineKind.ERROR):
                log.warning("dropped a stale %r from GRBL", line.text)

    def _raise_on_alarm_or_reset(self, line: GrblLine, doing: str) -> None:
        if line.kind is LineKind.ALARM:
            code = line.code or 0
            raise GrblAlarm(code, alarm_meaning(code))
        if line.kind is LineKind.BANNER:
            raise PlatformError(
                f"GRBL reset while {doing} (banner {line.text!r}); motion was aborted and "
                "the position may be lost"
            )
