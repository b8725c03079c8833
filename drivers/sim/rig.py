"""The simulated station's mechanics: the hidden truth shared by the emulated GRBL board
and the simulated Kinect.

The platform carries the camera around the tree. Like a real platform it is imperfect:
the true angle differs from the commanded one by a smooth, seeded error (zero at the
home position, where the rig was calibrated, up to `angle_error_max` elsewhere), and the
true rotation axis sits a few millimetres off the nominal station axis. Nothing in
processing may read these values; only tests and benchmarks compare against them.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass

import numpy as np

from geometry.station_pose import rotation_about_vertical_axis


@dataclass(frozen=True)
class RigMechanics:
    """Hidden mechanical errors of one simulated platform."""

    error_half_deg: float  # coefficient of sin(theta / 2)
    error_full_deg: float  # coefficient of sin(theta)
    axis_offset_m: tuple[float, float]

    @classmethod
    def seeded(
        cls, seed: int, angle_error_max_deg: float, axis_offset_max_m: float
    ) -> RigMechanics:
        rng = np.random.default_rng([seed, 0x516])
        # Mostly the half-angle term, so the 180 deg view carries a clear error.
        a = float(rng.uniform(0.5, 0.8) * angle_error_max_deg * rng.choice([-1.0, 1.0]))
        b = float(rng.uniform(-0.2, 0.2) * angle_error_max_deg)
        r = float(axis_offset_max_m * math.sqrt(rng.uniform(0.25, 1.0)))
        phi = float(rng.uniform(0.0, 2.0 * math.pi))
        return cls(a, b, (r * math.cos(phi), r * math.sin(phi)))

    def true_angle_rad(self, motor_deg: float) -> float:
        """The rig's real angle when the motor's step count says `motor_deg`."""
        t = math.radians(motor_deg)
        err = self.error_half_deg * math.sin(t / 2.0) + self.error_full_deg * math.sin(t)
        return t + math.radians(err)


class SimRig:
    """Thread-safe state of the simulated rig: where the platform truly is."""

    def __init__(self, mechanics: RigMechanics, view0_pose: np.ndarray) -> None:
        self.mechanics = mechanics
        self.view0_pose = np.array(view0_pose, dtype=float)
        self._lock = threading.Lock()
        self._motor_deg = 0.0
        self._moving = False

    def set_motor(self, motor_deg: float, moving: bool) -> None:
        """Called by the GRBL emulator as its motion advances."""
        with self._lock:
            self._motor_deg = float(motor_deg)
            self._moving = bool(moving)

    @property
    def moving(self) -> bool:
        with self._lock:
            return self._moving

    def true_angle_rad(self) -> float:
        with self._lock:
            motor = self._motor_deg
        return self.mechanics.true_angle_rad(motor)

    def true_transform(self) -> np.ndarray:
        """4x4 taking a cloud computed with the nominal view-0 pose into the station frame
        (what registration must recover for the current view)."""
        return rotation_about_vertical_axis(self.true_angle_rad(), self.mechanics.axis_offset_m)

    def camera_pose(self) -> np.ndarray:
        """4x4 camera-to-station pose of the camera right now."""
        return self.true_transform() @ self.view0_pose
