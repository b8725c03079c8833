"""The rotating platform on a GRBL 1.1 board: drivers.protocols.Platform in radians,
spoken to the firmware in degrees (the only place the two meet).

Coordinates: every move is `G21 G53 G0 X<deg>`, in machine coordinates and millimetre
mode, and every read is the machine position (MPos, or WPos + WCO), so a work offset
(G10/G92) or an inch startup block left on the board cannot shift the platform. Platform
angle a is machine position a + origin_deg (soft limits allow only [-$130, 0]).

One move at a time, send-response: the move is only queued by its `ok`; the following
`G4 P0.01` is answered once the planner is empty, that is, when the move is complete.
"""

from __future__ import annotations

import logging
import math
import re
import threading
from collections.abc import Callable
from dataclasses import dataclass

from drivers.errors import DeviceError, GrblAlarm, GrblError, PlatformError, PortError
from drivers.grbl import board_setup
from drivers.grbl.codes import alarm_meaning
from drivers.grbl.port_finder import resolve_port
from drivers.grbl.protocol import (
    FEED_HOLD,
    SOFT_RESET,
    GrblProtocol,
    GrblStatus,
)
from drivers.grbl.transport import ByteTransport, SerialTransport
from drivers.protocols import DeviceIdentity

log = logging.getLogger(__name__)

AXES = "XYZABC"  # GRBL's axis order: $100 + index is the axis's steps/unit setting
_VER_RE = re.compile(r"^\[VER:([^:\]]*):?(.*)\]$")
_OPT_RE = re.compile(r"^\[OPT:(.*)\]$")
_SETTING_RE = re.compile(r"^\$(\d+)=([-+0-9.]+)")
_MOVE_MARGIN = 1.5  # a move's timeout: estimated duration times this, plus a fixed margin
_MOVE_MARGIN_S = 2.0
_HOLD_TIMEOUT_S = 10.0  # longest deceleration a feed hold may take before the reset


@dataclass(frozen=True)
class GrblPlatformSettings:
    """What the driver needs; the station maps its PlatformConfig onto this."""

    port: str
    baudrate: int = 115200
    axis: str = "X"
    steps_per_degree: float = 8.889
    homing: bool = False
    unlock_alarm: bool = False
    response_timeout_s: float = 2.0
    banner_timeout_s: float = 5.0
    motion_timeout_s: float = 120.0
    homing_timeout_s: float = 120.0
    origin_deg: float = 0.0  # machine position (deg) of platform angle 0
    status_poll_s: float = 0.2  # `?` re-sent / state re-polled at this interval
    banner_settle_s: float = 0.15  # after the banner, the link quiet this long

    def __post_init__(self) -> None:
        if self.axis not in AXES:
            raise ValueError(f"axis {self.axis!r} must be one of {', '.join(AXES)}")
        if not self.steps_per_degree > 0:
            raise ValueError(f"steps_per_degree {self.steps_per_degree} must be > 0")
        if not math.isfinite(self.origin_deg):
            raise ValueError(f"origin_deg {self.origin_deg!r} must be a finite number")
        for name in ("response_timeout_s", "banner_timeout_s", "motion_timeout_s",
                     "homing_timeout_s", "status_poll_s", "banner_settle_s"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} {getattr(self, name)} must be > 0 seconds")


TransportFactory = Callable[[str, int], ByteTransport]


def move_duration_s(distance_deg: float, rate_deg_per_min: float, accel_deg_s2: float) -> float:
    """Duration of a trapezoidal (or triangular) move from rest to rest."""
    d = abs(distance_deg)
    v = rate_deg_per_min / 60.0
    if d == 0.0:
        return 0.0
    if d >= v * v / accel_deg_s2:
        return d / v + v / accel_deg_s2
    return 2.0 * math.sqrt(d / accel_deg_s2)


class GrblPlatform:
    """drivers.protocols.Platform for a turntable driven by one GRBL axis."""

    def __init__(
        self, settings: GrblPlatformSettings, transport_factory: TransportFactory | None = None
    ) -> None:
        self.settings = settings
        self._factory: TransportFactory = transport_factory or (
            lambda port, baud: SerialTransport(port, baud)
        )
        self._protocol: GrblProtocol | None = None
        self._io_lock = threading.RLock()  # one exchange at a time; stop() may cut in
        self._warnings: list[str] = []
        self._notes: list[str] = []  # what connect() found and did (station doctor)
        self.board_settings: dict[int, float] = {}
        self._axis_index = AXES.index(settings.axis)

    @property
    def warnings(self) -> list[str]:
        return self._warnings

    @property
    def notes(self) -> list[str]:
        """What connect() found on the board and what it did about it."""
        return self._notes

    # -- Platform ----------------------------------------------------------------------
    def connect(self) -> DeviceIdentity:
        self.close()
        self._warnings, self._notes = [], []
        s = self.settings
        address = resolve_port(s.port)  # usb:VID:PID[:SERIAL] -> today's device path
        protocol = GrblProtocol(self._factory(address, s.baudrate),
                                settle_s=s.banner_settle_s, status_poll_s=s.status_poll_s)
        self._protocol = protocol
        try:
            with self._io_lock:
                version = protocol.handshake(s.banner_timeout_s)
                board_setup.refuse_old_firmware(version, s.port)
                self._notes += board_setup.startup_block_notes(protocol)
                firmware, build, options = self._identify(protocol, version)
                self.board_settings = self._read_settings(protocol)
                self._check_settings()
                if s.homing:
                    self._home(protocol)
                elif protocol.locked:
                    self._unlock_or_refuse(protocol)
                modal, notes = board_setup.establish_modal_state(
                    protocol, s.port, s.response_timeout_s)
                self._notes += notes
                self._notes += board_setup.read_offsets(
                    protocol, modal, s.axis, self._axis_index, s.response_timeout_s)
        except BaseException:
            self.close()
            raise
        return DeviceIdentity(
            kind="grbl", model="GRBL", serial=build, firmware=firmware, address=address,
            extra={"banner_version": version, "options": options, "axis": s.axis,
                   "port_spec": s.port, "origin_deg": s.origin_deg,
                   "notes": list(self._notes)},
        )

    def home(self) -> None:
        with self._io_lock:
            protocol = self._require()
            protocol.clear_interrupt()  # a stop() before this call is over
            self._home(protocol)

    def move_to(self, angle_rad: float) -> None:
        if not math.isfinite(angle_rad):
            raise ValueError(f"target angle {angle_rad!r} rad is not a finite number")
        s = self.settings
        machine_deg = math.degrees(angle_rad) + s.origin_deg
        with self._io_lock:
            protocol = self._require()
            protocol.clear_interrupt()  # a stop() before this call is over
            self._refuse_if_locked(protocol)
            self._refuse_outside_travel(machine_deg)
            start_deg = self._axis_deg(protocol)
            self._refuse_if_locked(protocol)  # an alarm pushed since the last exchange
            timeout = self._move_timeout_s(machine_deg - start_deg)
            tolerance = 0.5 / max(s.steps_per_degree, 1e-9) + 1e-3

            def at_target(report: GrblStatus) -> bool:
                deg = protocol.machine_position(report)[self._axis_index]
                return abs(deg - machine_deg) <= tolerance

            def started_or_done(report: GrblStatus) -> bool:
                return report.base_state == "Run" or (
                    report.base_state == "Idle" and at_target(report))

            def done(report: GrblStatus) -> bool:
                return report.base_state == "Idle" and at_target(report)

            # G21 on every move: a startup block or a sender may have left G20 (inches).
            protocol.command(f"G21 G53 G0 {s.axis}{machine_deg:.3f}", s.response_timeout_s,
                             confirm=started_or_done)
            # its ok: planner empty, move complete
            protocol.command("G4 P0.01", timeout, confirm=done)

    def position(self) -> float:
        with self._io_lock:
            return math.radians(self._axis_deg(self._require()) - self.settings.origin_deg)

    def stop(self) -> None:
        protocol = self._protocol
        if protocol is None:
            return
        try:
            # After a limit alarm GRBL has stopped the motion and answers no status query
            # until reset: no feed hold, no waiting for Hold:0, reset at once.
            critical = protocol.in_critical_alarm
            # A move waiting for its completion gives up (and the lock, if in another
            # thread); the flag stays set so an interrupted wait in this thread gives up too.
            protocol.interrupt()
            if not critical:
                protocol.realtime(FEED_HOLD)  # decelerate without losing steps
            if not self._io_lock.acquire(timeout=self.settings.response_timeout_s + 1.0):
                # Another thread still reads the link: reset blind rather than not at all.
                log.warning("stop(): %s busy; soft reset without waiting", self.settings.port)
                protocol.realtime(SOFT_RESET)
                return
            try:
                if critical:
                    protocol.realtime(SOFT_RESET)
                    protocol.wait_for_banner(self.settings.banner_timeout_s)
                else:
                    self._hold_then_reset(protocol)
            finally:
                self._io_lock.release()
        except (DeviceError, OSError) as exc:  # a dead link has nothing left to stop
            log.warning("stop() on %s: %s", self.settings.port, exc)

    def close(self) -> None:
        protocol, self._protocol = self._protocol, None
        if protocol is None:
            return
        try:
            protocol.close()
        except (DeviceError, OSError) as exc:
            log.warning("closing %s: %s", self.settings.port, exc)

    # -- steps -------------------------------------------------------------------------
    def _require(self) -> GrblProtocol:
        if self._protocol is None:
            raise PlatformError(f"GRBL platform on {self.settings.port} is not connected")
        return self._protocol

    def _refuse_outside_travel(self, machine_deg: float) -> None:
        """With soft limits on, GRBL raises ALARM:2 for a target outside [-$130, 0]."""
        if self.board_settings.get(20, 0.0) != 1.0:
            return
        travel = self.board_settings.get(130 + self._axis_index, 0.0)
        if -travel <= machine_deg <= 0.0:
            return
        angle = machine_deg - self.settings.origin_deg
        raise PlatformError(
            f"platform angle {angle:.1f} deg is machine position {machine_deg:.1f} deg, "
            f"outside GRBL's soft-limit travel [{-travel:g}, 0] ($20=1, ${130 + self._axis_index}"
            f"={travel:g}): set platform.origin_deg so the scan's angles fall inside "
            "(docs/hardware.md)"
        )

    def _identify(self, protocol: GrblProtocol, version: str) -> tuple[str, str, str]:
        firmware, build, options = version, "", ""
        for line in protocol.command("$I", self.settings.response_timeout_s):
            if (ver := _VER_RE.match(line)) is not None:
                firmware, build = ver.group(1), ver.group(2)
            elif (opt := _OPT_RE.match(line)) is not None:
                options = opt.group(1)
        return firmware, build, options

    def _read_settings(self, protocol: GrblProtocol) -> dict[int, float]:
        values: dict[int, float] = {}
        for line in protocol.command("$$", self.settings.response_timeout_s):
            match = _SETTING_RE.match(line)
            if match is not None:
                values[int(match.group(1))] = float(match.group(2))
        return values

    def _check_settings(self) -> None:
        s = self.settings
        key = 100 + self._axis_index
        board = self.board_settings.get(key)
        if board is None:
            self._warn(
                f"the board lists no ${key} (steps per unit of axis {s.axis}); stock GRBL has "
                "only X, Y and Z"
            )
        elif not math.isclose(board, s.steps_per_degree, rel_tol=1e-3, abs_tol=1e-3):
            self._warn(
                f"board ${key}={board:g} steps per degree but platform.steps_per_degree is "
                f"{s.steps_per_degree:g}: commanded angles will be off by a factor "
                f"{board / s.steps_per_degree:.4f}; make them match"
            )
        if s.homing and self.board_settings.get(22, 0.0) != 1.0:
            self._warn("platform.homing is set but the board reports $22=0 (homing disabled)")

    def _unlock_or_refuse(self, protocol: GrblProtocol) -> None:
        code = protocol.alarm_code
        why = f"ALARM:{code} ({alarm_meaning(code)})" if code else "homing required"
        if self.settings.unlock_alarm:
            protocol.command("$X", self.settings.response_timeout_s)
            self._warn(f"board started locked ({why}); cleared with $X: position may be wrong")
            return
        raise PlatformError(
            f"GRBL board on {self.settings.port} starts locked in alarm ({why}): home it "
            "(platform.homing=true with $22=1 on the board) or set platform.unlock_alarm=true "
            "to clear the lock with $X"
        )

    def _home(self, protocol: GrblProtocol) -> None:
        try:
            protocol.command("$H", self.settings.homing_timeout_s)
        except GrblError as exc:
            if exc.code == 5:
                raise PlatformError(
                    f"homing is disabled on the board on {self.settings.port} ($22=0): enable "
                    "it with $22=1 (limit switches needed) or set platform.homing=false"
                ) from exc
            raise

    def _refuse_if_locked(self, protocol: GrblProtocol) -> None:
        if not protocol.locked:
            return
        if protocol.alarm_code is not None:
            raise GrblAlarm(protocol.alarm_code, alarm_meaning(protocol.alarm_code))
        raise PlatformError(
            f"GRBL board on {self.settings.port} is locked in alarm: home it or reconnect "
            "with platform.unlock_alarm=true"
        )

    def _axis_deg(self, protocol: GrblProtocol) -> float:
        report = protocol.status(self.settings.response_timeout_s)
        coords = protocol.machine_position(report)
        if len(coords) <= self._axis_index:
            raise PlatformError(
                f"status report has {len(coords)} axes, none for axis {self.settings.axis}"
            )
        return coords[self._axis_index]

    def _move_timeout_s(self, distance_deg: float) -> float:
        s = self.settings
        rate = self.board_settings.get(110 + self._axis_index, 0.0)
        accel = self.board_settings.get(120 + self._axis_index, 0.0)
        if rate <= 0 or accel <= 0:
            return s.motion_timeout_s
        estimate = move_duration_s(distance_deg, rate, accel)
        return min(s.motion_timeout_s, estimate * _MOVE_MARGIN + _MOVE_MARGIN_S)

    def _hold_then_reset(self, protocol: GrblProtocol) -> None:
        """Feed hold already sent: wait until it has decelerated, then soft-reset (no
        ALARM:3 once stopped) so the queued motion is gone and the board is quiet."""
        try:
            protocol.wait_for_state({"Hold:0", "Idle", "Alarm"}, _HOLD_TIMEOUT_S,
                                    report_timeout_s=self.settings.response_timeout_s)
        except PortError:
            raise
        except DeviceError as exc:  # no report or an alarm: reset anyway
            log.warning("while holding on %s: %s", self.settings.port, exc)
        protocol.realtime(SOFT_RESET)
        protocol.wait_for_banner(self.settings.banner_timeout_s)

    def _warn(self, message: str) -> None:
        self._warnings.append(message)
        log.warning("%s: %s", self.settings.port, message)
