"""Simulated sessions for the quality benchmarks: scans trees on the simulated station
(fast platform, no frame pacing: only the data matters here)."""

from __future__ import annotations

from pathlib import Path

from station.cli.sim_wiring import sim_devices
from station.config import load_config
from station.scan_controller import ScanPlan, run_scan
from station.session_writer import SessionWriter

FAST = ("sim.max_rate_deg_per_min=100000", "sim.accel_deg_per_s2=20000", "scan.settle_s=0",
        "sim.pace_frames=false")


def scan_tree(tree_id: int, root: Path, frames: int = 10) -> Path:
    # One simulated station per tree (sim.seed): the platform's hidden errors vary too.
    cfg = load_config(overrides=[*FAST, f"scan.burst_frames={frames}",
                                 f"sim.seed={2022 + tree_id}"])
    devices = sim_devices(cfg, tree_id, None)
    writer = SessionWriter.create(root, tree_id, cfg.to_dict(), list(cfg.scan.view_angles_deg),
                                  simulated=True,
                                   simulation=devices.manifest_extra)
    devices.on_session(writer)
    try:
        outcome = run_scan(devices.platform, devices.camera, writer, ScanPlan.from_config(cfg),
                           devices.observers[0])
    finally:
        writer.close()
        devices.shutdown()
    if not outcome.ok:
        raise RuntimeError(f"simulated scan of tree {tree_id} failed: {outcome.reason}")
    return writer.directory


def sessions_for(tree_ids: list[int], root: Path, frames: int = 10) -> dict[int, Path]:
    """One session per tree under `root`, reusing complete ones from an earlier run."""
    out: dict[int, Path] = {}
    for tree_id in tree_ids:
        existing = sorted((root / f"tree-{tree_id:04d}").glob("*/ground_truth.json"))
        out[tree_id] = existing[-1].parent if existing else scan_tree(tree_id, root, frames)
    return out
