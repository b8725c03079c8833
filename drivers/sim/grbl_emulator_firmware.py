"""The GRBL 1.1h firmware the emulator plays: line and real-time byte handling, the
Idle/Run/Hold/Jog/Home/Alarm state machine and motion advanced by wall time.

It has no I/O: bytes come in through `feed`, lines go out through the `emit` callback,
and the caller (drivers/sim/grbl_emulator.py) serialises access and serves the pty.
"""

from __future__ import annotations

import re
import time
from collections import deque
from collections.abc import Callable

from drivers.sim import grbl_emulator_gcode as gc
from drivers.sim.grbl_emulator_modal import ModalState
from drivers.sim.grbl_emulator_motion import Segment, Vector

BANNER = "Grbl 1.1h ['$' for help]"
BANNER_09 = "Grbl 0.9j ['$' for help]"  # grbl 0.9: comma-separated status reports
_MAX_LINE = 80
_OVERFLOW = "\x00overflow"  # marks a received line longer than GRBL's buffer
_SETTING_WRITE_RE = re.compile(r"^\$(\d+)=(.*)$")
_STARTUP_WRITE_RE = re.compile(r"^\$N(\d+)=(.*)$")
_ALLOWED_G = {0, 1, 4, 10, 17, 20, 21, 53, 54, 55, 56, 57, 58, 59, 90, 91, 92, 92.1, 94}
_NON_MODAL = {4, 10, 53, 92, 92.1}  # modal group 0: one a block (error:21 otherwise)
_WCO_IDLE_COUNT, _WCO_BUSY_COUNT = 10, 30  # config.h REPORT_WCO_REFRESH_*_COUNT
_ALLOWED_M = {0, 1, 2, 3, 4, 5, 8, 9, 30}
_MOVING = ("Run", "Hold:1", "Jog", "Home")


class _Alarmed(Exception):
    """A line raised an alarm (soft limit): GRBL answers it with no ok or error."""


class GrblFirmware:
    """GRBL 1.1h with a turntable on `axis`; not thread-safe (the emulator locks)."""

    def __init__(
        self, emit: Callable[[str], None], axis: str, steps_per_degree: float,
        max_rate_deg_per_min: float, accel_deg_per_s2: float, homing_enabled: bool,
        version: str = "1.1h",
    ) -> None:
        if version not in ("1.1h", "0.9j"):
            raise ValueError(f"firmware version {version!r} must be 1.1h or 0.9j")
        self.version = version
        if len(axis) != 1 or axis not in "XYZABC":
            raise ValueError(f"axis {axis!r} must be one of X, Y, Z, A, B, C")
        self._emit = emit
        self.axes = "XYZ" + ("" if axis in "XYZ" else axis)
        self._axis = self.axes.index(axis)
        self.settings = gc.default_settings(
            self.axes, steps_per_degree, max_rate_deg_per_min, accel_deg_per_s2, homing_enabled
        )
        n = len(self.axes)
        self._pos: Vector = (0.0,) * n
        self._planned: Vector = self._pos
        self._queue: deque[tuple[Vector, float, str]] = deque()  # target, deg/s, kind
        self._segment: Segment | None = None
        self._resume: tuple[Vector, float, str] | None = None  # what a hold interrupted
        self.state = "Alarm" if homing_enabled else "Idle"
        self.modal = ModalState(n)
        self.startup_lines = ["", ""]  # $N0, $N1 (EEPROM)
        self._rx = bytearray()
        self._rx_overflow = False
        self._lines: deque[str] = deque()
        self._blocked: str | None = None  # "dwell" or "home": no line is read meanwhile
        self._dwell_s = 0.0
        self._dwell_end: float | None = None  # set once the planner is empty
        self._critical = False  # hard limit: only reset and status until reset
        self.position_lost = False
        self._tripwire: float | None = None  # degrees armed for the next move
        self._tripwire_origin: tuple[float, float] | None = None  # axis start, degrees
        self.tripped = False
        self.received: list[str] = []
        self._wco_countdown = 0  # WCO in the next report when 0
        self.realtime_received: list[bytes] = []

    # -- public ------------------------------------------------------------------------
    @property
    def motor_deg(self) -> float:
        """Where the platform axis's stepper is, degrees (whole steps)."""
        return self._quantised(self._pos)[self._axis]

    @property
    def moving(self) -> bool:
        return self._segment is not None

    def boot(self) -> None:
        """After power-up or reset (main.c, protocol_main_loop): banner; then the lock
        message when in alarm, else the startup blocks, each echoed `>line:ok`."""
        self._emit("")
        self._emit(BANNER if self.version == "1.1h" else BANNER_09)
        self._wco_countdown = 0
        if self.state == "Alarm":
            lock = "'$H'|'$X' to unlock"
            self._emit(f"[MSG:{lock}]" if self.version == "1.1h" else f"[{lock}]")
            return
        self._run_startup_lines()

    def power_up(self) -> None:
        """A power cycle or an Arduino reset by the port opening: position lost (zeroed),
        parser reset and, with homing enabled, locked (HOMING_INIT_LOCK)."""
        self.halt()
        self._pos = self._planned = (0.0,) * len(self.axes)
        self.modal.reset()
        self._critical = False
        self._lines.clear()
        self._rx.clear()
        self.state = "Alarm" if int(self.settings[22]) == 1 else "Idle"
        self.boot()

    def feed(self, data: bytes, now: float) -> None:
        """Bytes received from the host; lines run unless a dwell or homing blocks."""
        for byte in data:
            self._on_byte(byte, now)
        self.tick(now)
        while self._lines and self._blocked is None:
            self._execute(self._lines.popleft(), now)
        self.tick(now)

    def tick(self, now: float) -> None:
        """Advance motion, dwells and homing to wall time `now`."""
        self._advance(now)

    def hard_limit(self) -> None:
        """A limit switch tripped: ALARM:1, motion killed, wait for reset."""
        self._alarm_now(1, critical=True)

    def arm_tripwire(self, degrees: float | None) -> None:
        """Set `tripped` once the next move has travelled `degrees` (None: disarm)."""
        self._tripwire = degrees

    def halt(self) -> None:
        """Stop all motion where it is (steppers de-energised), forget queued work."""
        self._segment, self._resume = None, None
        self._queue.clear()
        self._blocked, self._dwell_end = None, None
        self._pos = self._quantised(self._pos)
        self._planned = self._pos
        if self.state in (*_MOVING, "Hold:0"):
            self.state = "Idle"  # callers that alarm set Alarm right after

    # -- bytes -------------------------------------------------------------------------
    def _on_byte(self, byte: int, now: float) -> None:
        realtime = {0x3F: self._report_status, 0x21: self._feed_hold, 0x7E: self._cycle_start,
                    0x18: self._soft_reset, 0x85: self._jog_cancel}
        if byte in realtime:
            self.realtime_received.append(bytes([byte]))
            self._advance(now)
            realtime[byte](now)
        elif byte >= 0x80:
            return  # other extended real-time commands (overrides): ignored
        elif byte in (0x0A, 0x0D):
            line = _OVERFLOW if self._rx_overflow else self._rx.decode("ascii", "replace")
            self._rx.clear()
            self._rx_overflow = False
            self.received.append(line if line != _OVERFLOW else "<overflow>")
            if not self._critical:
                self._lines.append(line)
        elif len(self._rx) >= _MAX_LINE:
            self._rx_overflow = True
        else:
            self._rx.append(byte)

    # -- real-time commands ------------------------------------------------------------
    def _report_status(self, now: float) -> None:
        if self._critical:
            return  # the critical-event loop (protocol.c) serves nothing until reset
        mask = int(self.settings[10])
        mpos = self._quantised(self._pos)
        wco = self.modal.wco()
        wpos = tuple(m - o for m, o in zip(mpos, wco, strict=True))
        speed = self._segment.sample(now)[1] * 60.0 if self._segment else 0.0

        def fmt(v: Vector) -> str:
            return ",".join(f"{x:.3f}" for x in v)

        if self.version != "1.1h":
            self._emit(f"<{self.state.split(':')[0]},MPos:{fmt(mpos)},WPos:{fmt(wpos)}>")
            return
        fields = [self.state, f"MPos:{fmt(mpos)}" if mask & 1 else f"WPos:{fmt(wpos)}",
                  f"FS:{speed:.0f},0"]
        if mask & 2:
            fields.append(f"Bf:{15 - len(self._queue)},128")
        if self._wco_countdown > 0:
            self._wco_countdown -= 1
        else:  # report.c: WCO every 10 reports idle, 30 busy, and after any change
            busy = self.state != "Idle" and self.state != "Alarm"
            self._wco_countdown = (_WCO_BUSY_COUNT if busy else _WCO_IDLE_COUNT) - 1
            fields.append(f"WCO:{fmt(wco)}")
        self._emit("<" + "|".join(fields) + ">")

    def _feed_hold(self, now: float) -> None:
        if self.state == "Idle":
            self.state = "Hold:0"
        elif self.state == "Run" and self._segment is not None:
            self._resume = (self._segment.end, self._segment.profile.v_peak, "run")
            self._segment = self._segment.decelerate(now)
            self.state = "Hold:1"
        elif self.state == "Jog":
            self._jog_cancel(now)

    def _cycle_start(self, now: float) -> None:
        if self.state != "Hold:0":
            return
        if self._resume is not None:
            self._queue.appendleft(self._resume)
            self._resume = None
        self.state = "Idle"
        self._advance(now)

    def _jog_cancel(self, now: float) -> None:
        if self.state == "Jog" and self._segment is not None:
            self._queue.clear()
            self._segment = self._segment.decelerate(now)
            self._planned = self._segment.end

    def _soft_reset(self, now: float) -> None:
        if self.state in _MOVING and (self._segment is not None or self.state == "Home"):
            self._alarm_now(6 if self.state == "Home" else 3, critical=False)
        self.halt()
        self._critical = False
        self._lines.clear()
        self._rx.clear()
        self.modal.reset()
        if self.state != "Alarm":  # main.c keeps the prior state: an alarm stays locked
            self.state = "Idle"
        self.boot()

    # -- lines -------------------------------------------------------------------------
    def _execute(self, raw: str, now: float) -> None:
        if raw == _OVERFLOW:
            self._emit(f"error:{gc.E_OVERFLOW}")
            return
        text = gc.clean_line(raw)
        try:
            if not text:
                pass
            elif text.startswith("$"):
                if not self._dollar(text, now):
                    return  # answered later ($H completes when homing does)
            elif self.state in ("Alarm", "Jog"):
                raise gc.GcodeError(gc.E_LOCKED)
            elif not self._gcode(text):
                return  # a dwell answers when it is done
        except gc.GcodeError as exc:
            self._emit(f"error:{exc.code}")
            return
        except _Alarmed:
            return
        self._emit("ok")

    def _run_startup_lines(self) -> None:
        for line in self.startup_lines:
            if line:
                self._emit(f">{line}:{self._startup_status(line)}")

    def _startup_status(self, line: str) -> str:
        try:
            self._gcode(line)
        except gc.GcodeError as exc:
            return f"error:{exc.code}"
        except _Alarmed:
            return "ok"
        return "ok"

    def _dollar(self, text: str, now: float) -> bool:
        """Run a $ command; False when its ok comes later."""
        if text == "$":
            self._emit("[HLP:$$ $# $G $I $N $x=val $Nx=line $J=line $SLP $C $X $H ~ ! ? ctrl-x]")
            return True
        if text.startswith("$J="):
            return self._jog(text[3:])
        if self.state not in ("Idle", "Alarm"):
            raise gc.GcodeError(gc.E_NOT_IDLE)
        if text == "$$":
            for key in sorted(self.settings):
                self._emit(gc.format_setting(key, self.settings[key]))
        elif text == "$I":
            self._emit("[VER:1.1h.20190825:]")
            self._emit("[OPT:V,15,128]")
        elif text == "$G":
            self._emit(self.modal.gc_report())
        elif text == "$#":
            for line in self.modal.ngc_report():
                self._emit(line)
        elif text == "$N":
            for i, line in enumerate(self.startup_lines):
                self._emit(f"$N{i}={line}")
        elif (match := _STARTUP_WRITE_RE.match(text)) is not None:
            # system.c: the block is executed to validate it, then stored
            index, line = int(match.group(1)), match.group(2)
            if index >= len(self.startup_lines):
                raise gc.GcodeError(gc.E_DOLLAR)
            if self.state != "Idle":
                raise gc.GcodeError(gc.E_NOT_IDLE)
            if not self._gcode(line):
                raise gc.GcodeError(gc.E_DOLLAR)
            self.startup_lines[index] = line
        elif text == "$X":
            if self.state == "Alarm":
                self._emit("[MSG:Caution: Unlocked]")
                self.state = "Idle"
        elif text == "$H":
            if int(self.settings[22]) != 1:
                raise gc.GcodeError(gc.E_DISABLED)
            self.state, self._blocked = "Home", "home"
            self._planned = self._home_position()
            self._queue.append((self._planned, self.settings[110 + self._axis] / 60.0, "home"))
            self._advance(now)
            return False
        elif (match := _SETTING_WRITE_RE.match(text)) is not None:
            self._write_setting(int(match.group(1)), match.group(2))
        else:
            raise gc.GcodeError(gc.E_DOLLAR)
        return True

    def _write_setting(self, key: int, text: str) -> None:
        if key not in self.settings:
            raise gc.GcodeError(gc.E_DOLLAR)
        try:
            value = float(text)
        except ValueError as exc:
            raise gc.GcodeError(gc.E_NUMBER) from exc
        if value < 0:
            raise gc.GcodeError(gc.E_NEGATIVE)
        if key == 20 and value and not int(self.settings[22]):
            raise gc.GcodeError(gc.E_SOFT_LIMIT_NEEDS_HOMING)  # settings.c: error:10
        self.settings[key] = value
        if key == 22 and not value:
            self.settings[20] = 0  # settings.c: disabling homing forces soft limits off

    def _home_position(self) -> Vector:
        """Machine position after homing (limits.c, no HOMING_FORCE_SET_ORIGIN): -$27
        pull-off for an axis homing toward +, -$130 + $27 toward - ($23 bit set)."""
        pulloff, dir_mask = self.settings[27], int(self.settings[23])
        return tuple(
            -self.settings[130 + i] + pulloff if dir_mask & (1 << i) else -pulloff
            for i in range(len(self.axes))
        )

    def _outside_travel(self, target: Vector) -> bool:
        """system_check_travel_limits: legal machine positions are [-$130, 0]."""
        return any(x > 0 or x < -self.settings[130 + i] for i, x in enumerate(target))

    def _gcode(self, text: str) -> bool:
        """Validate then apply one G-code block; False when its ok comes later (dwell)."""
        block = gc.parse_block(text, self.axes)
        motions = [g for g in block.g_codes if g in (0, 1)]
        non_modal = [g for g in block.g_codes if g in _NON_MODAL]
        if any(g not in _ALLOWED_G for g in block.g_codes) or any(
            m not in _ALLOWED_M for m in block.m_codes
        ):
            raise gc.GcodeError(gc.E_UNSUPPORTED)
        if len(motions) > 1 or len(non_modal) > 1 or (
            90 in block.g_codes and 91 in block.g_codes
        ) or (20 in block.g_codes and 21 in block.g_codes):
            raise gc.GcodeError(gc.E_MODAL)
        command = non_modal[0] if non_modal else None
        if command == 4 and "P" not in block.words:
            raise gc.GcodeError(gc.E_NO_P)
        if command == 4 and block.words["P"] < 0:
            raise gc.GcodeError(gc.E_NEGATIVE)
        motion = int(motions[0]) if motions else self.modal.motion
        feed = block.words.get("F", self.modal.feed)
        axis_words = {a: block.words[a] for a in self.axes if a in block.words}
        if command == 53 and motion not in (0, 1):
            raise gc.GcodeError(30)  # G53 needs G0 or G1
        moves = bool(axis_words) and command not in (10, 92)
        if moves and motion == 1 and feed <= 0:
            raise gc.GcodeError(gc.E_FEED)
        if command in (10, 92) and not axis_words:
            raise gc.GcodeError(26)
        # valid: apply atomically, as GRBL does (units before the axis words are read)
        self.modal.apply_modes(block)
        self.modal.motion, self.modal.feed = motion, feed
        here = self._quantised(self._planned)
        if command == 10:
            self.modal.set_coordinate_data(block, self.axes, here)
            self._wco_countdown = 0
        elif command == 92:
            self.modal.set_g92(block, self.axes, here)
            self._wco_countdown = 0
        elif command == 92.1:
            self.modal.g92 = (0.0,) * len(self.axes)
            self._wco_countdown = 0
        if moves:
            target = self.modal.target(block, self.axes, self._planned, command == 53)
            self._plan_move(target, motion, "run")
        if command == 4:
            self._blocked, self._dwell_s, self._dwell_end = "dwell", block.words["P"], None
            return False
        return True

    def _jog(self, text: str) -> bool:
        if self.state not in ("Idle", "Jog"):
            raise gc.GcodeError(gc.E_NOT_IDLE)
        block = gc.parse_block(gc.clean_line(text), self.axes)
        if "F" not in block.words:
            raise gc.GcodeError(gc.E_FEED)
        saved = (self.modal.absolute, self.modal.inches)
        self.modal.apply_modes(block)  # $J= distance and units modes apply to the jog only
        target = self.modal.target(block, self.axes, self._planned, 53 in block.g_codes)
        self.modal.absolute, self.modal.inches = saved
        if int(self.settings[20]) and self._outside_travel(target):
            raise gc.GcodeError(gc.E_TRAVEL_EXCEEDED)  # jogs are refused, not alarmed
        self._plan_move(target, 1, "jog", feed=block.words["F"])
        return True

    def _plan_move(
        self, target: Vector, motion: int, kind: str, feed: float | None = None
    ) -> None:
        end = self._quantised(target)
        if kind == "run" and int(self.settings[20]) and self._outside_travel(end):
            # limits_soft_check: a feed hold if moving (position kept), then ALARM:2 and
            # the critical-event loop until reset.
            self._alarm_now(2, critical=True)
            raise _Alarmed
        rate = self.settings[110 + self._axis]
        if motion == 1:
            rate = min(rate, feed if feed is not None else self.modal.feed)
        self._queue.append((end, rate / 60.0, kind))
        self._planned = end

    # -- motion ------------------------------------------------------------------------
    def _advance(self, now: float) -> None:
        if self._segment is not None:
            pos, _, done = self._segment.sample(now)
            self._pos = pos
            self._check_tripwire()
            if done:
                self._segment = None
                if self.state == "Hold:1":
                    self.state = "Hold:0"
                elif self.state == "Home":
                    self.state, self._blocked, self.position_lost = "Idle", None, False
                    self._run_startup_lines()  # system.c: after a homing cycle
                    self._emit("ok")
        if self._segment is None and self.state in ("Idle", "Run", "Jog"):
            if self._queue:
                target, speed, kind = self._queue.popleft()
                self._start_segment(target, speed, now)
                self.state = "Jog" if kind == "jog" else "Run"
            else:
                self.state = "Idle"
        elif self._segment is None and self.state == "Home" and self._queue:
            target, speed, _ = self._queue.popleft()
            self._start_segment(target, speed, now)
        self._advance_dwell(now)

    def _start_segment(self, target: Vector, speed: float, now: float) -> None:
        accel = self.settings[120 + self._axis]
        self._segment = Segment.begin(self._pos, target, now, speed, accel)
        if self._tripwire is not None:
            self._tripwire_origin = (self._pos[self._axis], self._tripwire)
            self._tripwire = None

    def _advance_dwell(self, now: float) -> None:
        if self._blocked != "dwell" or self._segment or self._queue or self.state != "Idle":
            return
        if self._dwell_end is None:
            self._dwell_end = now + self._dwell_s
        if now >= self._dwell_end:
            self._blocked, self._dwell_end = None, None
            self._emit("ok")

    def _check_tripwire(self) -> None:
        if self._tripwire_origin is not None:
            origin, degrees = self._tripwire_origin
            if abs(self._pos[self._axis] - origin) >= degrees:
                self._tripwire_origin = None
                self.tripped = True

    def _alarm_now(self, code: int, critical: bool) -> None:
        self._advance(time.monotonic())  # where the motor is right now
        # A soft limit decelerates first (limits_soft_check): its position is kept.
        if code in (1, 3, 6) or (self._segment is not None and code != 2):
            self.position_lost = True
        self.halt()
        self.state = "Alarm"
        self._critical = critical
        self._emit(f"ALARM:{code}")
        if code in (1, 2):
            self._emit("[MSG:Reset to continue]")

    def _quantised(self, pos: Vector) -> Vector:
        return tuple(
            round(x * self.settings[100 + i]) / self.settings[100 + i] for i, x in enumerate(pos)
        )
