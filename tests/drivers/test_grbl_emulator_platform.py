"""The real GrblPlatform and pyserial against the GRBL emulator on a pseudo-terminal."""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable, Iterator

import numpy as np
import pytest
import serial

from drivers.errors import (
    DeviceTimeoutError,
    GrblAlarm,
    GrblError,
    PlatformError,
    PortBusyError,
    PortNotFoundError,
    PortVanishedError,
)
from drivers.grbl.platform import GrblPlatform, GrblPlatformSettings
from drivers.grbl.protocol import GrblProtocol
from drivers.grbl.transport import SerialTransport
from drivers.sim.grbl_emulator import DisconnectAfter, Fault, GrblEmulator
from drivers.sim.grbl_emulator_motion import Profile
from drivers.sim.rig import RigMechanics, SimRig
from tests.sim_speed import QUICK_LINK, QUICK_PROTOCOL

FAST = {"max_rate_deg_per_min": 360000.0, "accel_deg_per_s2": 100000.0}
SLOW = {"max_rate_deg_per_min": 9000.0, "accel_deg_per_s2": 3000.0}  # 150 deg/s
STEP_DEG = 1.0 / 8.889


class RecordingRig(SimRig):
    """A SimRig that also keeps every set_motor call."""

    def __init__(self) -> None:
        super().__init__(RigMechanics.seeded(3, 1.0, 0.005), np.eye(4))
        self.calls: list[tuple[float, bool]] = []

    def set_motor(self, motor_deg: float, moving: bool) -> None:
        self.calls.append((motor_deg, moving))
        super().set_motor(motor_deg, moving)


@pytest.fixture
def make_emulator() -> Iterator[Callable[..., GrblEmulator]]:
    started: list[GrblEmulator] = []

    def make(**kwargs: object) -> GrblEmulator:
        options: dict[str, object] = dict(FAST)
        options.update(kwargs)
        emulator = GrblEmulator(**options)  # type: ignore[arg-type]
        emulator.start()
        started.append(emulator)
        return emulator

    yield make
    for emulator in started:
        emulator.stop()


@pytest.fixture
def platforms() -> Iterator[Callable[..., GrblPlatform]]:
    made: list[GrblPlatform] = []

    def make(port: str, **overrides: object) -> GrblPlatform:
        options: dict[str, object] = {"port": port, "response_timeout_s": 0.5,
                                      "banner_timeout_s": 1.0, "motion_timeout_s": 10.0,
                                      **QUICK_LINK}
        options.update(overrides)
        platform = GrblPlatform(GrblPlatformSettings(**options))  # type: ignore[arg-type]
        made.append(platform)
        return platform

    yield make
    for platform in made:
        platform.close()


def wait_until(condition: Callable[[], bool], timeout_s: float = 2.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        assert time.monotonic() < deadline, "condition not reached in time"
        time.sleep(0.002)


def move_in_thread(platform: GrblPlatform, angle_rad: float) -> tuple[threading.Thread, list]:
    outcome: list[BaseException | None] = []

    def run() -> None:
        try:
            platform.move_to(angle_rad)
            outcome.append(None)
        except BaseException as exc:  # handed to the test thread
            outcome.append(exc)

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    return thread, outcome


def test_connect_identifies_the_emulated_board(make_emulator, platforms) -> None:
    emulator = make_emulator()
    platform = platforms(emulator.port)
    identity = platform.connect()
    assert identity.kind == "grbl"
    assert identity.firmware == "1.1h.20190825"
    assert identity.address == emulator.port
    assert platform.warnings == []
    assert emulator.received_lines == ["$I", "$$", "$G", "G21 G90 G94", "$G", "$#"]


def test_moves_land_within_step_quantisation(make_emulator, platforms) -> None:
    rig = RecordingRig()
    emulator = make_emulator(rig=rig)
    platform = platforms(emulator.port)
    platform.connect()
    for target_deg in (90.0, 180.3, -45.123, 359.99, 0.0):
        platform.move_to(math.radians(target_deg))
        assert emulator.state == "Idle"
        assert abs(emulator.motor_deg - target_deg) <= STEP_DEG / 2 + 1e-9
        reported = math.degrees(platform.position())
        assert abs(reported - target_deg) <= STEP_DEG / 2 + 1e-3
    assert "G21 G53 G0 X180.300" in emulator.received_lines
    assert emulator.received_lines.count("G4 P0.01") == 5


def test_rig_follows_the_motor(make_emulator, platforms) -> None:
    rig = RecordingRig()
    emulator = make_emulator(rig=rig, **SLOW)
    platform = platforms(emulator.port)
    platform.connect()
    platform.move_to(math.radians(30.0))
    moving = [deg for deg, is_moving in rig.calls if is_moving]
    assert len(moving) > 3 and moving == sorted(moving)  # intermediate angles, in order
    assert 0.0 < moving[len(moving) // 2] < 30.0
    assert rig.calls[-1] == (pytest.approx(emulator.motor_deg), False)
    assert not rig.moving
    expected = rig.mechanics.true_angle_rad(emulator.motor_deg)
    assert rig.true_angle_rad() == pytest.approx(expected)


def test_steps_mismatch_is_reported(make_emulator, platforms) -> None:
    emulator = make_emulator(steps_per_degree=17.778)
    platform = platforms(emulator.port)
    platform.connect()
    assert len(platform.warnings) == 1 and "$100=17.778" in platform.warnings[0]


def test_homing_enabled_board_starts_locked(make_emulator, platforms) -> None:
    emulator = make_emulator(homing_enabled=True)
    assert emulator.state == "Alarm"
    with pytest.raises(PlatformError, match="starts locked"):
        platforms(emulator.port).connect()
    homed = platforms(emulator.port, homing=True)
    homed.connect()
    assert emulator.state == "Idle"
    assert "$H" in emulator.received_lines
    homed.move_to(math.radians(120.0))
    homed.home()
    # limits.c: homing toward + leaves the machine at -$27 (the pull-off, 1 deg here)
    assert emulator.motor_deg == pytest.approx(-1.0, abs=STEP_DEG)
    assert math.degrees(homed.position()) == pytest.approx(-1.0, abs=STEP_DEG)


def test_unlock_on_request(make_emulator, platforms) -> None:
    emulator = make_emulator(homing_enabled=True)
    platform = platforms(emulator.port, unlock_alarm=True)
    platform.connect()
    assert emulator.state == "Idle"
    assert any("$X" in w for w in platform.warnings)


def test_homing_disabled_board_refuses_home(make_emulator, platforms) -> None:
    emulator = make_emulator()
    platform = platforms(emulator.port)
    platform.connect()
    with pytest.raises(PlatformError, match=r"\$22=0"):
        platform.home()


def test_injected_alarm_during_a_move(make_emulator, platforms) -> None:
    emulator = make_emulator(**SLOW)
    platform = platforms(emulator.port)
    platform.connect()
    threading.Thread(
        target=lambda: (wait_until(lambda: emulator.motor_deg > 5.0),
                        emulator.inject(Fault.HARD_LIMIT_ALARM)),
        daemon=True,
    ).start()
    with pytest.raises(GrblAlarm) as info:
        platform.move_to(math.radians(90.0))
    assert info.value.code == 1
    assert emulator.state == "Alarm" and emulator.position_lost
    assert 0.0 < emulator.motor_deg < 90.0
    with pytest.raises(GrblAlarm):
        platform.move_to(0.0)
    platform.stop()  # the reset ends the critical wait; still locked until homed/unlocked
    assert emulator.state == "Alarm"


def test_silence_times_out_within_the_bound(make_emulator, platforms) -> None:
    emulator = make_emulator()
    platform = platforms(emulator.port, response_timeout_s=0.3)
    platform.connect()
    emulator.inject(Fault.SILENCE)
    started = time.monotonic()
    with pytest.raises(DeviceTimeoutError):
        platform.position()
    assert time.monotonic() - started < 2.0
    emulator.clear_faults()
    assert platform.position() == 0.0


def test_garbled_line_is_skipped(make_emulator, platforms) -> None:
    emulator = make_emulator()
    platform = platforms(emulator.port)
    platform.connect()
    platform.move_to(math.radians(45.0))
    emulator.inject(Fault.GARBLE_NEXT_LINE)
    assert math.degrees(platform.position()) == pytest.approx(45.0, abs=STEP_DEG)
    assert platform._protocol is not None and platform._protocol.garbled_count == 1


def test_disconnect_mid_move_is_port_vanished(make_emulator, platforms) -> None:
    rig = RecordingRig()
    emulator = make_emulator(rig=rig, **SLOW)
    platform = platforms(emulator.port)
    platform.connect()
    emulator.inject(DisconnectAfter(degrees=20.0))
    with pytest.raises(PortVanishedError):
        platform.move_to(math.radians(90.0))
    assert not emulator.connected
    assert 20.0 <= emulator.motor_deg < 90.0
    assert not rig.moving
    platform.stop()  # logs, never raises on a dead link
    platform.close()
    platform.close()


def test_port_held_elsewhere_is_busy(make_emulator, platforms) -> None:
    emulator = make_emulator()
    holder = serial.Serial(emulator.port, exclusive=True)
    try:
        with pytest.raises(PortBusyError, match="another station process"):
            platforms(emulator.port).connect()
    finally:
        holder.close()
    assert platforms(emulator.port).connect().kind == "grbl"


def test_missing_port_is_not_found(platforms) -> None:
    with pytest.raises(PortNotFoundError, match="/dev/no-such-grbl"):
        platforms("/dev/no-such-grbl").connect()


def test_stop_during_a_move_leaves_the_board_idle(make_emulator, platforms) -> None:
    emulator = make_emulator(**SLOW)
    platform = platforms(emulator.port)
    platform.connect()
    thread, outcome = move_in_thread(platform, math.radians(180.0))
    wait_until(lambda: emulator.motor_deg > 10.0)
    platform.stop()
    thread.join(timeout=5.0)
    assert isinstance(outcome[0], PlatformError)  # the move was abandoned
    assert emulator.state == "Idle"
    assert not emulator.position_lost  # held before the reset: no ALARM:3
    stopped_at = emulator.motor_deg
    assert 10.0 < stopped_at < 180.0
    time.sleep(0.05)
    assert emulator.motor_deg == stopped_at  # nothing queued any more
    assert math.degrees(platform.position()) == pytest.approx(stopped_at, abs=1e-3)
    platform.move_to(0.0)
    assert emulator.motor_deg == 0.0


def test_reset_during_motion_raises_alarm_3(make_emulator) -> None:
    emulator = make_emulator(**SLOW)
    protocol = GrblProtocol(SerialTransport(emulator.port), **QUICK_PROTOCOL)
    try:
        protocol.handshake(1.0)
        protocol.command("G0 X90", 0.5)
        wait_until(lambda: emulator.state == "Run")
        protocol.realtime(b"\x18")
        protocol.wait_for_banner(1.0)
        assert protocol.alarm_code == 3 and protocol.locked
        assert emulator.state == "Alarm" and emulator.position_lost
    finally:
        protocol.close()


@pytest.mark.parametrize(
    ("line", "code"),
    [("G1 X10", 22), ("G0 A10", 20), ("G5 X1", 20), ("$Q", 3), ("$999=1", 3),
     ("$100=-1", 4), ("X1.2.3Y", 1), ("G4", 28), ("G0 G1 X1", 21), ("$110=abc", 2)],
)
def test_emulator_answers_errors_as_grbl(make_emulator, line: str, code: int) -> None:
    emulator = make_emulator()
    protocol = GrblProtocol(SerialTransport(emulator.port), **QUICK_PROTOCOL)
    try:
        protocol.handshake(1.0)
        with pytest.raises(GrblError) as info:
            protocol.command(line, 0.5)
        assert info.value.code == code
    finally:
        protocol.close()


def test_emulator_line_rules(make_emulator) -> None:
    emulator = make_emulator(**SLOW)
    transport = SerialTransport(emulator.port)
    protocol = GrblProtocol(transport)
    try:
        protocol.handshake(1.0)
        assert protocol.command("", 0.5) == []  # an empty line answers ok
        transport.write(b"G0 X" + b"1" * 90 + b"\n")  # past GRBL's 80-character buffer
        assert transport.read_line(0.5) == b"error:11"
        protocol.command("$100=10", 0.5)
        assert emulator.settings[100] == 10.0
        protocol.command("G91 G0 X20", 0.5)
        with pytest.raises(GrblError) as busy:
            protocol.command("$$", 0.5)  # $ commands need Idle
        assert busy.value.code == 8
        protocol.command("G4 P0", 2.0)
        assert emulator.motor_deg == 20.0
        report = protocol.status(0.5)
        assert report.state == "Idle" and report.mpos == (20.0, 0.0, 0.0)
    finally:
        protocol.close()


def test_feed_hold_and_resume(make_emulator) -> None:
    emulator = make_emulator(**SLOW)
    protocol = GrblProtocol(SerialTransport(emulator.port), **QUICK_PROTOCOL)
    try:
        protocol.handshake(1.0)
        protocol.command("G0 X60", 0.5)
        wait_until(lambda: emulator.motor_deg > 5.0)
        protocol.realtime(b"!")
        held = protocol.wait_for_state({"Hold:0"}, 2.0)
        assert 5.0 < held.mpos[0] < 60.0  # type: ignore[index]
        protocol.realtime(b"~")
        protocol.command("G4 P0.01", 3.0)
        assert emulator.motor_deg == pytest.approx(60.0, abs=STEP_DEG)
    finally:
        protocol.close()


def test_emulator_stop_is_idempotent() -> None:
    emulator = GrblEmulator()
    with emulator as running:
        assert running.port.startswith("/dev/")
    emulator.stop()
    assert not emulator.connected


def test_jog_and_jog_cancel(make_emulator) -> None:
    emulator = make_emulator(**SLOW)
    protocol = GrblProtocol(SerialTransport(emulator.port), **QUICK_PROTOCOL)
    try:
        protocol.handshake(1.0)
        protocol.command("$J=G91 X100 F6000", 0.5)
        wait_until(lambda: emulator.motor_deg > 5.0)
        assert emulator.state == "Jog"
        with pytest.raises(GrblError) as locked:
            protocol.command("G0 X0", 0.5)  # G-code is locked while jogging
        assert locked.value.code == 9
        protocol.realtime(b"\x85")
        protocol.wait_for_state({"Idle"}, 2.0)
        assert 5.0 < emulator.motor_deg < 100.0
        assert not emulator.position_lost
    finally:
        protocol.close()


def test_gcode_is_locked_in_alarm(make_emulator) -> None:
    emulator = make_emulator(homing_enabled=True)
    protocol = GrblProtocol(SerialTransport(emulator.port), **QUICK_PROTOCOL)
    try:
        protocol.handshake(1.0)
        assert protocol.locked
        with pytest.raises(GrblError) as info:
            protocol.command("G0 X10", 0.5)
        assert info.value.code == 9
        assert protocol.command("$X", 0.5) == ["[MSG:Caution: Unlocked]"]
        assert not protocol.locked
        protocol.command("G0 X10", 0.5)
    finally:
        protocol.close()


def test_rotary_axis_on_a_four_axis_board(make_emulator, platforms) -> None:
    emulator = make_emulator(axis="A")
    platform = platforms(emulator.port, axis="A")
    platform.connect()
    assert platform.warnings == []
    platform.move_to(math.radians(72.0))
    assert "G21 G53 G0 A72.000" in emulator.received_lines
    assert math.degrees(platform.position()) == pytest.approx(72.0, abs=STEP_DEG)


def test_trapezoid_profile_is_continuous_and_ends_at_rest() -> None:
    for length in (1.0, 90.0):  # a triangle and a trapezoid at 60 deg/s, 120 deg/s^2
        profile = Profile.plan(length, 0.0, 60.0, 120.0)
        times = np.linspace(0.0, profile.duration, 200)
        samples = np.array([profile.at(t) for t in times])
        assert samples[0].tolist() == [0.0, 0.0]
        assert samples[-1].tolist() == [length, 0.0]
        assert np.all(np.diff(samples[:, 0]) >= -1e-12)
        assert samples[:, 1].max() <= 60.0 + 1e-9
        assert np.abs(np.diff(samples[:, 0])).max() < 1.01 * 60.0 * (times[1] - times[0])


def test_arduino_style_boot_banner_is_awaited() -> None:
    """The board resets when its port opens: the bootloader drops the soft reset, then
    GRBL boots and prints its banner unasked; the handshake waits for it, bounded."""
    with GrblEmulator(boot_delay_s=0.8) as emu:
        platform = GrblPlatform(GrblPlatformSettings(port=emu.port, banner_timeout_s=3.0))
        t0 = time.monotonic()
        identity = platform.connect()
        assert time.monotonic() - t0 >= 0.7
        assert identity.firmware.startswith("1.1")
        platform.close()
    with GrblEmulator(boot_delay_s=5.0) as emu:
        platform = GrblPlatform(GrblPlatformSettings(port=emu.port, banner_timeout_s=0.5))
        t0 = time.monotonic()
        with pytest.raises(DeviceTimeoutError, match="no GRBL banner"):
            platform.connect()
        assert time.monotonic() - t0 < 2.0
