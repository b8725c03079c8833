"""The real Kinect V2, through pylibfreenect2 (the Python binding of libfreenect2).

Implements `drivers.protocols.Camera`. The binding is optional (extra `kinect`); it is
imported only when a camera opens, or passed in (tests give a stand-in module).

Pitfalls this adapter is built around (see docs/hardware.md):
- Opening a device that is not there returns an object around a null pointer, and the
  next call on it crashes the process: enumerate first, open only an enumerated serial.
- Serials are bytes; `openDevice` refuses str.
- Every pipeline class except the CPU one may be missing from the module; a pipeline
  object serves one open only.
- Camera parameters are valid only after `start()`.
- `waitForNewFrame` may ignore its timeout (default libfreenect2 builds lack
  -DENABLE_CXX11=ON): the wait runs in a worker thread under a watchdog.
- `Frame.asarray()` is a view on libfreenect2's buffer: copy before `release`, and
  always release, or the listener drops every new frame.
- libfreenect2's images and parameters are mirrored left-right; frames go through
  `normalise_raw` (the simulator's normalisation) and the parameters through
  `true_view_params`, so both describe the un-mirrored view.
"""

from __future__ import annotations

import importlib
import itertools
import logging
import math
import os
import threading
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from types import ModuleType
from typing import Any

import numpy as np

from config_field import opt
from drivers.errors import CameraError, CameraUnavailableError, DeviceTimeoutError
from drivers.kinect.frames import Burst, Frame, FrameFormatError, RawFrame, normalise_raw
from drivers.kinect.library_logging import configure_library_logging
from drivers.protocols import DeviceIdentity, FrameSink
from geometry.kinect_params import (
    COLOR_WIDTH,
    IR_WIDTH,
    POLY_TERMS,
    CameraParams,
    ColorParams,
    IrParams,
)

logger = logging.getLogger(__name__)

PIPELINE_ENV = "LIBFREENECT2_PIPELINE"
PIPELINE_CLASSES = {
    "cuda": "CudaPacketPipeline",
    "cl": "OpenCLPacketPipeline",
    "gl": "OpenGLPacketPipeline",
    "cpu": "CpuPacketPipeline",
}
# Preference of "auto": the GPU pipelines first (the CPU one cannot keep 30 Hz), OpenGL
# after CUDA/OpenCL because it needs a display.
AUTO_ORDER = ("cuda", "cl", "gl", "cpu")
PIPELINE_CHOICES = ("auto", *AUTO_ORDER)

INSTALL_ADVICE = (
    "build and install libfreenect2 from source (see docs/hardware.md), then "
    "`pip install 'jujube-station[kinect]'` (pylibfreenect2 from its repository head)"
)
NO_DEVICE_ADVICE = (
    "check that the Kinect V2 is powered and on a USB 3 port (not USB 2, not an ASMedia "
    "controller, not a virtual machine), that the udev rule 90-kinect2.rules is installed "
    "(then replug), and that this user may open the device (permission denied also "
    "enumerates as 0 devices)"
)


@dataclass(frozen=True)
class Freenect2Settings:
    serial: str = opt("", "Kinect serial to open; empty takes the first enumerated device")
    pipeline: str = opt(
        "auto", "depth pipeline; auto: LIBFREENECT2_PIPELINE, else cuda, cl, gl, cpu",
        choices=list(PIPELINE_CHOICES)
    )
    frame_timeout_s: float = opt(2.0, "longest wait for one frame, seconds", min=0.05)
    watchdog_margin_s: float = opt(
        1.0, "extra time before a frame wait that ignores its timeout counts as hung", min=0.0
    )


def load_module() -> ModuleType:
    """Import pylibfreenect2, or say exactly what to install."""
    try:
        module = importlib.import_module("pylibfreenect2")
    except ImportError as exc:  # also a libfreenect2.so the binding cannot find
        raise CameraUnavailableError(
            f"the Kinect V2 needs pylibfreenect2, which cannot be imported ({exc}): "
            f"{INSTALL_ADVICE}; or run with --sim"
        ) from exc
    configure_library_logging(module)  # before the first call prints its [Info] lines
    return module


def available_pipelines(module: Any) -> list[str]:
    """The pipelines this libfreenect2 build has, in the order "auto" prefers them."""
    return [name for name in AUTO_ORDER if hasattr(module, PIPELINE_CLASSES[name])]


def choose_pipeline(
    requested: str, module: Any, environ: Mapping[str, str] | None = None
) -> str:
    """The pipeline to use for `requested` (auto|cuda|cl|gl|cpu).

    auto honours LIBFREENECT2_PIPELINE like libfreenect2 does, else takes the first of
    cuda, cl, gl, cpu the module has (gl only with a display). An explicit choice, or the
    environment variable, naming a pipeline the build lacks is an error, not a fallback.
    """
    env = os.environ if environ is None else environ
    available = available_pipelines(module)
    has_display = bool(env.get("DISPLAY"))
    if requested not in PIPELINE_CHOICES:
        raise CameraError(
            f"unknown libfreenect2 pipeline {requested!r}; choose one of "
            f"{', '.join(PIPELINE_CHOICES)}"
        )
    source = "camera.pipeline"
    name = requested
    if requested == "auto":
        from_env = env.get(PIPELINE_ENV, "").strip().lower()
        if not from_env:
            for candidate in available:
                if candidate == "gl" and not has_display:
                    continue  # OpenGL fails without a display (over ssh)
                return candidate
            raise CameraError(f"this libfreenect2 build has no usable pipeline "
                              f"(found: {', '.join(available) or 'none'})")
        source, name = f"{PIPELINE_ENV}={from_env}", from_env
    elif env.get(PIPELINE_ENV):
        logger.info("camera.pipeline=%s overrides %s=%s", requested, PIPELINE_ENV,
                    env.get(PIPELINE_ENV))
    if name not in PIPELINE_CLASSES:
        raise CameraError(f"{source} names no libfreenect2 pipeline; choose one of "
                          f"{', '.join(AUTO_ORDER)}")
    if name not in available:
        raise CameraError(
            f"{source}: this libfreenect2 build has no {PIPELINE_CLASSES[name]}; "
            f"available: {', '.join(available) or 'none'}"
        )
    if name == "gl" and not has_display:
        raise CameraError(f"{source}: the OpenGL pipeline needs a display and DISPLAY is "
                          f"not set; choose one of {', '.join(p for p in available if p != 'gl')}")
    return name


def decode_serial(value: bytes | str) -> str:
    """libfreenect2 strings (serials, firmware) arrive as bytes under Python 3."""
    if isinstance(value, bytes):
        return value.decode("ascii", errors="replace").strip("\x00").strip()
    return str(value)


def enumerate_serials(context: Any) -> list[bytes | str]:
    """Serials of the attached devices, as the binding returns them (bytes)."""
    count = int(context.enumerateDevices())
    return [context.getDeviceSerialNumber(i) for i in range(count)]


def list_kinects(module: Any | None = None) -> list[str]:
    """Serials of the attached Kinect V2s for `station doctor`; [] when the binding is
    missing, no device is attached or enumeration fails. Never raises."""
    try:
        mod = load_module() if module is None else module
        return [decode_serial(s) for s in enumerate_serials(mod.Freenect2())]
    except Exception as exc:  # a doctor listing must not fail
        logger.info("no Kinect V2 listing: %s", exc)
        return []


# --- camera parameters ----------------------------------------------------------------

def _number(obj: Any, name: str) -> float:
    try:
        return float(getattr(obj, name))
    except (AttributeError, TypeError, ValueError) as exc:
        raise CameraError(f"camera parameters lack a numeric {name!r}: {exc}") from exc


def _odd_in_x(term: str) -> bool:
    return int(term[1]) % 2 == 1  # "x3y0" -> exponent of x is 3


def raw_params(ir: Any, color: Any) -> CameraParams:
    """libfreenect2's IrCameraParams / ColorCameraParams as they are (mirrored view)."""
    ir_params = IrParams(**{name: _number(ir, name)
                            for name in ("fx", "fy", "cx", "cy", "k1", "k2", "k3", "p1", "p2")})
    color_params = ColorParams(
        fx=_number(color, "fx"), fy=_number(color, "fy"), cx=_number(color, "cx"),
        cy=_number(color, "cy"), shift_d=_number(color, "shift_d"),
        shift_m=_number(color, "shift_m"),
        mx=tuple(_number(color, f"mx_{t}") for t in POLY_TERMS),
        my=tuple(_number(color, f"my_{t}") for t in POLY_TERMS),
    )
    return CameraParams(ir=ir_params, color=color_params)


def true_view_params(mirrored: CameraParams) -> CameraParams:
    """The same camera described on the un-mirrored images of `normalise_raw`.

    With column c' = W - 1 - c in both images, every libfreenect2 formula that takes
    integer pixel coordinates (undistortion, depth-to-colour mapping) gives the mirrored
    result exactly: cx' = W - 1 - cx, p2' = -p2 (IR); cx' = 1919 - cx, shift_m' =
    -shift_m, and the polynomial terms odd in x change sign in `my`, even in x in `mx`.
    """
    ir, color = mirrored.ir, mirrored.color
    ir_true = IrParams(fx=ir.fx, fy=ir.fy, cx=(IR_WIDTH - 1) - ir.cx, cy=ir.cy,
                       k1=ir.k1, k2=ir.k2, k3=ir.k3, p1=ir.p1, p2=-ir.p2)
    mx = tuple(c if _odd_in_x(t) else -c for t, c in zip(POLY_TERMS, color.mx, strict=True))
    my = tuple(-c if _odd_in_x(t) else c for t, c in zip(POLY_TERMS, color.my, strict=True))
    color_true = ColorParams(fx=color.fx, fy=color.fy, cx=(COLOR_WIDTH - 1) - color.cx,
                             cy=color.cy, shift_d=color.shift_d, shift_m=-color.shift_m,
                             mx=mx, my=my)
    return CameraParams(ir=ir_true, color=color_true)


def check_params(params: CameraParams) -> None:
    """Refuse parameter sets no Kinect V2 reports (zeros: read before start)."""
    ir, color = params.ir, params.color
    values = [*vars(ir).values(), color.fx, color.fy, color.cx, color.cy, color.shift_d,
              color.shift_m, *color.mx, *color.my]
    if not all(math.isfinite(v) for v in values):
        raise CameraError(f"the camera reported non-finite parameters: {params.to_dict()}")
    if ir.fx <= 0 or ir.fy <= 0 or color.fx <= 0 or color.fy <= 0 or color.shift_d == 0:
        raise CameraError(
            f"the camera reported implausible parameters (IR fx {ir.fx}, colour fx "
            f"{color.fx}, shift_d {color.shift_d})"
        )


# --- the watchdog ---------------------------------------------------------------------

class _Watched:
    """A call run in a daemon worker thread. If the caller gives up waiting, `on_late`
    receives the result when (if ever) the call returns, so nothing is left unreleased."""

    def __init__(self, call: Callable[[], Any], on_late: Callable[[Any], None] | None,
                 name: str) -> None:
        self._call, self._on_late = call, on_late
        self._lock = threading.Lock()
        self._done = threading.Event()
        self._abandoned = False
        self.result: Any = None
        self.error: Exception | None = None
        threading.Thread(target=self._run, name=name, daemon=True).start()

    def _run(self) -> None:
        result: Any = None
        error: Exception | None = None
        try:
            result = self._call()
        except Exception as exc:  # handed to the waiting caller
            error = exc
        with self._lock:
            if not self._abandoned:
                self.result, self.error = result, error
                self._done.set()
                return
        if self._on_late is not None and error is None and result is not None:
            try:
                self._on_late(result)
            except Exception as exc:  # nobody is waiting any more: log only
                logger.warning("cleaning up after an abandoned wait failed: %s", exc)

    def wait(self, timeout_s: float) -> bool:
        """True when the call finished within `timeout_s` (result/error are then set)."""
        if self._done.wait(timeout_s):
            return True
        with self._lock:
            if self._done.is_set():
                return True
            self._abandoned = True
            return False


# --- the camera -----------------------------------------------------------------------

class Freenect2Camera:
    """A Kinect V2 opened through pylibfreenect2."""

    def __init__(self, settings: Freenect2Settings | None = None,
                 module: ModuleType | Any | None = None) -> None:
        self.settings = settings or Freenect2Settings()
        self._module = module
        self._context: Any = None
        self._device: Any = None
        self._listener: Any = None
        self._started = False
        self._hung = False
        self._frames_since_start = 0
        self._identity: DeviceIdentity | None = None
        self._params: CameraParams | None = None
        self.last_frame_checks: dict[str, Any] = {}  # sequence/timestamp findings of a burst

    # Camera protocol -------------------------------------------------------------------

    def open(self) -> DeviceIdentity:
        if self._device is not None and self._identity is not None:
            return self._identity
        module = self._module if self._module is not None else load_module()
        self._module = module
        configure_library_logging(module)
        try:
            context = module.Freenect2()
            serials = enumerate_serials(context)
        except Exception as exc:  # libusb could not even be initialised
            raise CameraUnavailableError(f"cannot enumerate Kinect V2 devices: {exc}; "
                                         f"{NO_DEVICE_ADVICE}") from exc
        if not serials:
            raise CameraUnavailableError(f"no Kinect V2 found: {NO_DEVICE_ADVICE}")
        index = self._choose_device(serials)
        serial = serials[index]
        if not isinstance(serial, bytes):  # openDevice takes bytes only
            serial = str(serial).encode("ascii")
        pipeline_name = choose_pipeline(self.settings.pipeline, module)
        try:
            pipeline = getattr(module, PIPELINE_CLASSES[pipeline_name])()  # one per open
        except Exception as exc:
            raise CameraError(f"cannot create the {pipeline_name} pipeline: {exc}") from exc
        logger.info("opening Kinect V2 %s with the %s pipeline", decode_serial(serial),
                    pipeline_name)
        try:
            device = context.openDevice(serial, pipeline=pipeline)
        except Exception as exc:
            raise CameraError(f"cannot open the Kinect V2 {decode_serial(serial)}: {exc}") \
                from exc
        self._context, self._device, self._hung = context, device, False
        try:
            self._listener = module.SyncMultiFrameListener(
                module.FrameType.Color | module.FrameType.Ir | module.FrameType.Depth)
            device.setColorFrameListener(self._listener)
            device.setIrAndDepthFrameListener(self._listener)
            # The binding returns None whether libfreenect2 started or not (the .pyx drops
            # the C++ bool): a failed start shows as no first frame (_next_raw).
            device.start()
            self._started = True
            self._frames_since_start = 0
            # Valid only now that streaming has started.
            mirrored = raw_params(device.getIrCameraParams(), device.getColorCameraParams())
            check_params(mirrored)
            self._params = true_view_params(mirrored)
            firmware = decode_serial(device.getFirmwareVersion())
        except CameraError:
            self.close()
            raise
        except Exception as exc:
            self.close()
            raise CameraError(f"the Kinect V2 {decode_serial(serial)} failed to start: "
                              f"{exc}") from exc
        self._identity = DeviceIdentity(
            kind="kinect-v2", model="Kinect V2", serial=decode_serial(serial),
            firmware=firmware, address=f"libfreenect2 device {index}",
            extra={"pipeline": pipeline_name},
        )
        return self._identity

    def camera_params(self) -> CameraParams:
        self._require_open()
        assert self._params is not None
        return self._params

    def capture_burst(self, n_frames: int, on_frame: FrameSink | None = None) -> Burst:
        self._require_open()
        if n_frames < 1:
            raise CameraError(f"a burst needs at least one frame, got n_frames={n_frames}")
        # Copy only while streaming (a few ms a frame) and normalise afterwards: the
        # listener keeps just the newest frame set, so a loop slower than 30 Hz would
        # skip frames and break the burst's sequence.
        raws = [self._next_raw() for _ in range(n_frames)]
        if n_frames > 1 and raws[1].sequence - raws[0].sequence > 1:
            # The first set may have waited in the listener for up to a frame period, and
            # the set after it, arriving while the first was copied, is then dropped
            # (libfreenect2 drops sets that arrive before release: frame_listener_impl.cpp).
            # The burst starts at the second set instead: one frame more, not a retake.
            raws = [*raws[1:], self._next_raw()]
        frames = []
        for k, raw in enumerate(raws):
            frames.append(_normalise(raw))
            if on_frame is not None:  # after the streaming loop: it must keep up with 30 Hz
                on_frame(k, frames[-1])
        self.last_frame_checks = _frame_checks(frames)
        return Burst(tuple(frames))

    def close(self) -> None:
        """Stop and close the device once; never raises (a dead device is logged)."""
        device, context, started = self._device, self._context, self._started
        self._device = self._listener = None
        self._started = self._hung = False  # a hung wait's worker keeps the old listener
        self._identity = self._params = None
        if device is None:
            return

        def shutdown() -> None:
            _ = context  # keep the libfreenect2 context alive until the device is closed
            for name in ("stop", "close") if started else ("close",):
                try:
                    getattr(device, name)()
                except Exception as exc:  # a dead device must not stop the close
                    logger.warning("Kinect V2 %s() failed: %s", name, exc)

        bound = self.settings.frame_timeout_s + self.settings.watchdog_margin_s
        if not _Watched(shutdown, None, "kinect-close").wait(bound):
            logger.error("the Kinect V2 did not stop within %.1f s; abandoned (the process "
                         "releases it on exit)", bound)
        self._context = None

    @property
    def identity(self) -> DeviceIdentity | None:
        return self._identity

    def __enter__(self) -> Freenect2Camera:
        self.open()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # Internals -------------------------------------------------------------------------

    def _choose_device(self, serials: list[bytes | str]) -> int:
        wanted = self.settings.serial.strip()
        if not wanted:
            return 0
        names = [decode_serial(s) for s in serials]
        if wanted not in names:
            raise CameraUnavailableError(
                f"no Kinect V2 with serial {wanted!r}; found: {', '.join(names)} "
                f"(set camera.serial to one of them, or leave it empty for the first)"
            )
        return names.index(wanted)

    def _start_failure_hint(self, certain: bool = True) -> str:
        if self._frames_since_start:
            return ""
        serial = self._identity.serial if self._identity is not None else "?"
        did = "did not start streaming" if certain else "sent no frame since it started"
        return (f"the Kinect V2 {serial} {did} (a failed libfreenect2 start(), which the "
                "binding does not report): check the USB 3 link and controller, replug, "
                "and run with -v to see libfreenect2's messages; ")

    def _require_open(self) -> None:
        if self._hung:
            raise CameraError("the Kinect V2 hung in a frame wait earlier: close and reopen "
                              "it (replug if it keeps happening)")
        if self._device is None:
            raise CameraError("the Kinect V2 is not open: call open() first")

    def _next_raw(self) -> RawFrame:
        listener = self._listener
        timeout_ms = max(1, round(self.settings.frame_timeout_s * 1000.0))
        bound = self.settings.frame_timeout_s + self.settings.watchdog_margin_s
        wait = _Watched(lambda: listener.waitForNewFrame(milliseconds=timeout_ms),
                        listener.release, "kinect-frame-wait")
        if not wait.wait(bound):
            self._hung = True  # the worker is stuck inside libfreenect2
            raise DeviceTimeoutError(
                f"{self._start_failure_hint(certain=False)}the Kinect V2 frame wait did not "
                f"return within {bound:.1f} s (it ignores its timeout in libfreenect2 builds "
                f"without -DENABLE_CXX11=ON); the camera is unusable until reopened"
            )
        if wait.error is not None:
            raise CameraError(f"waiting for a Kinect V2 frame failed: {wait.error}") \
                from wait.error
        frames = wait.result
        if frames is None and self._frames_since_start == 0:
            raise CameraError(
                f"{self._start_failure_hint()}no frame within "
                f"{self.settings.frame_timeout_s:.2f} s of starting"
            )
        if frames is None:
            raise DeviceTimeoutError(
                f"no frame from the Kinect V2 within {self.settings.frame_timeout_s:.2f} s "
                f"(check the USB 3 link; 'skipping depth packet' in the log means the "
                f"pipeline is too slow)"
            )
        self._frames_since_start += 1
        try:
            return _copy_raw(frames)  # views on libfreenect2's buffers: copy before release
        except Exception as exc:
            raise CameraError(f"cannot read the Kinect V2 frame: {exc}") from exc
        finally:
            _release(listener, frames)


def _normalise(raw: RawFrame) -> Frame:
    try:
        return normalise_raw(raw)
    except FrameFormatError as exc:
        raise CameraError(f"the Kinect V2 delivered an unexpected frame: {exc}") from exc


def _release(listener: Any, frames: Any) -> None:
    """Hand the frame map back; until then the listener drops every new frame."""
    try:
        listener.release(frames)
    except Exception as exc:
        raise CameraError(f"cannot release a Kinect V2 frame map: {exc}") from exc


def _copy_raw(frames: Any) -> RawFrame:
    depth = frames["depth"]
    return RawFrame(
        color_bgrx=np.array(frames["color"].asarray(), copy=True),
        depth_mm=np.array(depth.asarray(), dtype=np.float32, copy=True),
        ir=np.array(frames["ir"].asarray(), dtype=np.float32, copy=True),
        timestamp=int(depth.timestamp),
        sequence=int(depth.sequence),
    )


def _frame_checks(frames: list[Frame]) -> dict[str, Any]:
    """Sequence gaps and non-increasing timestamps, logged and kept as delivered (the
    station's burst checks judge them)."""
    seqs = [f.sequence for f in frames]
    stamps = [f.timestamp for f in frames]
    gaps = [(a, b) for a, b in itertools.pairwise(seqs) if b - a != 1]
    backwards = sum(1 for a, b in itertools.pairwise(stamps) if b <= a)
    if gaps:
        logger.warning("Kinect V2 frame sequence has gaps %s (frames dropped: USB or a "
                       "slow pipeline; colour at 15 Hz in low light)", gaps)
    if backwards:
        logger.warning("Kinect V2 timestamps do not increase %d time(s): %s", backwards,
                       stamps)
    return {"sequences": seqs, "timestamps": stamps, "gaps": gaps, "backwards": backwards}


__all__ = [
    "AUTO_ORDER",
    "PIPELINE_CLASSES",
    "Freenect2Camera",
    "Freenect2Settings",
    "available_pipelines",
    "choose_pipeline",
    "list_kinects",
    "load_module",
    "raw_params",
    "true_view_params",
]
