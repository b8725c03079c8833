"""Time a scan on the simulated station: platform motion versus everything else, per view.

    .venv/bin/python -m benchmarks.scan_cycle [--tree 12] [--frames 10] [--repeat 3]
        [--camera sim|replay|both]

In-process figures (run_scan only: no interpreter start, imports or scene building).
Two cameras behind the same controller, GRBL emulator and session writer:
- replay: the real Kinect V2 driver (drivers/kinect/freenect2_camera.py) over a
  pylibfreenect2 stand-in that streams frames rendered before the scan with the sensor's
  timing (30 Hz on its own clock, the listener's drop rules, colour JPEG decoded on the
  CPU: benchmarks/replay_freenect2.py). What a real station waits for and computes: the
  burst's frame waits included, the simulator's ray casting excluded. The issue-11 target
  is judged on this one.
- sim: the simulated Kinect, which ray-casts each new pose inside the capture (work a
  real Kinect does not cost the laptop); its figures are printed too, with the old
  estimate "overhead without the ray casting".

Overhead of a view = the wall time from the start of its capture to the start of the next
view's capture (for the last view: until the platform is back at 0°), minus the motion
and the settle time in between: capture, checks, the position query and whatever part of
the storing the motion did not hide (the platform turns on while a view is stored,
station/background_motion.py). Its CPU time is the process's (every thread) over the same
window minus the GRBL emulator thread's (a real board is not the laptop's). Targets
(issue 2): overhead <= 1.0 s per view for a 10-frame burst; session < 40 MB; issue 11:
overhead <= 0.5 s a view.
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

from benchmarks.replay_freenect2 import PoseFrames, ReplayModule, ReplaySource, to_sensor_layout
from drivers.kinect.freenect2_camera import Freenect2Camera
from drivers.sim.kinect_sim import SHARED_RENDERS
from drivers.sim.scene_cache import SHARED_SCENES
from station.burst_checks import CheckResult
from station.cli.sim_wiring import sim_devices
from station.config import StationConfig, load_config
from station.scan_controller import FanOut, ScanPlan, run_scan
from station.session_loader import load_session
from station.session_writer import SessionWriter

OVERHEAD_TARGET_S = 1.0
OVERHEAD_TARGET_ISSUE11_S = 0.5
SIZE_TARGET_MB = 40.0
_CLOCK_TICK_S = 1.0 / os.sysconf("SC_CLK_TCK")


def thread_cpu_s(name: str) -> float:
    """CPU time (user + system) of this process's thread `name`, 0 when there is none."""
    for t in threading.enumerate():
        if t.name == name and t.native_id is not None:
            try:
                fields = Path(f"/proc/self/task/{t.native_id}/stat").read_text()
            except OSError:
                return 0.0
            after_name = fields.rsplit(")", 1)[1].split()
            return (int(after_name[11]) + int(after_name[12])) * _CLOCK_TICK_S
    return 0.0


def station_cpu_s() -> float:
    """The process's CPU time without the GRBL emulator's thread and the replay's
    streaming thread (libfreenect2's own streaming is a cost per second, not per view:
    printed on its own)."""
    return time.process_time() - thread_cpu_s("grbl-emulator") - thread_cpu_s(
        "replay-kinect")


class TimedPlatform:
    """Delegates to a Platform, recording each motion call's start and end (whichever
    thread makes it)."""

    def __init__(self, inner: Any) -> None:
        self.inner = inner
        self.moves: list[tuple[float, float]] = []

    def __getattr__(self, name: str) -> Any:
        return getattr(self.inner, name)

    def move_to(self, angle_rad: float) -> None:
        t = time.perf_counter()
        try:
            self.inner.move_to(angle_rad)
        finally:
            self.moves.append((t, time.perf_counter()))

    def home(self) -> None:
        t = time.perf_counter()
        try:
            self.inner.home()
        finally:
            self.moves.append((t, time.perf_counter()))


class TimedCamera:
    """Delegates to a Camera, recording the simulator's ray-casting time of each burst at
    a new pose (`SimulatedKinect.last_render_s`), 0 for other cameras."""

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


class Timeline:
    """A ScanObserver noting when each view's first capture starts (wall and station
    CPU) and when the platform is back at 0°."""

    def __init__(self) -> None:
        self.capture_start: dict[str, tuple[float, float]] = {}
        self.end: tuple[float, float] | None = None

    def step(self, text: str) -> None:
        if text.startswith("view ") and ": capture " in text:
            label = text.split()[1].rstrip(":")
            self.capture_start.setdefault(label, (time.perf_counter(), station_cpu_s()))

    def step_done(self, text: str) -> None:
        if text.startswith("platform back at 0"):
            self.end = (time.perf_counter(), station_cpu_s())

    def warning(self, text: str) -> None: ...
    def checks(self, label: str, attempt: int, results: list[CheckResult]) -> None: ...
    def view_stored(self, label: str, record: dict[str, Any]) -> None: ...


def view_overheads(timeline: Timeline, moves: list[tuple[float, float]], settle_s: float
                   ) -> tuple[list[float], list[float]]:
    """(wall, CPU) overhead of each view, in capture order (see the module's doc)."""
    starts = sorted(timeline.capture_start.values())
    if timeline.end is None:
        raise SystemExit("the scan did not return to 0°: no overhead figures")
    ends = [*starts[1:], timeline.end]
    wall, cpu = [], []
    for i, ((t0, c0), (t1, c1)) in enumerate(zip(starts, ends, strict=True)):
        motion = sum(e - s for s, e in moves if t0 <= s < t1)
        settle = settle_s if i + 1 < len(starts) else 0.0  # no settle after the return
        wall.append(t1 - t0 - motion - settle)
        cpu.append(c1 - c0)
    return wall, cpu


def prerender(cfg: StationConfig, tree: int, frames: int) -> list[PoseFrames]:
    """Each view's frames, rendered by the simulated Kinect where the simulated platform
    puts the camera (the same emulator and mechanics as the timed scans)."""
    quick = load_config(overrides=[f"scan.burst_frames={frames}", "sim.pace_frames=false"],
                        base=cfg.to_dict())
    devices = sim_devices(quick, tree, None)
    assert devices.rig is not None
    platform, camera = devices.platform, devices.camera
    poses = []
    try:
        platform.connect()
        camera.open()
        for angle in quick.scan.view_angles_deg:
            platform.move_to(math.radians(angle))
            poses.append(to_sensor_layout(devices.rig.camera_pose(),
                                          camera.capture_burst(frames)))
    finally:
        camera.close()
        platform.close()
        devices.shutdown()
    return poses


def one_scan(tree: int, frames: int, root: Path, kind: str,
             replay: list[PoseFrames] | None = None) -> dict[str, float] | str:
    """The figures of one scan, or why it failed (a string)."""
    # Every run builds its scene and ray-casts its views, as a station's one scan in its own
    # process does: the simulator would otherwise reuse the previous run's scene of the same
    # tree and its renders from the same pose.
    SHARED_RENDERS.clear()
    SHARED_SCENES.clear()
    cfg = load_config(overrides=[f"scan.burst_frames={frames}"])
    devices = sim_devices(cfg, tree, None)
    source = None
    if kind == "replay":
        assert devices.rig is not None and replay is not None
        source = ReplaySource(devices.rig, devices.camera.settings.params)  # type: ignore[attr-defined]
        for p in replay:
            source.add(p)
        camera: Any = Freenect2Camera(module=ReplayModule(source))
    else:
        camera = devices.camera
    platform = TimedPlatform(devices.platform)
    writer = SessionWriter.create(root, tree, cfg.to_dict(), list(cfg.scan.view_angles_deg),
                                  simulated=True, simulation=devices.manifest_extra)
    devices.on_session(writer)
    timeline = Timeline()
    t1 = time.perf_counter()
    try:
        timed_camera = TimedCamera(camera)
        outcome = run_scan(platform, timed_camera, writer, ScanPlan.from_config(cfg),
                           FanOut(timeline, *devices.observers))
    finally:
        writer.close()
        devices.shutdown()
    total = time.perf_counter() - t1
    if not outcome.ok:  # frame gaps on a loaded machine, for example: counted, not timed
        return f"{kind} scan failed: {outcome.reason}"
    if source is not None and source.unknown_pose_frames:
        raise SystemExit(f"the replay served {source.unknown_pose_frames} frames at a pose "
                         "it has no frames for")
    views = list(load_session(writer.directory).manifest["views"].values())
    wall, cpu = view_overheads(timeline, platform.moves, cfg.scan.settle_s)
    size = sum(p.stat().st_size for p in writer.directory.rglob("*") if p.is_file())
    motion = sum(e - s for s, e in platform.moves) + cfg.scan.settle_s * len(views)
    out = {
        "total_s": total,
        "motion_s": motion,
        "other_s": total - motion,
        "overhead_per_view_s": max(wall),
        "overhead_cpu_per_view_s": max(cpu),
        "capture_s": max(v["timing_s"]["capture"] for v in views),
        "checks_s": max(v["timing_s"]["checks"] for v in views),
        # the storing, now behind the motion: hidden unless it outlasts the move
        "write_behind_motion_s": max(v["timing_s"]["write"] for v in views),
        "size_mb": size / 1e6,
        # bursts taken again (a frame sequence gap on a loaded machine, for example):
        # their time is in the overhead
        "bursts_retaken": sum(v["attempt"] - 1 for v in views),
    }
    if source is not None:
        out["replay_late_frames"] = source.late_frames  # frames the replay could not
        out["replay_stream_cpu_s"] = source.stream_cpu_s  # make on time; its decoding
    if kind == "sim":
        render = timed_camera.render_s
        out["sim_render_per_view_s"] = max(render, default=0.0)
        # the earlier estimate of a real station: the sim's overhead minus its ray casting
        out["overhead_without_sim_render_s"] = max(
            (o - r for o, r in zip(wall, render, strict=False)), default=math.nan)
    return out


def _print_runs(title: str, runs: list[dict[str, float]]) -> None:
    print(title)
    for key in runs[0]:
        values = [r[key] for r in runs]
        print(f"  {key:30s} {statistics.median(values):8.3f}   (min {min(values):.3f}, "
              f"max {max(values):.3f})")


def _judge(label: str, value: float, target: float) -> str:
    return f"{label} <= {target:.1f} s: {'met' if value <= target else 'NOT met'} ({value:.3f} s)"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tree", type=int, default=12)
    parser.add_argument("--frames", type=int, default=10)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--camera", choices=("sim", "replay", "both"), default="both")
    args = parser.parse_args()
    kinds = ("replay", "sim") if args.camera == "both" else (args.camera,)
    results: dict[str, list[dict[str, float]]] = {kind: [] for kind in kinds}
    failures: list[str] = []
    load_before = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as tmp:
        replay = prerender(load_config(), args.tree, args.frames) if "replay" in kinds else None
        for i in range(args.repeat):
            for kind in kinds:  # interleaved: both kinds see the same machine load
                run = one_scan(args.tree, args.frames, Path(tmp) / f"{kind}{i}", kind, replay)
                if isinstance(run, str):
                    failures.append(run)
                else:
                    results[kind].append(run)
    load_after = os.getloadavg()[0]
    for text in failures:
        print(text)
    kinds = tuple(kind for kind in kinds if results[kind])
    if not kinds:
        raise SystemExit("every scan failed")
    print(f"scan of tree {args.tree}, {args.frames}-frame bursts, {args.repeat} runs a camera "
          f"(median; worst view for per-view figures; in-process, run_scan only); load "
          f"average {load_before:.1f} before, {load_after:.1f} after, {os.cpu_count()} cores")
    print(f"{len(failures)} of {args.repeat * len(results)} scans failed (not timed)")
    names = {"replay": "replay camera (real driver, pre-rendered frames at 30 Hz)",
             "sim": "simulated Kinect (ray-casts each new pose)"}
    for kind in kinds:
        _print_runs(f"{names[kind]}:", results[kind])
    judged = "replay" if "replay" in kinds else "sim"
    overhead = statistics.median(r["overhead_per_view_s"] for r in results[judged])
    cpu = statistics.median(r["overhead_cpu_per_view_s"] for r in results[judged])
    size = statistics.median(r["size_mb"] for r in results[judged])
    print(f"{judged}: " + _judge("target overhead per view", overhead, OVERHEAD_TARGET_S))
    print(f"{judged}: " + _judge("target overhead per view (issue 11)", overhead,
                                 OVERHEAD_TARGET_ISSUE11_S) + f"; its CPU {cpu:.3f} s")
    if "sim" in kinds:
        sim = results["sim"]
        own = statistics.median(r["overhead_without_sim_render_s"] for r in sim)
        whole = statistics.median(r["overhead_per_view_s"] for r in sim)
        render = statistics.median(r["sim_render_per_view_s"] for r in sim)
        print(f"  sim: {whole:.3f} s a view, of which ray casting {render:.3f} s; "
              f"without it {own:.3f} s (the earlier estimate: it misses the burst's 30 Hz "
              "frame waits that the ray casting stood for)")
    print(f"target session size < {SIZE_TARGET_MB:.0f} MB: "
          f"{'met' if size < SIZE_TARGET_MB else 'NOT met'} ({size:.1f} MB)")
    if not math.isfinite(overhead):
        raise SystemExit(1)


if __name__ == "__main__":
    main()
