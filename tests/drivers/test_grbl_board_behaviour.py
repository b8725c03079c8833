"""What real GRBL 1.1h boards do and the driver must survive (issue 9), on the emulator
through the real driver and pyserial. tests/drivers/test_grbl_hardware.py runs the same
scenarios (tests/drivers/grbl_scenarios.py) on a real board."""

from __future__ import annotations

import logging
import math
import threading
import time
from collections.abc import Callable, Iterator

import pytest

from drivers.errors import GrblAlarm, GrblError, PlatformError
from drivers.grbl.platform import GrblPlatform, GrblPlatformSettings
from drivers.grbl.protocol import GrblProtocol
from drivers.grbl.transport import SerialTransport
from drivers.sim.grbl_emulator import Fault, GrblEmulator
from tests.drivers import grbl_scenarios as scenarios
from tests.sim_speed import QUICK_LINK, QUICK_PROTOCOL

FAST = {"max_rate_deg_per_min": 360000.0, "accel_deg_per_s2": 100000.0}
SLOW = {"max_rate_deg_per_min": 3000.0, "accel_deg_per_s2": 3000.0}  # 50 deg/s
STEP_DEG = 1.0 / 8.889
# The documented soft-limit turntable (docs/hardware.md): homing toward +, travel 360 deg,
# platform angle 0 at machine -270, so 0..180 deg is machine -270..-90.
SOFT_LIMIT_BOARD = {20: 1, 21: 0, 22: 1, 23: 0, 27: 1.0, 130: 360.0}
SOFT_LIMIT_ORIGIN_DEG = -270.0


@pytest.fixture
def emulator() -> Iterator[GrblEmulator]:
    with GrblEmulator(**FAST) as board:  # type: ignore[arg-type]
        yield board


@pytest.fixture
def make() -> Iterator[Callable[..., GrblPlatform]]:
    made: list[GrblPlatform] = []

    def build(port: str, factory: object = None, **overrides: object) -> GrblPlatform:
        options: dict[str, object] = {"port": port, "response_timeout_s": 0.5,
                                      "banner_timeout_s": 1.0, "motion_timeout_s": 10.0,
                                      **QUICK_LINK}
        options.update(overrides)
        platform = GrblPlatform(GrblPlatformSettings(**options),  # type: ignore[arg-type]
                                transport_factory=factory)  # type: ignore[arg-type]
        made.append(platform)
        return platform

    yield build
    for platform in made:
        platform.close()


def raw_session(port: str) -> GrblProtocol:
    protocol = GrblProtocol(SerialTransport(port), **QUICK_PROTOCOL)
    protocol.handshake(1.0)
    return protocol


# -- coordinates -----------------------------------------------------------------------
def test_a_stored_work_offset_does_not_shift_the_platform(emulator, make) -> None:
    position, notes = scenarios.with_stored_work_offset(emulator.port, make, 30.0, 90.0)
    assert position == pytest.approx(90.0, abs=STEP_DEG)
    assert any("G54 X30.000" in n and "G53" in n for n in notes)
    assert "G21 G53 G0 X90.000" in emulator.received_lines
    assert emulator.work_offset[0] == 0.0  # restored by the scenario


def test_the_motor_goes_where_asked_with_an_offset_and_wpos_reports(emulator, make) -> None:
    emulator.configure(settings={10: 0}, offsets={0: (30.0,)})  # WPos reports, G54 X30
    platform = make(emulator.port)
    identity = platform.connect()
    assert any("G54 X30.000" in n for n in identity.extra["notes"])  # into the manifest
    platform.move_to(math.radians(90.0))
    assert emulator.motor_deg == pytest.approx(90.0, abs=STEP_DEG)
    # WPos + WCO: right from the first report (WCO seeded from $#)
    assert math.degrees(platform.position()) == pytest.approx(90.0, abs=STEP_DEG)


def test_an_inch_startup_block_is_reported_and_overridden(emulator, make) -> None:
    position, notes = scenarios.with_inch_startup_block(emulator.port, make, 2.0)
    assert position == pytest.approx(2.0, abs=STEP_DEG)  # not 50.8
    assert any("'G20'" in n and "(ok)" in n for n in notes)
    assert any("inch mode" in n for n in notes)


def test_startup_block_echo_is_parsed_not_garbled(emulator) -> None:
    emulator.configure(startup_lines=["G20", "G91"])
    protocol = raw_session(emulator.port)
    try:
        assert protocol.startup_blocks == [("G20", "ok"), ("G91", "ok")]
        assert protocol.garbled_count == 0
        assert any("G20" in w and "G91" in w for w in protocol.command("$G", 0.5))
    finally:
        protocol.close()


def test_g92_and_g10_l20_offsets_appear_as_wco(emulator) -> None:
    protocol = raw_session(emulator.port)
    try:
        protocol.command("G0 X10", 0.5)
        protocol.command("G4 P0", 1.0)
        protocol.command("G92 X0", 0.5)  # here reads 0: G92 = 10
        report = protocol.status(0.5)
        assert protocol.wco is not None
        assert protocol.wco[0] == pytest.approx(10.0, abs=STEP_DEG)
        assert report.mpos is not None and report.mpos[0] == pytest.approx(10.0, abs=STEP_DEG)
        protocol.command("G92.1", 0.5)
        protocol.command("G10 L20 P1 X5", 0.5)  # here reads 5: G54 = 5
        protocol.status(0.5)
        assert protocol.wco[0] == pytest.approx(5.0, abs=STEP_DEG)
        protocol.command("G0 X0", 0.5)  # work 0 = machine 5
        protocol.command("G4 P0", 1.0)
        assert emulator.motor_deg == pytest.approx(5.0, abs=STEP_DEG)
        protocol.command("G20 G53 G0 X1", 0.5)  # inches, machine coordinates
        protocol.command("G4 P0", 1.0)
        assert emulator.motor_deg == pytest.approx(25.4, abs=STEP_DEG)
    finally:
        protocol.close()
    protocol = raw_session(emulator.port)  # a reset clears G92 but keeps G54 (EEPROM)
    try:
        assert [line for line in protocol.command("$#", 0.5) if "G92" in line] == [
            "[G92:0.000,0.000,0.000]"]
        assert emulator.work_offset[0] == pytest.approx(5.0, abs=STEP_DEG)
    finally:
        protocol.close()


# -- alarms ----------------------------------------------------------------------------
def test_no_status_report_in_a_limit_alarm_until_reset(emulator) -> None:
    protocol = raw_session(emulator.port)
    try:
        emulator.inject(Fault.HARD_LIMIT_ALARM)
        with pytest.raises(GrblAlarm):  # the pushed ALARM:1
            protocol.status(0.3)
        with pytest.raises(GrblAlarm):  # the driver knows no report will come
            protocol.status(0.3)
        protocol.realtime(b"?")  # and indeed the board answers nothing
        deadline = time.monotonic() + 0.3
        while time.monotonic() < deadline:
            assert protocol._transport.read_line(0.05) is None
        protocol.handshake(1.0)  # the reset ends the critical-event loop, still locked
        assert protocol.locked
        assert protocol.status(0.5).base_state == "Alarm"
    finally:
        protocol.close()


def test_stop_after_a_limit_alarm_resets_at_once(make) -> None:
    with GrblEmulator(**SLOW) as emulator:  # type: ignore[arg-type]
        platform = make(emulator.port, banner_timeout_s=2.0)
        platform.connect()
        threading.Thread(target=lambda: (
            _wait_until(lambda: emulator.motor_deg > 5.0),
            emulator.inject(Fault.HARD_LIMIT_ALARM)), daemon=True).start()
        with pytest.raises(GrblAlarm):
            platform.move_to(math.radians(90.0))
        sent_before = len(emulator.realtime_received)
        platform.stop()
        # Bounded path: one soft reset, no feed hold and no status query left unanswered.
        assert emulator.realtime_received[sent_before:] == [b"\x18"]
        assert emulator.state == "Alarm"  # main.c keeps the alarm through a reset


def test_soft_limits_need_homing_and_allow_only_negative_travel(emulator) -> None:
    protocol = raw_session(emulator.port)
    try:
        with pytest.raises(GrblError, match="error:10"):
            protocol.command("$20=1", 0.5)
        protocol.command("$22=1", 0.5)
        protocol.command("$20=1", 0.5)
        with pytest.raises(GrblError, match="error:15"):
            protocol.command("$J=G53 X10 F1000", 0.5)  # a jog is refused, not alarmed
        protocol.command("G0 X-90", 0.5)
        protocol.command("G4 P0", 1.0)
        with pytest.raises(GrblAlarm) as info:
            protocol.command("G0 X10", 0.5)
        assert info.value.code == 2
        assert emulator.motor_deg == pytest.approx(-90.0, abs=STEP_DEG)  # position kept
        assert not emulator.position_lost
    finally:
        protocol.close()


def test_the_documented_soft_limit_turntable_scans_0_and_180(make) -> None:
    with GrblEmulator(homing_enabled=True, **FAST) as emulator:  # type: ignore[arg-type]
        emulator.configure(settings=SOFT_LIMIT_BOARD)
        platform = make(emulator.port, homing=True, origin_deg=SOFT_LIMIT_ORIGIN_DEG)
        platform.connect()
        assert platform.warnings == []
        for angle in (0.0, 180.0, 0.0):
            platform.move_to(math.radians(angle))
            assert math.degrees(platform.position()) == pytest.approx(angle, abs=STEP_DEG)
        assert emulator.motor_deg == pytest.approx(-270.0, abs=STEP_DEG)
        with pytest.raises(PlatformError, match="soft-limit travel"):
            platform.move_to(math.radians(300.0))  # machine +30: refused before sending
        assert not any("X30.000" in line for line in emulator.received_lines)
        duration = scenarios.stop_after_soft_limit_alarm(platform, 10.0)
        assert duration < 2.0  # the wait is bounded; benchmarks/grbl_stop.py measures it
        assert emulator.realtime_received[-1] == b"\x18"


def test_the_old_soft_limit_setup_is_refused_with_advice(make) -> None:
    with GrblEmulator(homing_enabled=True, **FAST) as emulator:  # type: ignore[arg-type]
        emulator.configure(settings=SOFT_LIMIT_BOARD)
        platform = make(emulator.port, homing=True)  # origin 0: 180 deg is machine +180
        platform.connect()
        with pytest.raises(PlatformError, match="platform.origin_deg"):
            platform.move_to(math.radians(180.0))


# -- unreadable answers ----------------------------------------------------------------
def test_a_garbled_completion_is_confirmed_by_status(make) -> None:
    with GrblEmulator(**SLOW) as emulator:  # type: ignore[arg-type]
        platform = make(emulator.port)
        platform.connect()
        threading.Thread(target=lambda: (
            _wait_until(lambda: emulator.state == "Run"),
            emulator.inject(Fault.GARBLE_NEXT_LINE)), daemon=True).start()
        started = time.monotonic()
        platform.move_to(math.radians(30.0))  # the dwell's ok arrives garbled
        elapsed = time.monotonic() - started
        assert emulator.motor_deg == pytest.approx(30.0, abs=STEP_DEG)
        assert platform._protocol is not None and platform._protocol.garbled_count == 1
        assert elapsed < 0.6 + 1.0  # the move (~0.6 s), not a timeout
        platform.move_to(0.0)  # and the link is still in step


# -- boot ------------------------------------------------------------------------------
def test_an_arduino_resets_when_its_port_opens_and_locks_again(make) -> None:
    with GrblEmulator(homing_enabled=True, boot_delay_s=0.05, **FAST) as emulator:  # type: ignore[arg-type]
        homed = make(emulator.port, factory=emulator.open_port, homing=True)
        homed.connect()
        homed.move_to(math.radians(45.0))
        homed.close()
        # Reopened: the board rebooted, lost its position and is locked again.
        with pytest.raises(PlatformError, match="starts locked"):
            make(emulator.port, factory=emulator.open_port).connect()
        assert emulator.motor_deg == 0.0


def test_grbl_0_9_is_refused_with_a_message(make) -> None:
    with GrblEmulator(firmware_version="0.9j", **FAST) as emulator:  # type: ignore[arg-type]
        with pytest.raises(PlatformError, match=r"Grbl 0\.9j.*GRBL 1\.1"):
            make(emulator.port).connect()
        protocol = GrblProtocol(SerialTransport(emulator.port), **QUICK_PROTOCOL)
        try:
            protocol.handshake(1.0)
            protocol.realtime(b"?")
            line = protocol._transport.read_line(0.5)
            assert line is not None and line.startswith(b"<Idle,MPos:")  # 0.9's format
        finally:
            protocol.close()


# -- trace -----------------------------------------------------------------------------
def test_every_line_is_traced(emulator, make, caplog: pytest.LogCaptureFixture) -> None:
    platform = make(emulator.port)
    with caplog.at_level(logging.DEBUG, logger="drivers.grbl.serial"):
        platform.connect()
        platform.move_to(math.radians(10.0))
    traced = [r.getMessage() for r in caplog.records if r.name == "drivers.grbl.serial"]
    assert "> 0x18 (soft reset)" in traced
    assert "< Grbl 1.1h ['$' for help]" in traced
    assert "> G21 G53 G0 X10.000" in traced
    assert traced.count("< ok") >= 5


def _wait_until(condition: Callable[[], bool], timeout_s: float = 5.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition() and time.monotonic() < deadline:
        time.sleep(0.002)
