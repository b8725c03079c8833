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
from drivers.sim.grbl_emulator_motion import Segment, Vector

BANNER = "Grbl 1.1h ['$' for help]"
_MAX_LINE = 80
_OVERFLOW = "\x00overflow"  # marks a received line longer than GRBL's buffer
_SETTING_WRITE_RE = re.compile(r"^\$(\d+)=(.*)$")
_ALLOWED_G = {0, 1, 4, 17, 20, 21, 54, 90, 91, 94}
_ALLOWED_M = {0, 1, 2, 3, 4, 5, 8, 9, 30}
_MOVING = ("Run", "Hold:1", "Jog", "Home")


class GrblFirmware:
    """GRBL 1.1h with a turntable on `axis`; not thread-safe (the emulator locks)."""

    def __init__(
        self, emit: Callable[[str], None], axis: str, steps_per_degree: float,
        max_rate_deg_per_min: float, accel_deg_per_s2: float, homing_enabled: bool,
    ) -> None:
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
        self._absolute, self._motion, self._feed = True, 0, 0.0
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
        self._reports = 0

    # -- public ------------------------------------------------------------------------
    @property
    def motor_deg(self) -> float:
        """Where the platform axis's stepper is, degrees (whole steps)."""
        return self._quantised(self._pos)[self._axis]

    @property
    def moving(self) -> bool:
        return self._segment is not None

    def boot(self) -> None:
        """Power-up or reset message: banner, and the lock message when in alarm."""
        self._emit("")
        self._emit(BANNER)
        if self.state == "Alarm":
            self._emit("[MSG:'$H'|'$X' to unlock]")
        self._reports = 0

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
        mask = int(self.settings[10])
        pos = ",".join(f"{x:.3f}" for x in self._quantised(self._pos))
        speed = self._segment.sample(now)[1] * 60.0 if self._segment else 0.0
        fields = [self.state, f"{'MPos' if mask & 1 else 'WPos'}:{pos}", f"FS:{speed:.0f},0"]
        if mask & 2:
            fields.append(f"Bf:{15 - len(self._queue)},128")
        if self._reports % 10 == 0:
            fields.append("WCO:" + ",".join("0.000" for _ in self.axes))
        self._reports += 1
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
        self._absolute, self._motion = True, 0
        if self.state != "Alarm":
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
        self._emit("ok")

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
            mode = "G90" if self._absolute else "G91"
            self._emit(f"[GC:G{self._motion} G54 G17 G21 {mode} G94 M5 M9 T0 F{self._feed:g} S0]")
        elif text == "$#":
            zeros = ",".join("0.000" for _ in self.axes)
            for name in ("G54", "G55", "G56", "G57", "G58", "G59", "G28", "G30", "G92"):
                self._emit(f"[{name}:{zeros}]")
            self._emit("[TLO:0.000]")
        elif text == "$N":
            self._emit("$N0=")
            self._emit("$N1=")
        elif text == "$X":
            if self.state == "Alarm":
                self._emit("[MSG:Caution: Unlocked]")
                self.state = "Idle"
        elif text == "$H":
            if int(self.settings[22]) != 1:
                raise gc.GcodeError(gc.E_DISABLED)
            self.state, self._blocked = "Home", "home"
            self._planned = (0.0,) * len(self.axes)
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
        self.settings[key] = value

    def _gcode(self, text: str) -> bool:
        """Validate then apply one G-code block; False when its ok comes later (dwell)."""
        block = gc.parse_block(text, self.axes)
        motions = [g for g in block.g_codes if g in (0, 1)]
        if any(g not in _ALLOWED_G for g in block.g_codes) or any(
            m not in _ALLOWED_M for m in block.m_codes
        ):
            raise gc.GcodeError(gc.E_UNSUPPORTED)
        if len(motions) > 1 or (90 in block.g_codes and 91 in block.g_codes):
            raise gc.GcodeError(gc.E_MODAL)
        dwell = 4 in block.g_codes
        if dwell and "P" not in block.words:
            raise gc.GcodeError(gc.E_NO_P)
        if dwell and block.words["P"] < 0:
            raise gc.GcodeError(gc.E_NEGATIVE)
        motion = int(motions[0]) if motions else self._motion
        feed = block.words.get("F", self._feed)
        axis_words = {a: block.words[a] for a in self.axes if a in block.words}
        if axis_words and motion == 1 and feed <= 0:
            raise gc.GcodeError(gc.E_FEED)
        # valid: apply atomically, as GRBL does
        if 90 in block.g_codes or 91 in block.g_codes:
            self._absolute = 90 in block.g_codes
        self._motion, self._feed = motion, feed
        if axis_words:
            self._plan_move(axis_words, motion, "run")
        if dwell:
            self._blocked, self._dwell_s, self._dwell_end = "dwell", block.words["P"], None
            return False
        return True

    def _jog(self, text: str) -> bool:
        if self.state not in ("Idle", "Jog"):
            raise gc.GcodeError(gc.E_NOT_IDLE)
        block = gc.parse_block(gc.clean_line(text), self.axes)
        if "F" not in block.words:
            raise gc.GcodeError(gc.E_FEED)
        axis_words = {a: block.words[a] for a in self.axes if a in block.words}
        absolute = self._absolute
        if 90 in block.g_codes or 91 in block.g_codes:
            absolute = 90 in block.g_codes  # $J= distance mode applies to the jog only
        saved, self._absolute = self._absolute, absolute
        self._plan_move(axis_words, 1, "jog", feed=block.words["F"])
        self._absolute = saved
        return True

    def _plan_move(
        self, axis_words: dict[str, float], motion: int, kind: str, feed: float | None = None
    ) -> None:
        target = list(self._planned)
        for letter, value in axis_words.items():
            i = self.axes.index(letter)
            target[i] = value if self._absolute else target[i] + value
        end = self._quantised(tuple(target))
        rate = self.settings[110 + self._axis]
        if motion == 1:
            rate = min(rate, feed if feed is not None else self._feed)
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
        if self._segment is not None or code in (1, 3, 6):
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
