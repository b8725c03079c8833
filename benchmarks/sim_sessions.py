"""Simulated sessions for the quality benchmarks: scans trees on the simulated station
(fast platform, no frame pacing: only the data matters here)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from station.cli.sim_wiring import sim_devices
from station.config import load_config
from station.scan_controller import ScanPlan, run_scan
from station.session_writer import SessionWriter

FAST = ("sim.max_rate_deg_per_min=100000", "sim.accel_deg_per_s2=20000", "scan.settle_s=0",
        "sim.pace_frames=false")


def scan_tree(tree_id: int, root: Path, frames: int = 10, scene_set: str = "standard",
              overrides: tuple[str, ...] = ()) -> Path:
    """A simulated scan of one tree; `overrides` (key=value) change the station, e.g.
    where its camera stands (rig.*)."""
    # One simulated station per tree (sim.seed): the platform's hidden errors vary too.
    cfg = load_config(overrides=[*FAST, f"scan.burst_frames={frames}",
                                 f"sim.seed={2022 + tree_id}", f"sim.scene_set={scene_set}",
                                 *overrides])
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


def session_for(tree_id: int, root: Path, frames: int = 10, scene_set: str = "standard") -> Path:
    """The session of one tree under `root` (the hard set under `root`/hard), reusing a
    complete one from an earlier run."""
    if scene_set != "standard":
        root = root / scene_set
    existing = sorted((root / f"tree-{tree_id:04d}").glob("*/ground_truth.json"))
    complete = [p.parent for p in existing
                if len(json.loads(p.read_text()).get("views", {})) >= 2]
    return complete[-1] if complete else scan_tree(tree_id, root, frames, scene_set)


def sessions_for(tree_ids: list[int], root: Path, frames: int = 10,
                 scene_set: str = "standard") -> dict[int, Path]:
    """One session per tree under `root`, reusing complete ones from an earlier run."""
    return {t: session_for(t, root, frames, scene_set) for t in tree_ids}


SET_SIZES = {"standard": 30, "hard": 50}  # trees in each scene set


def add_session_arguments(parser: argparse.ArgumentParser) -> None:
    """`--sessions DIR [--set standard|hard] [--first K] [--trees N]`, as
    benchmarks/pruning.py was run."""
    parser.add_argument("--sessions", type=Path, required=True)
    parser.add_argument("--set", dest="scene_set", choices=tuple(SET_SIZES), default="hard")
    parser.add_argument("--first", type=int, default=1)
    parser.add_argument("--trees", type=int, default=None)


def sessions_from_args(args: argparse.Namespace, result_file: str) -> list[tuple[int, Path]]:
    """Tree by tree, the newest kept session whose results hold `result_file`."""
    root = args.sessions if args.scene_set == "standard" else args.sessions / args.scene_set
    found = []
    count = args.trees or SET_SIZES[args.scene_set]
    for tree_id in range(args.first, args.first + count):
        results = sorted((root / f"tree-{tree_id:04d}").glob(f"*/results/{result_file}"))
        if results:
            found.append((tree_id, results[-1].parent.parent))
    return found


def processed_sessions(description: str, result_file: str) -> tuple[str, list[tuple[int, Path]]]:
    """For the scripts that read a benchmark run's kept sessions (`add_session_arguments`):
    the scene set and, tree by tree, the newest session whose results hold
    `result_file`."""
    parser = argparse.ArgumentParser(description=description)
    add_session_arguments(parser)
    args = parser.parse_args()
    return args.scene_set, sessions_from_args(args, result_file)
