"""On a real GRBL platform, opt-in: pytest --platform /dev/ttyACM0 (or usb:VID:PID).

The platform turns by a few degrees and back: keep hands and cables clear.
"""

import math

import pytest

from drivers.grbl.platform import GrblPlatform, GrblPlatformSettings

pytestmark = pytest.mark.platform


@pytest.fixture
def platform(request: pytest.FixtureRequest) -> GrblPlatform:
    port = request.config.getoption("--platform")
    p = GrblPlatform(GrblPlatformSettings(port=port))
    yield p
    p.close()


def test_identify_move_and_return(platform: GrblPlatform) -> None:
    identity = platform.connect()
    assert identity.firmware.startswith("1.1")
    start = platform.position()
    platform.move_to(start + math.radians(5.0))
    assert abs(math.degrees(platform.position() - start) - 5.0) < 0.2
    platform.move_to(start)
    assert abs(math.degrees(platform.position() - start)) < 0.2


def test_stop_leaves_the_board_responsive(platform: GrblPlatform) -> None:
    platform.connect()
    platform.stop()
    platform.connect()  # a fresh handshake after the reset
    assert math.isfinite(platform.position())
