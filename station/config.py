"""The station's typed configuration: one dataclass per concern, defaults in code.

Override with one TOML file (`--config station.toml`) and repeatable `--set key=value`.
The resolved configuration is saved in every session manifest and every result.
"""

from __future__ import annotations

import copy
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from calibration.platform_fit_config import PlatformFitConfig
from config_field import opt
from pipeline.burst_fusion_config import FusionConfig
from pipeline.cleaning_config import CleaningConfig
from pipeline.cylinder_mesh_config import MeshConfig
from pipeline.pipe_model_config import ModelConfig
from pipeline.registration_config import RegistrationConfig
from pipeline.skeleton_analysis_config import AnalysisConfig
from pipeline.skeleton_config import SkeletonConfig
from pipeline.tree_likeness_config import TreeLikenessConfig
from station import config_schema
from station.errors import ConfigError


@dataclass(frozen=True)
class StorageConfig:
    sessions_root: str = opt("sessions", "directory that holds tree-NNNN/<UTC time>/ sessions")


@dataclass(frozen=True)
class ScanConfig:
    view_angles_deg: tuple[float, ...] = opt(
        (0.0, 180.0), "platform angles of the views, degrees", min_length=1, min=0.0, max=359.999
    )
    burst_frames: int = opt(10, "frames captured per view", min=1, max=300)
    settle_s: float = opt(0.3, "wait after a move before capturing, seconds", min=0.0, max=30.0)
    capture_retries: int = opt(1, "extra bursts tried when a burst fails its checks", min=0, max=5)
    min_valid_depth_fraction: float = opt(
        0.15, "a frame needs at least this fraction of pixels with depth", min=0.0, max=1.0
    )
    min_color_std: float = opt(
        2.0, "a colour frame whose grey-level std is below this is blank", min=0.0
    )
    return_to_zero: bool = opt(True, "turn the platform back to 0 deg after the last view")


@dataclass(frozen=True)
class PlatformConfig:
    port: str = opt("/dev/ttyACM0", "serial device path or pyserial URL of the GRBL board")
    baudrate: int = opt(115200, "serial speed (GRBL 1.1: 115200)", min=1200)
    axis: str = opt("X", "GRBL axis letter the rotary stepper is wired to",
                    choices=["X", "Y", "Z", "A", "B", "C"])
    steps_per_degree: float = opt(
        8.889, "steps per degree; checked against the firmware's $10x on connect", min=0.001
    )
    homing: bool = opt(False, "run $H on connect (needs $22=1 on the board)")
    unlock_alarm: bool = opt(False, "send $X when the board starts locked (operator's choice)")
    response_timeout_s: float = opt(2.0, "longest wait for ok/error to a command", min=0.05)
    banner_timeout_s: float = opt(5.0, "longest wait for the banner after reset/open", min=0.1)
    motion_timeout_s: float = opt(120.0, "longest wait for one move to complete", min=1.0)
    homing_timeout_s: float = opt(120.0, "longest wait for the homing cycle", min=1.0)
    status_poll_s: float = opt(0.2, "interval of the status polls (`?`) while waiting for a "
                               "report or a state", min=0.005, max=5.0)
    banner_settle_s: float = opt(0.15, "after the banner, how long the link must stay quiet "
                                 "(the lines that follow it, a lock message)", min=0.005,
                                 max=5.0)
    origin_deg: float = opt(
        0.0, "machine position (degrees) of platform angle 0; moves use machine coordinates "
        "(G53), and with soft limits ($20=1) GRBL allows only [-$130, 0] (docs/hardware.md)",
        min=-100000.0, max=100000.0,
    )


@dataclass(frozen=True)
class CameraConfig:
    serial: str = opt("", "Kinect serial to open; empty takes the first one found")
    frame_timeout_s: float = opt(2.0, "longest wait for one frame", min=0.05)
    pipeline: str = opt(
        "auto", "libfreenect2 depth pipeline; auto: fastest available (LIBFREENECT2_PIPELINE "
        "honoured)", choices=["auto", "cuda", "cl", "gl", "cpu"]
    )


@dataclass(frozen=True)
class RigConfig:
    """The view-0 camera pose in the station frame (calibration, or this config)."""

    camera_position_m: tuple[float, ...] = opt(
        (0.0, -2.0, 0.9), "view-0 camera centre (x, y, z) in the station frame, metres", length=3
    )
    camera_pitch_deg: float = opt(
        0.0, "view-0 camera tilt, positive looks up, degrees", min=-60.0, max=60.0
    )


# Calibrations belong to a camera, not to a working directory: the default is the user's
# data directory (XDG base directories), wherever the station is started from.
DEFAULT_CALIBRATION_ROOT = "$XDG_DATA_HOME/jujube-station/calibrations"


@dataclass(frozen=True)
class CalibrationConfig:
    root: str = opt(
        DEFAULT_CALIBRATION_ROOT, "directory of the calibration files, one folder per serial; "
        "absolute, ~/... or $XDG_DATA_HOME/... (unset: ~/.local/share)"
    )
    use: bool = opt(True, "use the stored calibration of the session's camera when present")

    def root_path(self) -> Path:
        """`root` as an absolute path; a relative one is refused (it would follow the cwd)."""
        data_home = os.environ.get("XDG_DATA_HOME") or str(Path.home() / ".local" / "share")
        text = self.root.replace("${XDG_DATA_HOME}", data_home).replace("$XDG_DATA_HOME",
                                                                          data_home)
        path = Path(text).expanduser()
        if not path.is_absolute():
            raise ConfigError(
                f"calibration.root {self.root!r} is relative; give an absolute path, ~/... or "
                "$XDG_DATA_HOME/... (a relative one would depend on the working directory)"
            )
        return path


@dataclass(frozen=True)
class TargetsConfig:
    ball_radius: float = opt(0.08, "radius of the registration target balls, metres", min=0.005)


@dataclass(frozen=True)
class SimConfig:
    """The simulated station (`--sim`). Hidden errors derive from the seed."""

    seed: int = opt(2022, "base seed of the simulator (mixed with the tree id)", min=0)
    scene_set: str = opt(
        "standard", "procedural orchard: 'standard' (the original trees) or 'hard' (young, "
        "old, central-leader trees, varied ball placement, occlusion, leaves, clutter)",
        choices=["standard", "hard"],
    )
    max_rate_deg_per_min: float = opt(
        3600.0, "simulated platform top speed ($110), degrees/min", min=1.0
    )
    accel_deg_per_s2: float = opt(120.0, "simulated platform acceleration ($120)", min=0.1)
    angle_error_max_deg: float = opt(
        0.5, "largest error between commanded and true platform angle", min=0.0, max=5.0
    )
    axis_offset_max_m: float = opt(
        0.005, "largest offset of the true rotation axis from its nominal place", min=0.0
    )
    frame_rate_hz: float = opt(30.0, "simulated sensor frame rate", min=1.0, max=120.0)
    pace_frames: bool = opt(True, "deliver frames no faster than the frame rate")
    depth_noise_mm: tuple[float, ...] = opt(
        (1.0, 2.0), "ToF noise sigma at 0.5 m and at 4.5 m, millimetres", length=2, min=0.0
    )


@dataclass(frozen=True)
class ProcessingConfig:
    seed: int = opt(0, "seed of the randomised steps (RANSAC, subsets): results repeat", min=0)
    max_points: int = opt(
        300_000, "clouds larger than this are voxel-thinned before the skeleton", min=1000
    )
    thin_voxel: float = opt(
        0.004, "voxel edge (m) the tree cloud is thinned to first (centroid and mean colour "
        "per voxel), so cost stops growing with density; 0 keeps every point "
        "(benchmarks/density.py measured the default)", min=0.0, max=0.05
    )
    thin_spacing: float = opt(
        0.0, "after the voxel grid, voxel centroids closer than this (m) to one kept "
        "before them (fuller voxels first) are dropped, so a dense scan keeps about the "
        "Kinect's own spacing instead of the grid's near-duplicates across voxel faces "
        "(4 mm: a 1 M-point tree keeps 21 k points instead of 58 k, about half the time, "
        "but thin tips are measured thicker and more verdicts are CHECK); 0 keeps every "
        "centroid (docs/performance.md measured both)",
        min=0.0, max=0.05
    )
    max_read_points: int = opt(
        2_000_000, "a --cloud file with more points is thinned while it is read (every k-th "
        "point kept), bounding time and memory", min=1000, max=100_000_000
    )
    threads: int = opt(
        2, "threads for a session's per-view stages (burst fusion, cloud, cleaning of its "
        "views at once), for reading its frames and for the k-NN queries of the "
        "registration, of a --cloud's cleaning and of the tree's local dimension; the "
        "results are the same with any "
        "number; `--jobs N` > 1 runs its N single-thread workers with 1 unless this key is "
        "given with --set",
        min=1, max=64
    )
    min_primaries_ok: int = opt(2, "fewer primaries than this makes the verdict 'check'", min=0)
    max_ball_residual_ok: float = opt(
        0.005, "ball residual (m) above which the verdict is 'check'", min=0.0
    )
    max_registration_error_ok: float = opt(
        0.003, "estimated registration error (m, one sigma: at the view's RMS distance "
        "from the axis for two balls + axis, RMS over the view's points for three or more "
        "balls) above which the verdict is 'check' (hard set: two balls estimated 0.4-2.4 "
        "mm where the true error was 0.2-0.7 mm)", min=0.0
    )
    max_unreached_ok: float = opt(
        0.20, "fraction of the tree's points (the cloud less the clusters apart from it, "
        "beyond any bridged gap) no skeleton node reached above which the verdict is "
        "'check' (8 simulated trees: 0.02-0.14)", min=0.0, max=1.0
    )
    max_unreached_tree: float = opt(
        0.80, "fraction unreached above which no tree grew from the cloud's base: 'fail'",
        min=0.0, max=1.0
    )
    max_cleaning_share_ok: float = opt(
        0.50, "one cleaning step removing more than this fraction of a given cloud makes "
        "the verdict 'check'", min=0.0, max=1.0
    )


@dataclass(frozen=True)
class StationConfig:
    storage: StorageConfig = field(default_factory=StorageConfig)
    scan: ScanConfig = field(default_factory=ScanConfig)
    platform: PlatformConfig = field(default_factory=PlatformConfig)
    camera: CameraConfig = field(default_factory=CameraConfig)
    rig: RigConfig = field(default_factory=RigConfig)
    targets: TargetsConfig = field(default_factory=TargetsConfig)
    calibration: CalibrationConfig = field(default_factory=CalibrationConfig)
    platform_fit: PlatformFitConfig = field(default_factory=PlatformFitConfig)
    sim: SimConfig = field(default_factory=SimConfig)
    processing: ProcessingConfig = field(default_factory=ProcessingConfig)
    fusion: FusionConfig = field(default_factory=FusionConfig)
    cleaning: CleaningConfig = field(default_factory=CleaningConfig)
    registration: RegistrationConfig = field(default_factory=RegistrationConfig)
    skeleton: SkeletonConfig = field(default_factory=SkeletonConfig)
    analysis: AnalysisConfig = field(default_factory=AnalysisConfig)
    likeness: TreeLikenessConfig = field(default_factory=TreeLikenessConfig)
    model: ModelConfig = field(default_factory=ModelConfig)
    mesh: MeshConfig = field(default_factory=MeshConfig)

    def to_dict(self) -> dict[str, Any]:
        return config_schema.to_dict(self)


# What describes the station at capture time: a session's saved values of these are the
# base when it is reprocessed; every other section (the processing stages) takes today's
# defaults, the TOML file and the overrides, so a reprocessing uses current methods.
CAPTURE_SECTIONS = ("storage", "scan", "platform", "camera", "rig", "targets", "sim")


# Of those, what the capture did and the session's data already embody: reprocessing
# cannot change them (a --set scan.burst_frames=5 would be recorded in result.json for a
# capture made with 10). The rig and the targets may be corrected on reprocessing.
SESSION_FIXED_SECTIONS = ("scan", "platform", "camera", "sim")


def fixed_section_of(override: str) -> str | None:
    """The session-fixed section an override `section.key=value` sets, if any."""
    section = override.partition("=")[0].strip().split(".")[0]
    return section if section in SESSION_FIXED_SECTIONS else None


def keep_session_capture(cfg: StationConfig, saved: dict[str, Any]) -> StationConfig:
    """`cfg` with the session-fixed sections as the session recorded them."""
    fixed = {k: saved[k] for k in SESSION_FIXED_SECTIONS if isinstance(saved.get(k), dict)}
    if not fixed:
        return cfg
    data = cfg.to_dict()
    data.update(fixed)
    return config_from_dict(data)


def capture_part(saved: dict[str, Any]) -> dict[str, Any]:
    """The capture sections of a saved resolved configuration."""
    return {k: v for k, v in saved.items() if k in CAPTURE_SECTIONS}


def config_from_dict(data: dict[str, Any]) -> StationConfig:
    return config_schema.build(StationConfig, data)


def load_config(
    path: Path | None = None,
    overrides: list[str] | tuple[str, ...] = (),
    base: dict[str, Any] | None = None,
) -> StationConfig:
    """Defaults, then `base` (a saved resolved config), then the TOML file, then each
    `key=value` override in order."""
    data: dict[str, Any] = copy.deepcopy(base) if base else {}
    if path is not None:
        _merge(data, config_schema.read_toml(path))
    for text in overrides:
        keys, value = config_schema.parse_override(text)
        config_schema.set_dotted(data, keys, value)
    cfg = config_from_dict(data)
    _check_consistency(cfg)
    return cfg


def _merge(into: dict[str, Any], other: dict[str, Any]) -> None:
    for key, value in other.items():
        if isinstance(value, dict) and isinstance(into.get(key), dict):
            _merge(into[key], value)
        else:
            into[key] = value


# Below this a voxel grid has more cells than a 64-bit index holds across a few metres
# (1e-300 m overflowed silently); 0.1 mm is already 10x finer than the sensor's noise.
MIN_VOXEL_M = 1e-4


def _check_consistency(cfg: StationConfig) -> None:
    voxel = cfg.cleaning.voxel_size
    if 0.0 < voxel < MIN_VOXEL_M:
        raise ConfigError(
            f"config key cleaning.voxel_size is {voxel}; give 0 (keep every point) or at "
            f"least {MIN_VOXEL_M} m"
        )
    angles = cfg.scan.view_angles_deg
    if len({round(a) % 360 for a in angles}) != len(angles):
        raise ConfigError(
            f"config key scan.view_angles_deg repeats an angle (to the whole degree): {angles}"
        )
