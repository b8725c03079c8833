"""The small interfaces the station controller depends on.

The controller is typed against these Protocols, never against a concrete driver, so a
real Kinect V2, a simulated one, a GRBL platform on a USB port or the GRBL emulator on a
pseudo-terminal are interchangeable.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

from drivers.kinect.frames import Burst, Frame
from geometry.kinect_params import CameraParams

FrameSink = Callable[[int, Frame], None]


@dataclass(frozen=True)
class DeviceIdentity:
    """Who a device says it is; stored in every session manifest."""

    kind: str  # "kinect-v2", "grbl", ...
    model: str
    serial: str
    firmware: str
    address: str = ""  # port, URL or USB location the device was reached at
    simulated: bool = False
    extra: dict[str, str] = field(default_factory=dict)


@runtime_checkable
class Camera(Protocol):
    """A synchronized colour + depth + IR camera (Kinect V2 shaped)."""

    def open(self) -> DeviceIdentity:
        """Open the device and start streaming; return its identity."""
        ...

    def camera_params(self) -> CameraParams:
        """The IR and colour parameter sets (valid only after `open`)."""
        ...

    def capture_burst(self, n_frames: int, on_frame: FrameSink | None = None) -> Burst:
        """Capture `n_frames` consecutive synchronized frames, normalised. `on_frame(k,
        frame)` is called with each frame once it is normalised, as early as the driver
        can (the station starts encoding and writing it then: the simulator hands each
        frame over while it paces the next, the libfreenect2 driver after its streaming
        loop, which must keep up with 30 Hz)."""
        ...

    def close(self) -> None:
        """Stop streaming and release the device; safe to call twice."""
        ...


@runtime_checkable
class Platform(Protocol):
    """A rotating platform that turns the camera rig about the station's vertical axis.

    Angles are radians; a driver converts to its firmware's units at its boundary.
    """

    def connect(self) -> DeviceIdentity:
        """Open the link, handshake and identify the firmware."""
        ...

    def home(self) -> None:
        """Run the homing cycle (only when homing is enabled in configuration)."""
        ...

    def move_to(self, angle_rad: float) -> None:
        """Move to an absolute angle; return only when the motion is complete."""
        ...

    def position(self) -> float:
        """The angle the firmware reports, radians."""
        ...

    def stop(self) -> None:
        """Stop at once (feed hold, then reset if needed); safe to call at any time."""
        ...

    def close(self) -> None:
        """Close the link; safe to call twice."""
        ...

    @property
    def warnings(self) -> list[str]:
        """Non-fatal findings (for example a steps-per-degree mismatch)."""
        ...
