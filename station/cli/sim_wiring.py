"""`--sim`: the simulated station (GRBL emulator on a pseudo-terminal + simulated Kinect).

The only production module that imports the simulators. The real GRBL driver and
pyserial talk to the emulator through a real pseudo-terminal, so everything from the
controller down runs as on hardware. The simulator's ground truth (tree geometry, ball
centres, true platform transforms) is written into the session as ground_truth.json for
benchmarks and tests; processing never reads it.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import signal
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from drivers.grbl.platform import GrblPlatform
from drivers.protocols import Camera, DeviceIdentity, Platform
from drivers.sim.errors import SceneError
from drivers.sim.grbl_emulator import Fault, GrblEmulator
from drivers.sim.kinect_sim import SimKinectSettings, SimulatedKinect
from drivers.sim.mesh_scene import load_mesh_scene
from drivers.sim.rig import RigMechanics, SimRig
from drivers.sim.scene_cache import shared_scene
from geometry.station_pose import view0_camera_pose
from station.burst_checks import CheckResult
from station.config import StationConfig
from station.device_wiring import StationDevices, grbl_settings
from station.session_manifest import GROUND_TRUTH_NAME
from station.session_writer import SessionWriter

__all__ = ["FAULT_ENV", "SceneError", "sim_devices"]


def sim_seed(cfg: StationConfig, tree_id: int) -> int:
    """Seed of one simulated scan (sensor noise): the same scan twice gives the same data."""
    return cfg.sim.seed * 100_003 + tree_id


def rig_seed(cfg: StationConfig) -> int:
    """Seed of the simulated station's mechanics: one platform for every tree, like a real
    station, so a platform calibration made on one tree holds for all."""
    return cfg.sim.seed * 100_003


class TruthRecorder:
    """A ScanObserver that records the true platform transform of every stored view."""

    def __init__(self, rig: SimRig, scene_truth: dict[str, Any], writer: SessionWriter) -> None:
        self.rig = rig
        self.writer = writer
        existing = writer.directory / GROUND_TRUTH_NAME
        self.truth: dict[str, Any] = dict(scene_truth)
        if existing.is_file():  # resumed session: keep the truth of earlier views
            with contextlib.suppress(OSError, ValueError):
                self.truth["views"] = json.loads(existing.read_text())["views"]
        self.truth.setdefault("views", {})
        self._at_capture: dict[str, dict[str, Any]] = {}  # by view, from checks()
        self.truth["platform"] = {
            "axis_offset_m": list(rig.mechanics.axis_offset_m),
            "note": "hidden simulator errors: for evaluation only, never for processing",
        }

    def view_stored(self, label: str, record: dict[str, Any]) -> None:
        # The rig as it stood when the burst was checked: the platform may already be
        # turning to the next view while this one is stored.
        at_capture = self._at_capture.pop(label)
        self.truth["views"][label] = {"commanded_angle_deg": record["commanded_angle_deg"],
                                      **at_capture}
        self.writer.write_json(GROUND_TRUTH_NAME, self.truth)

    def step(self, text: str) -> None:
        pass

    def step_done(self, text: str) -> None:
        pass

    def warning(self, text: str) -> None:
        pass

    def checks(self, label: str, attempt: int, results: list[CheckResult]) -> None:
        self._at_capture[label] = {
            "true_angle_deg": math.degrees(self.rig.true_angle_rad()),
            "transform": self.rig.true_transform().tolist(),
            "camera_pose": self.rig.camera_pose().tolist(),
        }


# Fault injection for the fault-matrix tests (tests/faults/): JUJUBE_SIM_FAULT_AT=PHASE:WHAT
# makes the simulated station deliver WHAT the moment the scan enters PHASE, so a test
# hits a phase exactly instead of guessing with sleeps. Only `--sim` ever reads it.
FAULT_ENV = "JUJUBE_SIM_FAULT_AT"
FAULT_PHASES = {  # phase -> the controller's step text it starts with (second view)
    "connect": "connect platform", "camera": "open camera", "move": "view 180: move",
    "capture": "view 180: capture", "write": "view 180: store",
    "return": "return platform", "processing": "processing",
}
# A board fault is delivered as the platform's motion starts: the controller starts the
# turn toward 180 deg (and the return to 0) while the view before is stored, at that
# view's "store frames" step. Signals keep the steps above (a view is on disk before the
# next step is announced).
BOARD_FAULT_PHASES = {**FAULT_PHASES, "move": "view 000: store", "return": "view 180: store"}
_FAULT_SIGNALS = {"INT": signal.SIGINT, "TERM": signal.SIGTERM, "HUP": signal.SIGHUP,
                  "KILL": signal.SIGKILL}
_FAULT_BOARD = {"ALARM": Fault.HARD_LIMIT_ALARM, "DISCONNECT": Fault.DISCONNECT,
                "SILENCE": Fault.SILENCE}


def parse_fault(text: str) -> tuple[str, str] | None:
    phase, _, what = text.partition(":")
    if phase not in FAULT_PHASES or what not in {*_FAULT_SIGNALS, *_FAULT_BOARD}:
        return None
    return phase, what


class FaultAtPhase:
    """A ScanObserver that delivers one fault when the scan enters its phase."""

    def __init__(self, phase: str, what: str, emulator: GrblEmulator | None) -> None:
        phases = BOARD_FAULT_PHASES if what in _FAULT_BOARD else FAULT_PHASES
        self.prefix, self.what, self.emulator = phases[phase], what, emulator
        self.fired = False

    def fire(self) -> None:
        self.fired = True
        if self.what in _FAULT_SIGNALS:
            os.kill(os.getpid(), _FAULT_SIGNALS[self.what])
        elif self.emulator is not None:
            self.emulator.inject(_FAULT_BOARD[self.what])

    def step(self, text: str) -> None:
        if not self.fired and text.startswith(self.prefix):
            self.fire()

    def step_done(self, text: str) -> None:
        pass

    def warning(self, text: str) -> None:
        pass

    def checks(self, label: str, attempt: int, results: list[CheckResult]) -> None:
        pass

    def view_stored(self, label: str, record: dict[str, Any]) -> None:
        pass


BOARD_LOG_ENV = "JUJUBE_SIM_BOARD_LOG"  # the fault tests read how the board was left


def _log_board(emulator: GrblEmulator) -> None:
    path = os.environ.get(BOARD_LOG_ENV)
    if not path:
        return
    with contextlib.suppress(OSError):
        Path(path).write_text(json.dumps({
            "state": emulator.state, "motor_deg": emulator.motor_deg,
            "connected": emulator.connected, "lines": emulator.received_lines[-20:],
        }))


def fault_from_env(emulator: GrblEmulator | None) -> FaultAtPhase | None:
    parsed = parse_fault(os.environ.get(FAULT_ENV, ""))
    return FaultAtPhase(*parsed, emulator) if parsed else None


def enter_phase(phase: str) -> None:
    """The CLI says it entered a phase outside the scan (processing)."""
    hook = fault_from_env(None)
    if hook is not None and FAULT_PHASES[phase] == hook.prefix:
        hook.fire()


@dataclass
class SimStationDevices(StationDevices):
    emulator: GrblEmulator | None = None
    rig: SimRig | None = None
    scene_truth: dict[str, Any] = field(default_factory=dict)

    def on_session(self, writer: SessionWriter) -> None:
        if self.rig is not None:  # a simulated camera: its truth goes into the session
            self.observers.append(TruthRecorder(self.rig, self.scene_truth, writer))

    def shutdown(self) -> None:
        if self.emulator is not None:
            _log_board(self.emulator)
            self.emulator.stop()


class RigFollowingPlatform:
    """A real platform driving the simulated camera's rig (bench test: real turntable,
    simulated Kinect). The rig takes the angle the platform reports after each move."""

    def __init__(self, platform: Platform, rig: SimRig) -> None:
        self.inner = platform
        self.rig = rig

    def connect(self) -> DeviceIdentity:
        return self.inner.connect()

    def home(self) -> None:
        self.inner.home()
        self._follow()

    def move_to(self, angle_rad: float) -> None:
        self.rig.set_motor(self.rig_motor_deg(), moving=True)
        self.inner.move_to(angle_rad)
        self._follow()

    def position(self) -> float:
        return self.inner.position()

    def stop(self) -> None:
        self.inner.stop()

    def close(self) -> None:
        self.inner.close()

    @property
    def warnings(self) -> list[str]:
        return self.inner.warnings

    def rig_motor_deg(self) -> float:
        return math.degrees(self.rig.true_angle_rad())

    def _follow(self) -> None:
        self.rig.set_motor(math.degrees(self.inner.position()), moving=False)


def sim_devices(
    cfg: StationConfig, tree_id: int, scene_path: Path | None,
    sim_platform: bool = True, sim_camera: bool = True,
) -> SimStationDevices:
    """The simulated pair, or one simulated device beside a real one (bench tests)."""
    from station.device_wiring import real_camera, real_platform

    seed = sim_seed(cfg, tree_id)
    if sim_platform:
        mechanics = RigMechanics.seeded(rig_seed(cfg), cfg.sim.angle_error_max_deg,
                                        cfg.sim.axis_offset_max_m)
    else:  # a real platform's errors are unknown: the rig follows what it reports
        mechanics = RigMechanics(0.0, 0.0, (0.0, 0.0))
    pose = view0_camera_pose(cfg.rig.camera_position_m, math.radians(cfg.rig.camera_pitch_deg))
    rig = SimRig(mechanics, pose)
    camera: Camera
    truth: dict[str, Any] = {}
    if sim_camera:
        if scene_path is not None:
            scene = load_mesh_scene(scene_path)
        else:
            # Balls are placed where the configured camera sees them from 0 and 180 deg.
            x, y, z = cfg.rig.camera_position_m
            scene = shared_scene(tree_id, ball_radius=cfg.targets.ball_radius,
                                 view_positions=((x, y, z), (-x, -y, z)),
                                 scene_set=cfg.sim.scene_set)
        camera = SimulatedKinect(
            scene, rig,
            SimKinectSettings(
                seed=seed, frame_rate_hz=cfg.sim.frame_rate_hz, pace_frames=cfg.sim.pace_frames,
                depth_noise_mm=tuple(cfg.sim.depth_noise_mm),
            ),
        )
        truth = scene.ground_truth()
    else:
        camera = real_camera(cfg)
    emulator = None
    platform: Platform
    if sim_platform:
        emulator = GrblEmulator(
            rig=rig, axis=cfg.platform.axis, steps_per_degree=cfg.platform.steps_per_degree,
            max_rate_deg_per_min=cfg.sim.max_rate_deg_per_min,
            accel_deg_per_s2=cfg.sim.accel_deg_per_s2, homing_enabled=cfg.platform.homing,
        )
        platform = GrblPlatform(grbl_settings(cfg.platform, port=emulator.start()))
    else:
        platform = RigFollowingPlatform(real_platform(cfg), rig)
    hook = fault_from_env(emulator)
    return SimStationDevices(
        platform=platform,
        camera=camera,
        observers=[hook] if hook is not None else [],
        simulated=True,
        manifest_extra={
            "sim_platform": sim_platform, "sim_camera": sim_camera,
            **({"sim_scene": str(scene_path) if scene_path else "procedural"}
               if sim_camera else {}),
        },
        emulator=emulator,
        rig=rig if sim_camera else None,
        scene_truth=truth,
    )
