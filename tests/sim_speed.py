"""The simulated station at test speed: a platform that turns 180 degrees in under 0.1 s,
a GRBL link polled every 50 ms, no settle wait and no frame pacing. What the tests check
(what is stored, in which state, with which message) does not depend on how long a move
takes; the tests that do depend on it (a Ctrl-C during a move) set their own slow
platform."""

from __future__ import annotations

from collections.abc import Iterable

# The GRBL link's own waits at test speed too: the emulator answers at once, so polling
# status every 50 ms instead of 200 ms and a 50 ms quiet link after the banner instead of
# 150 ms change no outcome, only about 0.35 s of every connect and move (a real board
# keeps the defaults: docs/platform-grbl.md).
QUICK_LINK = {"status_poll_s": 0.05, "banner_settle_s": 0.05}  # GrblPlatformSettings
QUICK_PROTOCOL = {"status_poll_s": 0.05, "settle_s": 0.05}  # the same, GrblProtocol's names
QUICK_PLATFORM = ("sim.max_rate_deg_per_min=360000", "sim.accel_deg_per_s2=100000",
                  *(f"platform.{k}={v}" for k, v in QUICK_LINK.items()))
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
