"""The scan procedure: the same code drives real and simulated devices.

connect platform (homing it if configured) -> open camera -> for each missing view: move, settle,
capture a burst, check it, store it -> return to 0 -> record how the scan ended. Once a
view is captured and checked the platform already turns to the next angle (or back to 0)
while the view is stored (station/background_motion.py); the next step starts only once
the view is stored, so a view reported done is on disk.
However it ends (success, device fault, failed checks, Ctrl-C) the platform is stopped,
both devices are closed and the session records the outcome; views already stored are
never lost.
"""

from __future__ import annotations

import contextlib
import logging
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

from drivers.errors import DeviceError, is_missing_device
from drivers.protocols import Camera, Platform
from station.background_motion import MotionInBackground
from station.burst_checks import CheckResult, check_burst
from station.config import StationConfig
from station.errors import StationError, StorageError
from station.interrupts import describe, signal_of, stop_signals_deferred
from station.session_manifest import OUTCOME_COMPLETE, OUTCOME_FAILED, OUTCOME_INTERRUPTED
from station.session_writer import SessionWriter

log = logging.getLogger(__name__)

POSITION_TOLERANCE_DEG = 0.1  # GRBL reports step-quantised positions
MOTION_STOP_WAIT_S = 5.0  # a stopped move's worker ends within a status poll or two


@dataclass(frozen=True)
class ScanPlan:
    burst_frames: int = 10
    settle_s: float = 0.3
    capture_retries: int = 1
    min_valid_depth_fraction: float = 0.15
    min_color_std: float = 2.0
    return_to_zero: bool = True
    homing: bool = False  # the platform driver homes on connect (platform.homing)

    @classmethod
    def from_config(cls, cfg: StationConfig) -> ScanPlan:
        s = cfg.scan
        return cls(
            burst_frames=s.burst_frames, settle_s=s.settle_s, capture_retries=s.capture_retries,
            min_valid_depth_fraction=s.min_valid_depth_fraction, min_color_std=s.min_color_std,
            return_to_zero=s.return_to_zero, homing=cfg.platform.homing,
        )


class ScanObserver(Protocol):
    """What the controller reports as it goes (the CLI's display, the sim's truth log)."""

    def step(self, text: str) -> None: ...
    def step_done(self, text: str) -> None: ...
    def warning(self, text: str) -> None: ...
    # Reported once a burst is checked, while the platform still stands at the view.
    def checks(self, label: str, attempt: int, results: list[CheckResult]) -> None: ...
    # Reported once the view is on disk (the platform may be turning to the next one).
    def view_stored(self, label: str, record: dict[str, Any]) -> None: ...


class NullObserver:
    def step(self, text: str) -> None:
        log.info(text)

    def step_done(self, text: str) -> None:
        log.info(text)

    def warning(self, text: str) -> None:
        log.warning(text)

    def checks(self, label: str, attempt: int, results: list[CheckResult]) -> None:
        pass

    def view_stored(self, label: str, record: dict[str, Any]) -> None:
        pass


class FanOut:
    """Several observers seen as one."""

    def __init__(self, *observers: ScanObserver) -> None:
        self.observers = observers

    def step(self, text: str) -> None:
        for o in self.observers:
            o.step(text)

    def step_done(self, text: str) -> None:
        for o in self.observers:
            o.step_done(text)

    def warning(self, text: str) -> None:
        for o in self.observers:
            o.warning(text)

    def checks(self, label: str, attempt: int, results: list[CheckResult]) -> None:
        for o in self.observers:
            o.checks(label, attempt, results)

    def view_stored(self, label: str, record: dict[str, Any]) -> None:
        for o in self.observers:
            o.view_stored(label, record)


@dataclass
class ScanOutcome:
    outcome: str  # complete / interrupted / failed
    reason: str
    session_dir: Path
    captured: list[str] = field(default_factory=list)
    missing: list[str] = field(default_factory=list)
    device_missing: bool = False  # a device was not there (CLI exit 3, not 4)
    simulated: bool = False
    signum: int | None = None  # the stop signal behind an interrupted scan

    @property
    def ok(self) -> bool:
        return self.outcome == OUTCOME_COMPLETE


class _Scan:
    def __init__(
        self, platform: Platform, camera: Camera, writer: SessionWriter, plan: ScanPlan,
        observer: ScanObserver,
    ) -> None:
        self.platform, self.camera, self.writer = platform, camera, writer
        self.plan, self.observer = plan, observer
        self.current_step = "starting"
        self.platform_open = self.camera_open = False
        self.motion: MotionInBackground | None = None  # a move under way while storing
        self.arrived = time.perf_counter()  # when the platform last stopped

    def _step(self, text: str) -> None:
        self.current_step = text
        self.observer.step(text)

    def run(self) -> None:
        self._step("connect platform" + (" and home it" if self.plan.homing else ""))
        identity_p = self.platform.connect()
        self.platform_open = True
        self.observer.step_done(f"platform: {identity_p.model} {identity_p.firmware} "
                                f"on {identity_p.address}")
        for text in self.platform.warnings:
            self.observer.warning(text)
        self._step("open camera")
        identity_c = self.camera.open()
        self.camera_open = True
        self.writer.set_devices(identity_c, identity_p, self.camera.camera_params().to_dict())
        self.observer.step_done(f"camera: {identity_c.model} serial {identity_c.serial}")
        views = self.writer.missing_views()
        # Where the platform goes once each view is over: the next view, then 0°.
        after = [angle for _, angle in views[1:]]
        after.append(0.0 if self.plan.return_to_zero else math.nan)
        for (label, angle), next_deg in zip(views, after, strict=True):
            self._capture_view(label, angle, next_deg)
        if self.plan.return_to_zero:
            self._step("return platform to 0°")
            self._arrive(0.0)
            self.observer.step_done("platform back at 0°")

    def _arrive(self, angle_deg: float) -> float:
        """The platform at `angle_deg`: wait for the move already under way there, or
        move now. Returns the move's duration, seconds."""
        motion, self.motion = self.motion, None
        target = math.radians(angle_deg)
        if motion is not None:
            duration = motion.wait()
            if motion.angle_rad == target:
                self.arrived = motion.ended or time.perf_counter()
                return duration
        t0 = time.perf_counter()
        self.platform.move_to(target)
        self.arrived = time.perf_counter()
        return self.arrived - t0

    def _capture_view(self, label: str, angle_deg: float, next_deg: float) -> None:
        """Capture, check and store view `label`; once its last attempt is captured and
        checked the platform already moves on to `next_deg` (NaN: nowhere) while the
        view is stored. The next step is announced only once the view is stored."""
        self._step(f"view {label}: move to {angle_deg:g}°")
        t_move = self._arrive(angle_deg)
        # The platform settles from the moment it stopped (writing may have outlasted it).
        time.sleep(max(0.0, self.plan.settle_s - (time.perf_counter() - self.arrived)))
        reported = math.degrees(self.platform.position())
        self.observer.step_done(f"view {label}: platform at {reported:.3f}° ({t_move:.1f} s)")
        attempts = 1 + self.plan.capture_retries
        for attempt in range(attempts):
            self._step(f"view {label}: capture {self.plan.burst_frames} frames")
            # Each frame is encoded and written as soon as the camera hands it over (on
            # the store's threads): the writing overlaps the burst's capture. The view
            # is stored only when write_view has recorded it in the manifest.
            store = self.writer.begin_burst(angle_deg)
            try:
                t1 = time.perf_counter()
                burst = self.camera.capture_burst(self.plan.burst_frames, on_frame=store.add)
                t2 = time.perf_counter()
                results = [self._position_check(angle_deg, reported), *check_burst(
                    burst, self.plan.burst_frames, self.plan.min_valid_depth_fraction,
                    self.plan.min_color_std,
                )]
                t3 = time.perf_counter()
                # Reported while the platform still stands at the view (the simulator's
                # truth recorder reads the rig's pose here).
                self.observer.checks(label, store.attempt, results)
                self._step(f"view {label}: store frames")
                accepted = all(r.passed for r in results)
                if (accepted or attempt == attempts - 1 or self.platform_reports_fault(results)
                        ) and not math.isnan(next_deg):
                    self.motion = MotionInBackground(self.platform, math.radians(next_deg))
            except BaseException:
                self.writer.abandon_burst(store)
                raise
            # Once the platform has left the view, a stop signal waits until the view is
            # stored and reported: what was captured is kept (a signal before that still
            # drops it).
            with stop_signals_deferred() if self.motion else contextlib.nullcontext():
                record = self.writer.write_view(
                    angle_deg, angle_deg, reported, burst, results,
                    {"move": t_move, "settle": self.plan.settle_s, "capture": t2 - t1,
                     "checks": t3 - t2},
                    store=store,
                )
                if record["accepted"]:
                    self.observer.view_stored(label, record)
            if record["accepted"]:
                return
            if self.platform_reports_fault(results):
                return

    @staticmethod
    def platform_reports_fault(results: list[CheckResult]) -> bool:
        # Capturing again does not help when the platform is in the wrong place.
        return any(r.name == "platform_position" and not r.passed for r in results)

    @staticmethod
    def _position_check(commanded: float, reported: float) -> CheckResult:
        err = abs((reported - commanded + 180.0) % 360.0 - 180.0)
        return CheckResult(
            "platform_position", err <= POSITION_TOLERANCE_DEG, err, POSITION_TOLERANCE_DEG,
            f"platform reports {reported:.3f}° for {commanded:g}°",
        )

    def shut_down(self, stop_motion: bool) -> None:
        """Stop and close everything; never raises."""
        motion, self.motion = self.motion, None
        if stop_motion and self.platform_open:
            with contextlib.suppress(DeviceError):
                self.platform.stop()
        if motion is not None:  # a move under way when the scan ended: stopped above
            motion.wait_quietly(MOTION_STOP_WAIT_S)
        if self.camera_open:
            with contextlib.suppress(DeviceError):
                self.camera.close()
        with contextlib.suppress(DeviceError):
            self.platform.close()


def run_scan(
    platform: Platform,
    camera: Camera,
    writer: SessionWriter,
    plan: ScanPlan,
    observer: ScanObserver | None = None,
    resumed: bool = False,
) -> ScanOutcome:
    """Capture every missing view of `writer`'s session; always records the outcome."""
    scan = _Scan(platform, camera, writer, plan, observer or NullObserver())
    writer.begin_run(resumed)
    outcome, reason, device_missing, signum = OUTCOME_FAILED, "", False, None
    try:
        scan.run()
        missing = writer.missing_views()
        if missing:
            labels = ", ".join(lbl for lbl, _ in missing)
            reason = f"view(s) {labels} failed their checks: {_failed_checks(writer, missing)}"
        else:
            outcome, reason = OUTCOME_COMPLETE, "all views captured"
    except KeyboardInterrupt as exc:
        outcome = OUTCOME_INTERRUPTED
        how = describe(signal_of(exc))
        who = "the operator" if how == "Ctrl-C" else "a signal"
        reason = f"interrupted by {who} ({how}) during '{scan.current_step}'"
        signum = signal_of(exc)
    except (DeviceError, StationError, StorageError, OSError) as exc:
        reason = f"{scan.current_step}: {exc}"
        device_missing = is_missing_device(exc)
    except Exception as exc:  # a bug: record it, then let it surface
        reason = f"internal error during '{scan.current_step}': {exc!r}"
        with stop_signals_deferred():
            scan.shut_down(stop_motion=True)
            writer.end_run(OUTCOME_FAILED, reason)
        raise
    try:
        with stop_signals_deferred():
            scan.shut_down(stop_motion=outcome != OUTCOME_COMPLETE)
            writer.end_run(outcome, reason)
    except KeyboardInterrupt:
        if outcome != OUTCOME_INTERRUPTED:
            raise
        # A second signal during the clean-up of an interrupted scan says nothing new.
    missing_labels = [lbl for lbl, _ in writer.missing_views()]
    captured = [lbl for lbl, v in writer.manifest["views"].items() if v["accepted"]]
    return ScanOutcome(outcome, reason, writer.directory, captured, missing_labels,
                       device_missing, simulated=bool(writer.manifest.get("simulated")),
                       signum=signum)


def _failed_checks(writer: SessionWriter, missing: list[tuple[str, float]]) -> str:
    details = []
    for label, _ in missing:
        view = writer.manifest["views"].get(label)
        if view is None:
            details.append(f"{label} not captured")
            continue
        details += [f"{label} {c['detail']}" for c in view["checks"] if not c["passed"]]
    return "; ".join(details)
