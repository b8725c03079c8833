"""Time a simulated scan: platform motion versus everything else, and the session size.

    .venv/bin/python benchmarks/scan_cycle.py [--tree 12] [--frames 10] [--repeat 3]

Motion = time inside Platform.move_to/home plus the configured settle time. Overhead per
view = capture (sensor pacing at 30 Hz + rendering) + checks + writing, from the
manifest's per-view timings; the frames are encoded and written while the burst is
captured (station/burst_store.py), so "write" is what is left after the capture. The
simulator's ray casting of each new pose (which a real Kinect does not cost the laptop)
is timed inside the capture and printed with the overhead without it: an estimate of
the real station's overhead, not a measurement of it. Its
CPU time (every thread) is printed too: on a machine shared with other work the wall
figures say little. Targets (issue 2): overhead <= 1.0 s per view for a
10-frame burst; session < 40 MB; issue 11 tightened the overhead to <= 0.5 s a view.
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any

from drivers.sim.kinect_sim import SHARED_RENDERS
from station.cli.sim_wiring import sim_devices
from station.config import load_config
from station.scan_controller import ScanPlan, run_scan
from station.session_loader import load_session
from station.session_writer import SessionWriter

OVERHEAD_TARGET_S = 1.0
OVERHEAD_TARGET_ISSUE11_S = 0.5
SIZE_TARGET_MB = 40.0


class TimedPlatform:
    """Delegates to a Platform, adding up the time spent in motion calls, and the
    process's CPU time (all threads) between the end of one move and the start of the
    next: a view's capture, checks and writing (settling sleeps)."""

    def __init__(self, inner: Any) -> None:
        self.inner = inner
        self.motion_s = 0.0
        self.view_cpu_s: list[float] = []
        self._cpu_after_move: float | None = None

    def __getattr__(self, name: str) -> Any:
        return getattr(self.inner, name)

    def move_to(self, angle_rad: float) -> None:
        if self._cpu_after_move is not None:
            self.view_cpu_s.append(time.process_time() - self._cpu_after_move)
        t = time.perf_counter()
        try:
            self.inner.move_to(angle_rad)
        finally:
            self.motion_s += time.perf_counter() - t
            self._cpu_after_move = time.process_time()

    def home(self) -> None:
        t = time.perf_counter()
        try:
            self.inner.home()
        finally:
            self.motion_s += time.perf_counter() - t


class TimedCamera:
    """Delegates to a Camera, recording the simulator's ray-casting time of each burst at
    a new pose (`SimulatedKinect.last_render_s`): work a real Kinect does not cost the
    laptop, inside the capture time. The per-frame noise synthesis is not counted: it
    overlaps the 30 Hz frame pacing."""

    def __init__(self, inner: Any) -> None:
        self.inner = inner
        self.render_s: list[float] = []

    def __getattr__(self, name: str) -> Any:
        return getattr(self.inner, name)

    def capture_burst(self, n_frames: int, on_frame: Any = None) -> Any:
        before = getattr(self.inner, "last_render_s", None)
        burst = self.inner.capture_burst(n_frames, on_frame=on_frame)
        after = getattr(self.inner, "last_render_s", None)
        self.render_s.append(sum(after.values()) if after is not None and after is not before
                             else 0.0)
        return burst


def one_scan(tree: int, frames: int, root: Path) -> dict[str, float]:
    # Every run ray-casts its views, as a station's one scan in its own process does: the
    # simulator would otherwise reuse the previous run's renders of the same tree and pose.
    SHARED_RENDERS.clear()
    cfg = load_config(overrides=[f"scan.burst_frames={frames}"])
    t0 = time.perf_counter()
    devices = sim_devices(cfg, tree, None)
    t_build = time.perf_counter() - t0
    platform = TimedPlatform(devices.platform)
    writer = SessionWriter.create(root, tree, cfg.to_dict(), list(cfg.scan.view_angles_deg),
                                  simulated=True,
                                   simulation=devices.manifest_extra)
    devices.on_session(writer)
    t1 = time.perf_counter()
    try:
        camera = TimedCamera(devices.camera)
        outcome = run_scan(platform, camera, writer, ScanPlan.from_config(cfg))
    finally:
        writer.close()
        devices.shutdown()
    total = time.perf_counter() - t1
    if not outcome.ok:
        raise SystemExit(f"scan failed: {outcome.reason}")
    views = load_session(writer.directory).manifest["views"].values()
    per_view = [v["timing_s"]["capture"] + v["timing_s"]["checks"] + v["timing_s"]["write"]
                for v in views]
    size = sum(p.stat().st_size for p in writer.directory.rglob("*") if p.is_file())
    motion = platform.motion_s + cfg.scan.settle_s * len(per_view)
    # views in capture order, as the bursts were taken (one burst a view in a clean scan)
    station_only = [o - r for o, r in zip(per_view, camera.render_s, strict=False)]
    return {
        "scene_build_s": t_build,
        "total_s": total,
        "motion_s": motion,
        "other_s": total - motion,
        "overhead_per_view_s": max(per_view),
        "sim_render_per_view_s": max(camera.render_s, default=0.0),
        "overhead_without_sim_render_s": max(station_only, default=math.nan),
        "capture_s": max(v["timing_s"]["capture"] for v in views),
        "write_s": max(v["timing_s"]["write"] for v in views),
        # CPU time (user + system, every thread) of the worst view's capture, checks and
        # writing: what a loaded machine's wall figures cannot show.
        "overhead_cpu_per_view_s": max(platform.view_cpu_s),
        "size_mb": size / 1e6,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tree", type=int, default=12)
    parser.add_argument("--frames", type=int, default=10)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    runs = []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(args.repeat):
            runs.append(one_scan(args.tree, args.frames, Path(tmp) / str(i)))
    print(f"simulated scan of tree {args.tree}, {args.frames}-frame bursts, "
          f"{args.repeat} runs (median; worst view for per-view figures)")
    for key in runs[0]:
        values = [r[key] for r in runs]
        print(f"  {key:22s} {statistics.median(values):8.3f}   (min {min(values):.3f}, "
              f"max {max(values):.3f})")
    overhead = statistics.median(r["overhead_per_view_s"] for r in runs)
    size = statistics.median(r["size_mb"] for r in runs)
    print(f"target overhead per view <= {OVERHEAD_TARGET_S:.1f} s: "
          f"{'met' if overhead <= OVERHEAD_TARGET_S else 'NOT met'} ({overhead:.3f} s)")
    print(f"target overhead per view <= {OVERHEAD_TARGET_ISSUE11_S:.1f} s (issue 11): "
          f"{'met' if overhead <= OVERHEAD_TARGET_ISSUE11_S else 'NOT met'} ({overhead:.3f} s; "
          f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores)")
    own = statistics.median(r["overhead_without_sim_render_s"] for r in runs)
    print(f"  of which the simulator's ray casting (no cost with a real Kinect): "
          f"{overhead - own:.3f} s a view; without it {own:.3f} s "
          f"({'within' if own <= OVERHEAD_TARGET_ISSUE11_S else 'over'} the 0.5 s; "
          "an estimate of the real station, not a measurement)")
    print(f"target session size < {SIZE_TARGET_MB:.0f} MB: "
          f"{'met' if size < SIZE_TARGET_MB else 'NOT met'} ({size:.1f} MB)")
    if not math.isfinite(overhead):
        raise SystemExit(1)


if __name__ == "__main__":
    main()
