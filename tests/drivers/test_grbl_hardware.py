"""On a real GRBL platform, opt-in: pytest --platform=/dev/ttyACM0 (or usb:VID:PID).

The platform turns by a few degrees and back: keep hands and cables clear. The scenarios
(tests/drivers/grbl_scenarios.py) are the ones test_grbl_board_behaviour.py runs on the
emulator; each restores the EEPROM values it changes ($N0, the G54 offset).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator

import pytest

from drivers.errors import PlatformError
from drivers.grbl.platform import GrblPlatform, GrblPlatformSettings
from tests.drivers import grbl_scenarios as scenarios

pytestmark = pytest.mark.platform
STEP_TOLERANCE_DEG = 0.2


@pytest.fixture
def port(request: pytest.FixtureRequest) -> str:
    return str(request.config.getoption("--platform"))


@pytest.fixture
def make(request: pytest.FixtureRequest) -> Iterator[Callable[..., GrblPlatform]]:
    made: list[GrblPlatform] = []
    origin = float(request.config.getoption("--platform-origin"))

    def build(port: str, **overrides: object) -> GrblPlatform:
        options: dict[str, object] = {"port": port, "unlock_alarm": True,
                                      "origin_deg": origin}
        options.update(overrides)
        platform = GrblPlatform(GrblPlatformSettings(**options))  # type: ignore[arg-type]
        made.append(platform)
        return platform

    yield build
    for platform in made:
        platform.close()


@pytest.fixture
def platform(port: str, make: Callable[..., GrblPlatform]) -> GrblPlatform:
    return make(port)


def test_identify_move_and_return(platform: GrblPlatform) -> None:
    identity = platform.connect()
    assert identity.firmware.startswith("1.1")
    start = platform.position()
    step = -5.0 if math.degrees(start) > 90.0 else 5.0  # inward, inside any soft limits
    platform.move_to(start + math.radians(step))
    assert abs(math.degrees(platform.position() - start) - step) < STEP_TOLERANCE_DEG
    platform.move_to(start)
    assert abs(math.degrees(platform.position() - start)) < STEP_TOLERANCE_DEG


def test_stop_leaves_the_board_responsive(platform: GrblPlatform) -> None:
    platform.connect()
    platform.stop()
    platform.connect()  # a fresh handshake after the reset
    assert math.isfinite(platform.position())


def test_a_stored_work_offset_does_not_shift_the_platform(port: str, make) -> None:
    position, notes = scenarios.with_stored_work_offset(port, make, 30.0, 5.0)
    assert abs(position - 5.0) < STEP_TOLERANCE_DEG
    assert any("G54 X30.000" in n for n in notes)


def test_an_inch_startup_block_is_overridden(port: str, make) -> None:
    position, notes = scenarios.with_inch_startup_block(port, make, 2.0)
    assert abs(position - 2.0) < STEP_TOLERANCE_DEG
    assert any("'G20'" in n for n in notes)


def test_stop_after_a_soft_limit_alarm(port: str, make) -> None:
    platform = make(port)
    platform.connect()
    if platform.board_settings.get(20) != 1.0:
        pytest.skip("soft limits are off on this board ($20=0)")
    duration = scenarios.stop_after_soft_limit_alarm(platform, 10.0)  # machine +10: past 0
    assert duration < 2.0, f"stop() took {duration:.2f} s after ALARM:2"


def test_reopening_an_arduino_locks_it_again_when_homing_is_on(port: str, make) -> None:
    platform = make(port)
    platform.connect()
    if platform.board_settings.get(22) != 1.0:
        pytest.skip("homing is off on this board ($22=0): it never starts locked")
    platform.close()
    try:
        make(port, unlock_alarm=False).connect()
    except PlatformError as exc:  # the port opening reset the board: locked again
        assert "starts locked" in str(exc)
    else:
        pytest.skip("the board did not reset when its port opened (no DTR auto-reset)")
