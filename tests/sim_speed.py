"""The simulated station at test speed: a platform that turns 180 degrees in under 0.1 s,
no settle wait and no frame pacing. What the tests check (what is stored, in which state,
with which message) does not depend on how long a move takes; the tests that do depend
on it (a Ctrl-C during a move) set their own slow platform."""

from __future__ import annotations

from collections.abc import Iterable

QUICK_PLATFORM = ("sim.max_rate_deg_per_min=360000", "sim.accel_deg_per_s2=100000")
QUICK_SCAN = (*QUICK_PLATFORM, "scan.settle_s=0", "sim.pace_frames=false")


def quick_scan_keys(burst_frames: int) -> list[str]:
    """The `--set` values of a quick simulated scan of `burst_frames` frames a view."""
    return [*QUICK_SCAN, f"scan.burst_frames={burst_frames}"]


def quick_scan_options(burst_frames: int) -> list[str]:
    """The same as command-line options: `--set KEY=VALUE` pairs."""
    return set_options(quick_scan_keys(burst_frames))


def set_options(keys: Iterable[str]) -> list[str]:
    """`KEY=VALUE` settings as command-line options: `--set KEY=VALUE` pairs."""
    return [arg for key in keys for arg in ("--set", key)]
