"""Motion for the GRBL emulator: trapezoidal speed profiles along straight segments,
sampled by wall time. Units are the firmware's (degrees, seconds)."""

from __future__ import annotations

import math
from dataclasses import dataclass

Vector = tuple[float, ...]


@dataclass(frozen=True)
class Profile:
    """Speed profile over `length`: from speed `v0`, up to `v_peak`, cruise, down to rest."""

    length: float
    v0: float
    v_peak: float
    accel: float

    @classmethod
    def plan(cls, length: float, v0: float, v_max: float, accel: float) -> Profile:
        # Peak of a triangle that starts at v0 and ends at rest exactly at `length`.
        triangle = math.sqrt(max(0.0, (2.0 * accel * length + v0 * v0) / 2.0))
        return cls(length, v0, max(v0, min(v_max, triangle)), accel)

    @property
    def _t_acc(self) -> float:
        return (self.v_peak - self.v0) / self.accel

    @property
    def _d_acc(self) -> float:
        return (self.v_peak**2 - self.v0**2) / (2.0 * self.accel)

    @property
    def _d_cruise(self) -> float:
        d_dec = self.v_peak**2 / (2.0 * self.accel)
        return max(0.0, self.length - self._d_acc - d_dec)

    @property
    def duration(self) -> float:
        if self.v_peak <= 0.0:
            return 0.0
        return self._t_acc + self._d_cruise / self.v_peak + self.v_peak / self.accel

    def at(self, t: float) -> tuple[float, float]:
        """(distance travelled, speed) at time `t` after the start."""
        if t <= 0.0:
            return 0.0, self.v0
        if t >= self.duration:
            return self.length, 0.0
        a, t_acc = self.accel, self._t_acc
        if t < t_acc:
            return self.v0 * t + 0.5 * a * t * t, self.v0 + a * t
        t_cruise = self._d_cruise / self.v_peak if self.v_peak > 0 else 0.0
        if t < t_acc + t_cruise:
            return self._d_acc + self.v_peak * (t - t_acc), self.v_peak
        tau = t - t_acc - t_cruise
        s = self._d_acc + self._d_cruise + self.v_peak * tau - 0.5 * a * tau * tau
        return min(s, self.length), max(0.0, self.v_peak - a * tau)


@dataclass(frozen=True)
class Segment:
    """A straight move from `start` to `end`, begun at wall time `t0`."""

    start: Vector
    end: Vector
    profile: Profile
    t0: float

    @classmethod
    def begin(
        cls, start: Vector, end: Vector, now: float, v_max: float, accel: float, v0: float = 0.0
    ) -> Segment:
        length = math.dist(start, end)
        return cls(start, end, Profile.plan(length, v0, v_max, accel), now)

    def sample(self, now: float) -> tuple[Vector, float, bool]:
        """(position, speed, finished) at wall time `now`."""
        s, v = self.profile.at(now - self.t0)
        done = now - self.t0 >= self.profile.duration
        if done or self.profile.length == 0.0:
            return self.end, 0.0, True
        f = s / self.profile.length
        return tuple(a + f * (b - a) for a, b in zip(self.start, self.end, strict=True)), v, done

    def decelerate(self, now: float) -> Segment:
        """The segment that brings this motion to rest as soon as the acceleration allows
        (a feed hold or a jog cancel), along the same line."""
        pos, v, _ = self.sample(now)
        length = self.profile.length
        if length == 0.0 or v == 0.0:
            return Segment(pos, pos, Profile(0.0, 0.0, 0.0, self.profile.accel), now)
        stop = min(v * v / (2.0 * self.profile.accel), math.dist(pos, self.end))
        f = stop / length
        end = tuple(p + f * (b - a) for p, a, b in zip(pos, self.start, self.end, strict=True))
        return Segment(pos, end, Profile(stop, v, v, self.profile.accel), now)
