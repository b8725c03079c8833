"""GrblProtocol and GrblPlatform against a scripted transport: exact (sent, replies) pairs,
every pair must be used (PyMeasure's expected_protocol style)."""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Iterable

import pytest

from drivers.errors import (
    DeviceTimeoutError,
    GrblAlarm,
    GrblError,
    PlatformError,
    PortError,
    PortVanishedError,
)
from drivers.grbl.platform import GrblPlatform, GrblPlatformSettings, move_duration_s
from drivers.grbl.protocol import GrblProtocol
from drivers.grbl.transport import SerialTransport
from tests.sim_speed import QUICK_LINK

Pair = tuple[bytes, list[bytes]]


class ScriptedTransport:
    """A ByteTransport replaying a script: each write must be the next expected one, and
    queues that pair's replies for reading."""

    def __init__(self, pairs: Iterable[Pair], pending: Iterable[bytes] = ()) -> None:
        self._pairs: deque[Pair] = deque(pairs)
        self._pending: deque[bytes] = deque(pending)
        self.closed = False

    def write(self, data: bytes) -> None:
        assert self._pairs, f"unexpected write {data!r}: the script is used up"
        expected, replies = self._pairs.popleft()
        assert data == expected, f"sent {data!r}, the script expected {expected!r}"
        self._pending.extend(replies)

    def read_line(self, timeout_s: float) -> bytes | None:
        if self._pending:
            return self._pending.popleft()
        time.sleep(min(timeout_s, 0.01))
        return None

    def close(self) -> None:
        self.closed = True

    def assert_used(self) -> None:
        assert not self._pairs, f"pairs never sent: {list(self._pairs)}"


class DeadTransport(ScriptedTransport):
    def write(self, data: bytes) -> None:
        raise PortVanishedError("serial port /dev/fake vanished on write")


BANNER = [b"", b"Grbl 1.1h ['$' for help]"]
HANDSHAKE: Pair = (b"\x18", BANNER)
IDENTIFY: Pair = (b"$I\n", [b"[VER:1.1h.20190825:turntable-7]", b"[OPT:V,15,128]", b"ok"])


GC_MM: Pair = (b"$G\n", [b"[GC:G0 G54 G17 G21 G90 G94 M5 M9 T0 F0 S0]", b"ok"])
MODAL: Pair = (b"G21 G90 G94\n", [b"ok"])


def offsets_pair(g54: str = "0.000,0.000,0.000", g92: str = "0.000,0.000,0.000") -> Pair:
    zeros = b"0.000,0.000,0.000"
    lines = [f"[G54:{g54}]".encode(), *(b"[G5%d:%s]" % (i, zeros) for i in range(5, 10)),
             b"[G28:" + zeros + b"]", b"[G30:" + zeros + b"]", f"[G92:{g92}]".encode(),
             b"[TLO:0.000]", b"[PRB:0.000,0.000,0.000:0]", b"ok"]
    return (b"$#\n", lines)


MODAL_SETUP: list[Pair] = [GC_MM, MODAL, GC_MM, offsets_pair()]


def settings_pair(steps: str = "8.889", homing: str = "0") -> Pair:
    lines = [b"$0=10", b"$10=1", f"$22={homing}".encode(), f"$100={steps}".encode(),
             b"$101=250.000", b"$102=250.000", b"$110=3600.000", b"$120=120.000", b"ok"]
    return (b"$$\n", lines)


def idle_at(deg: float) -> Pair:
    return (b"?", [f"<Idle|MPos:{deg:.3f},0.000,0.000|FS:0,0>".encode()])


def connected(script: list[Pair], **overrides: object) -> tuple[GrblPlatform, ScriptedTransport]:
    transport = ScriptedTransport([HANDSHAKE, IDENTIFY, settings_pair(), *MODAL_SETUP, *script])
    platform = make_platform(transport, **overrides)
    platform.connect()
    return platform, transport


def make_platform(transport: ScriptedTransport, **overrides: object) -> GrblPlatform:
    options: dict[str, object] = {"port": "/dev/fake", "response_timeout_s": 0.3,
                                  "banner_timeout_s": 0.3, **QUICK_LINK}
    options.update(overrides)
    settings = GrblPlatformSettings(**options)  # type: ignore[arg-type]
    return GrblPlatform(settings, transport_factory=lambda port, baud: transport)


# -- connect ---------------------------------------------------------------------------
def test_connect_handshakes_and_identifies() -> None:
    transport = ScriptedTransport([HANDSHAKE, IDENTIFY, settings_pair(), *MODAL_SETUP])
    platform = make_platform(transport)
    identity = platform.connect()
    transport.assert_used()
    assert identity.kind == "grbl"
    assert identity.model == "GRBL"
    assert identity.firmware == "1.1h.20190825"
    assert identity.serial == "turntable-7"
    assert identity.address == "/dev/fake"
    assert identity.extra["options"] == "V,15,128"
    assert platform.board_settings[100] == pytest.approx(8.889)
    assert platform.warnings == []


def test_noise_before_the_banner_is_tolerated() -> None:
    noisy = (b"\x18", [b"\xff\xfe\x00", b"[MSG:jun", b"\x00Grbl 1.1h ['$' for help]"])
    transport = ScriptedTransport([noisy, IDENTIFY, settings_pair(), *MODAL_SETUP])
    assert make_platform(transport).connect().firmware == "1.1h.20190825"
    transport.assert_used()


def test_steps_per_degree_mismatch_is_a_warning() -> None:
    transport = ScriptedTransport(
        [HANDSHAKE, IDENTIFY, settings_pair(steps="80.000"), *MODAL_SETUP])
    platform = make_platform(transport)
    platform.connect()
    transport.assert_used()
    assert len(platform.warnings) == 1
    assert "$100=80" in platform.warnings[0]
    assert "8.889" in platform.warnings[0]


def test_axis_missing_from_stock_grbl_is_a_warning() -> None:
    transport = ScriptedTransport([HANDSHAKE, IDENTIFY, settings_pair(), *MODAL_SETUP])
    platform = make_platform(transport, axis="A")
    platform.connect()
    assert any("$103" in w and "X, Y and Z" in w for w in platform.warnings)


def test_board_locked_at_start_is_refused_with_the_fix() -> None:
    locked = (b"\x18", [*BANNER, b"[MSG:'$H'|'$X' to unlock]"])
    transport = ScriptedTransport([locked, IDENTIFY, settings_pair(homing="1")])
    platform = make_platform(transport)
    with pytest.raises(PlatformError, match="unlock_alarm=true"):
        platform.connect()
    transport.assert_used()
    assert transport.closed


def test_board_locked_at_start_is_unlocked_on_request() -> None:
    locked = (b"\x18", [*BANNER, b"[MSG:'$H'|'$X' to unlock]"])
    unlock = (b"$X\n", [b"[MSG:Caution: Unlocked]", b"ok"])
    transport = ScriptedTransport(
        [locked, IDENTIFY, settings_pair(homing="1"), unlock, *MODAL_SETUP])
    platform = make_platform(transport, unlock_alarm=True)
    platform.connect()
    transport.assert_used()
    assert any("$X" in w for w in platform.warnings)


def test_homing_on_connect() -> None:
    locked = (b"\x18", [*BANNER, b"[MSG:'$H'|'$X' to unlock]"])
    home = (b"$H\n", [b"ok"])
    transport = ScriptedTransport([locked, IDENTIFY, settings_pair(homing="1"), home, *MODAL_SETUP])
    make_platform(transport, homing=True).connect()
    transport.assert_used()


def test_homing_disabled_on_the_board_is_explained() -> None:
    platform, transport = connected([(b"$H\n", [b"error:5"])])
    with pytest.raises(PlatformError, match=r"\$22=0") as info:
        platform.home()
    assert isinstance(info.value.__cause__, GrblError)
    transport.assert_used()


def test_no_banner_times_out() -> None:
    transport = ScriptedTransport([(b"\x18", [b"garbage"])])
    with pytest.raises(DeviceTimeoutError, match="banner"):
        make_platform(transport).connect()
    assert transport.closed


# -- moves -----------------------------------------------------------------------------
def test_move_is_complete_when_the_dwell_answers() -> None:
    move = (b"G21 G53 G0 X90.000\n", [b"ok"])
    dwell = (b"G4 P0.01\n", [b"<Run|MPos:45.000,0.000,0.000|FS:3600,0>", b"ok"])
    platform, transport = connected([idle_at(0.0), move, dwell, idle_at(90.0)])
    platform.move_to(math.pi / 2)
    assert platform.position() == pytest.approx(math.pi / 2)
    transport.assert_used()


def test_move_on_another_axis_with_negative_angle() -> None:
    move = (b"G21 G53 G0 Y-45.500\n", [b"ok"])
    platform, transport = connected(
        [(b"?", [b"<Idle|MPos:0.000,10.000,0.000>"]), move, (b"G4 P0.01\n", [b"ok"])],
        axis="Y",
    )
    platform.move_to(math.radians(-45.5))
    transport.assert_used()


def test_error_is_raised_with_code_and_meaning() -> None:
    platform, transport = connected([idle_at(0.0), (b"G21 G53 G0 X10.000\n", [b"error:20"])])
    with pytest.raises(GrblError) as info:
        platform.move_to(math.radians(10.0))
    assert info.value.code == 20
    assert "unsupported" in info.value.meaning
    assert info.value.command == "G21 G53 G0 X10.000"
    transport.assert_used()


def test_alarm_pushed_during_a_move_is_raised_and_remembered() -> None:
    move = (b"G21 G53 G0 X90.000\n", [b"ok"])
    dwell = (b"G4 P0.01\n", [b"ALARM:1", b"[MSG:Reset to continue]"])
    platform, transport = connected([idle_at(0.0), move, dwell])
    with pytest.raises(GrblAlarm) as info:
        platform.move_to(math.pi / 2)
    assert info.value.code == 1
    assert "hard limit" in info.value.meaning
    transport.assert_used()
    # Locked now: the next move is refused without a byte sent (the script is used up).
    with pytest.raises(GrblAlarm):
        platform.move_to(0.0)


def test_reset_banner_during_a_move_is_a_platform_error() -> None:
    move = (b"G21 G53 G0 X90.000\n", [b"ok"])
    dwell = (b"G4 P0.01\n", BANNER)
    platform, transport = connected([idle_at(0.0), move, dwell])
    with pytest.raises(PlatformError, match="reset"):
        platform.move_to(math.pi / 2)
    transport.assert_used()


def test_move_timeout_is_bounded_by_the_estimate() -> None:
    assert move_duration_s(90.0, 3600.0, 120.0) == pytest.approx(2.0)  # trapezoid
    assert move_duration_s(10.0, 3600.0, 120.0) == pytest.approx(2 * math.sqrt(10 / 120))
    assert move_duration_s(0.0, 3600.0, 120.0) == 0.0
    platform, _ = connected([], motion_timeout_s=3.0)
    assert platform._move_timeout_s(90.0) == pytest.approx(3.0)  # capped
    assert platform._move_timeout_s(1.0) < 3.0


# -- protocol details ------------------------------------------------------------------
def test_push_messages_before_ok_are_handled() -> None:
    gc_line = b"[GC:G0 G54 G17 G21 G90 G94 M5 M9 T0 F0 S0]"
    transport = ScriptedTransport(
        [(b"$G\n", [b"<Run|MPos:5.000,0.000,0.000|FS:10,0>", b"[MSG:Pgm End]", gc_line, b"ok"])]
    )
    protocol = GrblProtocol(transport)
    info = protocol.command("$G", 0.3)
    assert info == ["[MSG:Pgm End]", gc_line.decode()]
    assert protocol.last_status is not None and protocol.last_status.state == "Run"
    assert list(protocol.messages) == ["Pgm End"]
    transport.assert_used()


def test_stale_answers_are_dropped_before_a_command() -> None:
    transport = ScriptedTransport([(b"$I\n", [b"[VER:1.1h.20190825:]", b"ok"])],
                                  pending=[b"ok", b"error:9"])
    assert GrblProtocol(transport).command("$I", 0.3) == ["[VER:1.1h.20190825:]"]


def test_garbled_status_is_skipped_and_polled_again() -> None:
    transport = ScriptedTransport(
        [(b"?", [b"<Idle|MPos:1\xff.0"]), (b"?", [b"<Idle|WPos:9.000,0.000,0.000|WCO:1.0,0,0>"])]
    )
    protocol = GrblProtocol(transport, status_poll_s=0.05)
    report = protocol.status(1.0)
    assert protocol.machine_position(report) == (10.0, 0.0, 0.0)
    assert protocol.garbled_count == 1
    transport.assert_used()


def test_command_without_answer_times_out_within_its_bound() -> None:
    transport = ScriptedTransport([(b"G4 P0.01\n", [])])
    started = time.monotonic()
    with pytest.raises(DeviceTimeoutError, match="G4 P0.01"):
        GrblProtocol(transport).command("G4 P0.01", 0.25)
    assert time.monotonic() - started < 2.0


def test_status_without_report_times_out() -> None:
    transport = ScriptedTransport([(b"?", [])] * 3)
    with pytest.raises(DeviceTimeoutError, match="status"):
        GrblProtocol(transport, status_poll_s=0.1).status(0.25)


def test_overlong_line_is_refused_before_sending() -> None:
    transport = ScriptedTransport([])
    with pytest.raises(PlatformError, match="at most 80"):
        GrblProtocol(transport).command("G0 X" + "1" * 80, 0.3)


# -- stop and close --------------------------------------------------------------------
def test_stop_holds_then_resets() -> None:
    hold = (b"!", [])
    held = (b"?", [b"<Hold:0|MPos:33.000,0.000,0.000|FS:0,0>"])
    reset = (b"\x18", BANNER)
    platform, transport = connected([hold, held, reset])
    platform.stop()
    transport.assert_used()


def test_stop_after_a_limit_alarm_is_a_reset_without_a_status_query() -> None:
    move = (b"G21 G53 G0 X90.000\n", [b"ok"])
    dwell = (b"G4 P0.01\n", [b"ALARM:1", b"[MSG:Reset to continue]"])
    reset = (b"\x18", [*BANNER, b"[MSG:'$H'|'$X' to unlock]"])
    platform, transport = connected([idle_at(0.0), move, dwell, reset])
    with pytest.raises(GrblAlarm):
        platform.move_to(math.pi / 2)
    platform.stop()  # a "!" or "?" here would break the script
    transport.assert_used()


def test_a_garbled_completion_is_confirmed_by_a_status_query() -> None:
    move = (b"G21 G53 G0 X90.000\n", [b"ok"])
    dwell = (b"G4 P0.01\n", [b"o\xffk"])
    confirm = (b"?", [b"<Idle|MPos:90.000,0.000,0.000|FS:0,0>"])
    platform, transport = connected([idle_at(0.0), move, dwell, confirm])
    platform.move_to(math.pi / 2)
    transport.assert_used()


def test_a_garbled_line_while_still_moving_is_not_taken_for_the_ok() -> None:
    move = (b"G21 G53 G0 X90.000\n", [b"ok"])
    dwell = (b"G4 P0.01\n", [b"[MSG:\xff]"])
    running = (b"?", [b"<Run|MPos:40.000,0.000,0.000|FS:3600,0>", b"ok"])
    platform, transport = connected([idle_at(0.0), move, dwell, running])
    platform.move_to(math.pi / 2)  # returns on the real ok, after the Run report
    transport.assert_used()


def test_old_firmware_is_refused() -> None:
    transport = ScriptedTransport([(b"\x18", [b"", b"Grbl 0.9j ['$' for help]"])])
    with pytest.raises(PlatformError, match=r"0\.9j.*GRBL 1\.1 only"):
        make_platform(transport).connect()
    transport.assert_used()


def test_a_work_offset_and_startup_block_are_noted() -> None:
    handshake = (b"\x18", [*BANNER, b">G20:ok"])
    inches = (b"$G\n", [b"[GC:G0 G54 G17 G20 G90 G94 M5 M9 T0 F0 S0]", b"ok"])
    transport = ScriptedTransport([handshake, IDENTIFY, settings_pair(), inches, MODAL, GC_MM,
                                   offsets_pair(g54="30.000,0.000,0.000")])
    platform = make_platform(transport)
    platform.connect()
    transport.assert_used()
    notes = " / ".join(platform.notes)
    assert "startup block 'G20'" in notes and "inch mode" in notes and "G54 X30.000" in notes


def test_stop_on_a_dead_link_does_not_raise() -> None:
    transport = DeadTransport([])
    platform = make_platform(transport)
    platform._protocol = GrblProtocol(transport)  # as if connected, then the cable went
    platform.stop()
    platform.close()
    platform.close()
    assert transport.closed


def test_unconnected_platform_refuses_moves() -> None:
    platform = make_platform(ScriptedTransport([]))
    platform.stop()  # harmless
    with pytest.raises(PlatformError, match="not connected"):
        platform.move_to(0.0)


# -- the pyserial transport on a URL ---------------------------------------------------
def test_serial_transport_reads_whole_lines_within_a_deadline() -> None:
    transport = SerialTransport("loop://")
    transport.write(b"ok\r\n[MSG:x]\r\npartial")
    assert transport.read_line(0.5) == b"ok"
    assert transport.read_line(0.5) == b"[MSG:x]"
    started = time.monotonic()
    assert transport.read_line(0.1) is None  # an unfinished line is kept, not returned
    assert time.monotonic() - started < 1.0
    transport.write(b" line\n")
    assert transport.read_line(0.5) == b"partial line"
    assert transport.read_line(0.0) is None
    transport.close()
    transport.close()
    with pytest.raises(PortError, match="closed"):
        transport.write(b"?")
