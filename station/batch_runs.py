"""One unit of batch reprocessing: a session under one configuration variant.

`run_task` is what a Dask worker (or the client itself with --jobs 1) executes: it never
raises for an expected failure, it returns a plain dict saying what happened. A result
is current, and skipped, when the run key stored beside it matches: a hash of the
resolved configuration, the software version, the session manifest and the camera's
calibration files. Variants of a parameter sweep write to results-<key>=<value>/.
"""

from __future__ import annotations

import hashlib
import json
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from fileio.atomic_io import write_json_atomic
from station import __version__

RUN_KEY_NAME = "run_key.json"
DEFAULT_RESULTS = "results"


@dataclass(frozen=True)
class Variant:
    """A named set of overrides added to the batch's own (the default: none)."""

    name: str = DEFAULT_RESULTS
    overrides: tuple[str, ...] = ()
    values: dict[str, str] = field(default_factory=dict)  # swept key -> value text


@dataclass(frozen=True)
class TaskSpec:
    session: str
    variant: Variant
    config_file: str | None
    overrides: tuple[str, ...]
    force: bool = False

    @property
    def out_dir(self) -> Path:
        return Path(self.session) / self.variant.name


def sweep_variants(sweeps: list[str]) -> list[Variant]:
    """`key=v1,v2,...` (repeatable: every combination) -> one Variant per combination."""
    from itertools import product

    from station.errors import ConfigError

    axes: list[list[tuple[str, str]]] = []
    for text in sweeps:
        key, sep, values = text.partition("=")
        key = key.strip()
        options = [v.strip() for v in values.split(",") if v.strip()]
        if not sep or not key or not options:
            raise ConfigError(f"--sweep {text!r}: give key=value1,value2,... "
                              "(e.g. skeleton.search_radius=0.06,0.082,0.1)")
        if "/" in "".join(options) or "/" in key:
            raise ConfigError(f"--sweep {text!r}: values name directories, no '/'")
        axes.append([(key, v) for v in options])
    variants = []
    for combo in product(*axes):
        name = "results-" + "+".join(f"{k}={v}" for k, v in combo)
        variants.append(Variant(name, tuple(f"{k}={v}" for k, v in combo), dict(combo)))
    return variants


def one_thread_per_worker(overrides: Sequence[str]) -> tuple[str, ...]:
    """The overrides of a task on a LocalCluster's workers (one per core): its stages on
    one thread (`processing.threads=1`) unless the overrides set the key themselves; a
    second thread per worker would only contend for the cores the other workers use."""
    if any(o.strip().startswith("processing.threads") for o in overrides):
        return tuple(overrides)
    return (*overrides, "processing.threads=1")


def _sha256_file(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def run_key(spec: TaskSpec) -> str:
    """Hash of everything a result depends on (raises StationError for a bad session or
    configuration: the task then reports it)."""
    from station.config import capture_part, load_config
    from station.errors import SessionError
    from station.session_manifest import MANIFEST_NAME, camera_serial

    manifest_path = Path(spec.session) / MANIFEST_NAME
    try:
        manifest_bytes = manifest_path.read_bytes()
        manifest = json.loads(manifest_bytes)
    except (OSError, ValueError) as exc:
        raise SessionError(f"session {spec.session}: cannot read {MANIFEST_NAME}: {exc}") from None
    cfg = load_config(Path(spec.config_file) if spec.config_file else None,
                      [*spec.overrides, *spec.variant.overrides],
                      base=capture_part(manifest.get("config") or {}))
    serial = camera_serial(manifest)
    calibration: dict[str, str] = {}
    cal_dir = cfg.calibration.root_path() / str(serial)
    if cfg.calibration.use and serial and cal_dir.is_dir():
        calibration = {p.name: _sha256_file(p) for p in sorted(cal_dir.rglob("*")) if p.is_file()}
    config = cfg.to_dict()
    # How many threads ran the stages does not change a result (tested): --jobs 1 and
    # --jobs N (one thread per worker) find each other's results current.
    config["processing"].pop("threads", None)
    payload = {"config": config, "software": __version__,
               "manifest": hashlib.sha256(manifest_bytes).hexdigest(),
               "calibration": calibration}
    return hashlib.sha256(json.dumps(payload, sort_keys=True).encode()).hexdigest()


def _current(out: Path, key: str) -> dict[str, Any] | None:
    """The saved outcome when out/ holds a complete result for this key."""
    try:
        stored = json.loads((out / RUN_KEY_NAME).read_text())
        result = json.loads((out / "result.json").read_text())
    except (OSError, ValueError):
        return None
    return result.get("outcome") if stored.get("run_key") == key else None


def run_task(spec: TaskSpec) -> dict[str, Any]:
    """Process one session for one variant; a dict for the summary table, never raises
    for an expected failure (a bad session, a bad value, no tree)."""
    from calibration.errors import CalibrationError
    from drivers.errors import DeviceError
    from station.errors import StationError, StorageError
    from station.processing import NoTreeError, process_session

    row: dict[str, Any] = {"session": spec.session, "variant": spec.variant.name,
                           "values": spec.variant.values, "out": "", "primaries": None,
                           "pruning_points": None, "seconds": 0.0}
    t = time.perf_counter()
    try:
        key = run_key(spec)
        previous = None if spec.force else _current(spec.out_dir, key)
        if previous is not None:
            return {**row, "level": previous["verdict_level"], "verdict": previous["verdict"],
                    "primaries": previous.get("primaries"),
                    "pruning_points": previous.get("pruning_points"),
                    "out": str(spec.out_dir), "skipped": True}
        outcome = process_session(Path(spec.session), spec.out_dir,
                                  Path(spec.config_file) if spec.config_file else None,
                                  [*spec.overrides, *spec.variant.overrides])
        write_json_atomic(spec.out_dir / RUN_KEY_NAME,
                          {"run_key": key, "software_version": __version__})
    except (StationError, CalibrationError, StorageError, DeviceError) as exc:
        # No tree in the session (processing.NoTreeError) is a FAIL verdict, not an error.
        level = "fail" if isinstance(exc, NoTreeError) else "error"
        return {**row, "level": level, "verdict": str(exc), "skipped": False,
                "seconds": time.perf_counter() - t}
    return {**row, "level": outcome.verdict_level, "verdict": outcome.verdict,
            "primaries": outcome.primaries, "pruning_points": outcome.pruning_points,
            "out": str(outcome.out_dir), "skipped": False, "seconds": time.perf_counter() - t}
