"""A stand-in for pylibfreenect2 with the behaviour the Kinect notes document, including
the traps: bytes serials, a null-pointer device from a failed open, pipelines missing
from the build, a frame wait that ignores its timeout, frame buffers that are views and
get overwritten once released, a listener that drops frames until release, parameters
that are garbage before start(), and start/stop/close returning None whatever happened
(pylibfreenect2/libfreenect2.pyx calls `self.ptr.start()` and drops the C++ bool).
The logger API is the binding's: LoggerLevel (pylibfreenect2/__init__.py),
createConsoleLogger, createConsoleLoggerWithDefaultLevel, getGlobalLogger, setGlobalLogger
(None disables libfreenect2's logging).

Frames carry recognisable patterns, generated in the TRUE (un-mirrored) view and then
mirrored as the sensor delivers them; `true_*` give the expected normalised images.
"""

from __future__ import annotations

import functools
import threading
import time
from collections.abc import Iterable
from dataclasses import dataclass, field
from enum import IntEnum
from types import ModuleType, SimpleNamespace
from typing import Any

import numpy as np

TICKS_PER_FRAME = 1.0 / (30.0 * 0.000125)  # 266.67 ticks of 0.125 ms at 30 Hz
TIMESTAMP0 = 123_456
SEQUENCE0 = 1000
IR_SHAPE = (424, 512)
COLOR_SHAPE = (1080, 1920, 4)
GARBAGE_DEPTH = 1234.5  # a plausible depth, so a frame read after release looks valid

PIPELINE_NAMES = {"cpu": "CpuPacketPipeline", "gl": "OpenGLPacketPipeline",
                  "cl": "OpenCLPacketPipeline", "clkde": "OpenCLKdePacketPipeline",
                  "cuda": "CudaPacketPipeline"}

IR_PARAMS = dict(fx=365.456, fy=365.456, cx=254.878, cy=205.395, k1=0.0905474,
                 k2=-0.26819, k3=0.0950862, p1=0.0012, p2=-0.0021)
COLOR_PARAMS = dict(
    fx=1081.37, fy=1081.37, cx=959.5, cy=539.5, shift_d=863.0, shift_m=52.0,
    mx_x3y0=0.000449294, mx_x0y3=1.91656e-05, mx_x2y1=4.82909e-05, mx_x1y2=0.000353673,
    mx_x2y0=-2.44043e-05, mx_x0y2=-1.19426e-05, mx_x1y1=0.000988431, mx_x1y0=0.642474,
    mx_x0y1=0.00500649, mx_x0y0=0.142021,
    my_x3y0=4.42793e-06, my_x0y3=0.000724863, my_x2y1=0.000398557, my_x1y2=4.90383e-05,
    my_x2y0=0.000136024, my_x0y2=0.00107291, my_x1y1=-1.75543e-05, my_x1y0=-0.00187125,
    my_x0y1=0.641897, my_x0y0=0.00565628,
)


class NullPointerUse(AssertionError):
    """The adapter called a method on a device from a failed open (the real one
    segfaults)."""


class FrameType(IntEnum):
    Color = 1
    Ir = 2
    Depth = 4


@functools.lru_cache(maxsize=1)
def _ir_grid() -> tuple[np.ndarray, np.ndarray]:
    rows, cols = np.mgrid[0:IR_SHAPE[0], 0:IR_SHAPE[1]]
    return rows.astype(np.float32), cols.astype(np.float32)


def true_depth(sequence: int) -> np.ndarray:
    """Expected normalised depth (mm, 0 = no data) of frame `sequence`."""
    rows, cols = _ir_grid()
    depth = (600.0 + 5.0 * cols + rows + sequence % 7).astype(np.float32)
    depth[0, :5] = 0.0  # the no-data values below all normalise to 0
    return depth


def _raw_true_depth(sequence: int) -> np.ndarray:
    depth = true_depth(sequence)
    depth[0, :5] = (np.nan, 0.0, np.inf, -5.0, 5000.0)  # NaN, 0, inf, negative, too far
    return depth


def true_ir(sequence: int) -> np.ndarray:
    rows, cols = _ir_grid()
    return (100.0 * cols + rows + sequence % 5).astype(np.float32)


def true_color(sequence: int) -> np.ndarray:
    """Expected normalised colour, BGR: B = column, G = row, R = the frame."""
    bgr = _color_base().copy()
    bgr[..., 2] = (7 * sequence) % 256
    return bgr


@functools.lru_cache(maxsize=1)
def _color_base() -> np.ndarray:
    """The frame-independent part of true_color (made once: it is 6 MB)."""
    rows, cols = np.mgrid[0:COLOR_SHAPE[0], 0:COLOR_SHAPE[1]]
    bgr = np.zeros((*COLOR_SHAPE[:2], 3), dtype=np.uint8)
    bgr[..., 0] = cols % 256
    bgr[..., 1] = rows % 256
    bgr.flags.writeable = False
    return bgr


@dataclass
class FakeConfig:
    pipelines: tuple[str, ...] = ("cpu", "cl")
    serials: tuple[bytes, ...] = (b"000123",)
    firmware: bytes = b"4.0.3911.0.7"
    hang: bool = False  # every wait blocks forever, ignoring its timeout
    hang_at: tuple[int, ...] = ()  # waits (0-based, over the module) that block until unblock
    timeouts_at: tuple[int, ...] = ()  # waits that return None (an honoured timeout)
    gaps_at: tuple[int, ...] = ()  # frames (0-based) preceded by a lost frame
    stop_hangs: bool = False  # device.stop() never returns (a dead USB link)
    corrupt_depth_shape_at: tuple[int, ...] = ()  # frames whose depth has a wrong shape
    asarray_raises_at: tuple[int, ...] = ()  # frames whose asarray() fails
    # libfreenect2's start() reads the parameters, then fails to start the streams (a bad
    # USB 3 link: "failed to submit transfer"); the binding still returns None.
    start_fails: bool = False


@dataclass
class FakeState:
    """What the adapter did, for the tests to check."""

    calls: list[str] = field(default_factory=list)
    violations: list[str] = field(default_factory=list)
    pipelines_made: list[Any] = field(default_factory=list)
    opened: list[bytes] = field(default_factory=list)
    devices: list[Any] = field(default_factory=list)
    listeners: list[Any] = field(default_factory=list)
    waits: int = 0  # waitForNewFrame calls over all listeners
    global_logger: Any = "default"  # what setGlobalLogger was last given
    logged: list[tuple[int, str]] = field(default_factory=list)  # what the library printed
    unblock: threading.Event = field(default_factory=threading.Event)  # ends hung waits

    def violate(self, message: str) -> None:
        self.violations.append(message)
        raise AssertionError(message)


def make_module(
    pipelines: Iterable[str] = ("cpu", "cl"),
    serials: Iterable[bytes] = (b"000123",),
    **options: Any,
) -> ModuleType:
    """A pylibfreenect2 stand-in; `module.state` records what happened."""
    config = FakeConfig(pipelines=tuple(pipelines), serials=tuple(serials), **options)
    _color_base(), _ir_grid()  # made now, so a first frame is as quick as the others
    state = FakeState()
    mod = ModuleType("pylibfreenect2")
    mod.state = state  # type: ignore[attr-defined]
    mod.config = config  # type: ignore[attr-defined]
    mod.FrameType = FrameType  # type: ignore[attr-defined]

    for key in config.pipelines:
        setattr(mod, PIPELINE_NAMES[key], _pipeline_class(PIPELINE_NAMES[key], state))

    class SyncMultiFrameListener(_Listener):
        def __init__(self, frame_types: int = 7) -> None:
            super().__init__(frame_types, state, config)

    class Freenect2(_Context):
        def __init__(self) -> None:
            super().__init__(state, config)

    mod.SyncMultiFrameListener = SyncMultiFrameListener  # type: ignore[attr-defined]
    mod.Freenect2 = Freenect2  # type: ignore[attr-defined]
    mod.LoggerLevel = LoggerLevel  # type: ignore[attr-defined]
    mod.Logger = Logger  # type: ignore[attr-defined]

    def createConsoleLogger(level: int) -> Logger:
        return Logger(int(level))

    def createConsoleLoggerWithDefaultLevel() -> Logger:
        return Logger(int(LoggerLevel.Info))  # libfreenect2's default without the env var

    def getGlobalLogger() -> Any:
        return state.global_logger

    def setGlobalLogger(logger: Logger | None = None) -> None:
        if logger is not None and not isinstance(logger, Logger):
            raise TypeError("Argument 'logger' has incorrect type")  # a cdef class argument
        state.global_logger = logger

    mod.createConsoleLogger = createConsoleLogger  # type: ignore[attr-defined]
    mod.createConsoleLoggerWithDefaultLevel = createConsoleLoggerWithDefaultLevel  # type: ignore[attr-defined]
    mod.getGlobalLogger = getGlobalLogger  # type: ignore[attr-defined]
    mod.setGlobalLogger = setGlobalLogger  # type: ignore[attr-defined]
    return mod


class LoggerLevel(IntEnum):
    """pylibfreenect2/__init__.py: libfreenect2::Logger::Level."""

    NONE = 0
    Error = 1
    Warning = 2
    Info = 3
    Debug = 4


class Logger:
    """The binding's Logger: level() and log(level, message)."""

    def __init__(self, level: int) -> None:
        self._level = level

    def level(self) -> int:
        return self._level

    def log(self, level: int, message: str) -> None:
        pass


def _library_log(state: FakeState, level: int, message: str) -> None:
    """What libfreenect2 prints through its global logger ("[Info] ..." lines)."""
    logger = state.global_logger
    if logger == "default":
        logger = Logger(int(LoggerLevel.Info))
    if logger is not None and level <= logger.level():
        state.logged.append((level, message))


def _pipeline_class(name: str, state: FakeState) -> type:
    def __init__(self: Any) -> None:
        self.used = False
        state.pipelines_made.append(self)

    return type(name, (), {"__init__": __init__, "kind": name})


class _Context:
    def __init__(self, state: FakeState, config: FakeConfig) -> None:
        self._state, self._config = state, config
        self._enumerated = False

    def enumerateDevices(self) -> int:
        self._state.calls.append("enumerateDevices")
        _library_log(self._state, LoggerLevel.Info,
                     f"[Freenect2Impl] {len(self._config.serials)} devices connected")
        self._enumerated = True
        return len(self._config.serials)

    def getDeviceSerialNumber(self, idx: int) -> bytes:
        if not self._enumerated:
            self._state.violate("getDeviceSerialNumber before enumerateDevices")
        return self._config.serials[idx]

    def getDefaultDeviceSerialNumber(self) -> bytes:
        return self._config.serials[0] if self._config.serials else b""

    def openDevice(self, name: Any, pipeline: Any = None) -> Any:
        if isinstance(name, str):
            raise TypeError("expected bytes, str found")  # as the Cython binding does
        self._state.calls.append("openDevice")
        if pipeline is not None:
            if pipeline.used:
                self._state.violate("a pipeline object was reused for a second open")
            pipeline.used = True
        if name not in self._config.serials:
            return _NullDevice(self._state)
        device = _Device(name, pipeline, self._state, self._config)
        self._state.opened.append(name)
        self._state.devices.append(device)
        return device


class _NullDevice:
    """What openDevice returns for a device that is not there."""

    def __init__(self, state: FakeState) -> None:
        object.__setattr__(self, "_state", state)

    def __getattr__(self, name: str) -> Any:
        state = object.__getattribute__(self, "_state")
        state.violations.append(f"called {name} on a failed open")
        raise NullPointerUse(f"called a method on a failed open: {name}")


def _params(values: dict[str, float], valid: bool) -> SimpleNamespace:
    return SimpleNamespace(**{k: (v if valid else 0.0) for k, v in values.items()})


class _Device:
    def __init__(self, serial: bytes, pipeline: Any, state: FakeState,
                 config: FakeConfig) -> None:
        self.serial, self.pipeline = serial, pipeline
        self._state, self._config = state, config
        self.started = False  # streaming
        self.params_read = False
        self.closed = False
        self.listeners: list[Any] = []
        self.counts = {"start": 0, "stop": 0, "close": 0}

    def _check(self, what: str) -> None:
        self._state.calls.append(what)
        if self.closed:
            self._state.violate(f"{what} on a closed device")

    def getSerialNumber(self) -> bytes:
        self._check("getSerialNumber")
        return self.serial

    def getFirmwareVersion(self) -> bytes:
        self._check("getFirmwareVersion")
        return self._config.firmware

    def setColorFrameListener(self, listener: Any) -> None:
        self._check("setColorFrameListener")
        listener.attach(self, "color")

    def setIrAndDepthFrameListener(self, listener: Any) -> None:
        self._check("setIrAndDepthFrameListener")
        listener.attach(self, "ir+depth")

    # The binding returns None from all three, whether libfreenect2 succeeded or not.
    def start(self) -> None:
        self._check("start")
        self.counts["start"] += 1
        self.params_read = True
        _library_log(self._state, LoggerLevel.Info, "[Freenect2DeviceImpl] starting")
        if self._config.start_fails:
            _library_log(self._state, LoggerLevel.Error,
                         "[UsbIsoTransferPool] failed to submit transfer: LIBUSB_ERROR_IO")
            return
        self.started = True

    def stop(self) -> None:
        self._check("stop")
        self.counts["stop"] += 1
        if self._config.stop_hangs:
            self._state.unblock.wait()
        self.started = False

    def close(self) -> None:
        self._check("close")
        self.counts["close"] += 1
        self.closed = True

    # Parameters are read from the device at start; before that they are zeros.
    def getIrCameraParams(self) -> SimpleNamespace:
        self._check("getIrCameraParams")
        return _params(IR_PARAMS, self.params_read)

    def getColorCameraParams(self) -> SimpleNamespace:
        self._check("getColorCameraParams")
        return _params(COLOR_PARAMS, self.params_read)


class _FakeFrame:
    """A frame whose asarray() is a view on the listener's reused buffer."""

    def __init__(self, buffer: np.ndarray, timestamp: int, sequence: int,
                 frame_map: _FrameMap, raises: bool) -> None:
        self._buffer, self._map, self._raises = buffer, frame_map, raises
        self.timestamp, self.sequence = timestamp, sequence
        self.height, self.width = buffer.shape[:2]
        self.bytes_per_pixel = 4

    def asarray(self, dtype: Any = None) -> np.ndarray:
        if self._map.released:
            raise AssertionError("asarray() on a released frame (its buffer is reused)")
        if self._raises:
            raise RuntimeError("frame buffer unavailable")
        view = self._buffer.view()
        view.flags.writeable = False  # a view, not a copy
        return view


class _FrameMap:
    def __init__(self) -> None:
        self.released = False
        self.frames: dict[str, _FakeFrame] = {}

    def __getitem__(self, key: Any) -> _FakeFrame:
        if isinstance(key, int):
            key = {1: "color", 2: "ir", 4: "depth"}[int(key)]
        return self.frames[key]


class _Listener:
    def __init__(self, frame_types: int, state: FakeState, config: FakeConfig) -> None:
        self.frame_types = frame_types
        self._state, self._config = state, config
        self.device: _Device | None = None
        self.attached: set[str] = set()
        self.waits = 0  # waitForNewFrame calls
        self.produced = 0  # frames the device has sent since start
        self.outstanding: _FrameMap | None = None
        self.released_maps = 0
        self.dropped = 0
        self._sequence = SEQUENCE0
        # libfreenect2 reuses its frame buffers: one set per listener.
        self._color = np.zeros(COLOR_SHAPE, dtype=np.uint8)
        self._depth = np.zeros(IR_SHAPE, dtype=np.float32)
        self._ir = np.zeros(IR_SHAPE, dtype=np.float32)
        state.listeners.append(self)

    def attach(self, device: _Device, what: str) -> None:
        self.device = device
        self.attached.add(what)

    def hasNewFrame(self) -> bool:
        return self.device is not None and self.device.started and self.outstanding is None

    def waitForNewFrame(self, frame_map: Any = None, milliseconds: int = -1) -> Any:
        k = self.waits
        self.waits += 1
        total = self._state.waits
        self._state.waits += 1
        streaming = (self.device is not None and self.device.started
                     and self.attached == {"color", "ir+depth"})
        if self._config.hang or total in self._config.hang_at:
            self._state.unblock.wait()  # the default build ignores the timeout
            still_streaming = self.device is not None and self.device.started
            return self._deliver() if still_streaming and self.outstanding is None else None
        timeout_s = (milliseconds / 1000.0) if milliseconds >= 0 else None
        if k in self._config.timeouts_at or not streaming or self.outstanding is not None:
            if self.outstanding is not None:
                self.dropped += 1  # frames keep arriving and are dropped until release
            time.sleep(min(timeout_s or 0.0, 0.01))  # stands for the timeout, kept short
            return None
        return self._deliver()

    def _deliver(self) -> _FrameMap:
        index = self.produced
        if index in self._config.gaps_at:
            self._sequence += 1  # a frame lost on the way
        self.produced += 1
        seq = self._sequence
        self._sequence += 1
        stamp = TIMESTAMP0 + round((seq - SEQUENCE0) * TICKS_PER_FRAME)
        self._color[..., :3] = true_color(seq)[:, ::-1]  # the sensor's mirrored image
        self._color[..., 3] = 255
        self._depth[...] = _raw_true_depth(seq)[:, ::-1]
        self._ir[...] = true_ir(seq)[:, ::-1]
        depth_buffer = self._depth
        if index in self._config.corrupt_depth_shape_at:
            depth_buffer = self._depth[:-1]
        raises = index in self._config.asarray_raises_at
        fmap = _FrameMap()
        fmap.frames = {
            "color": _FakeFrame(self._color, stamp + 3, seq, fmap, raises),
            "depth": _FakeFrame(depth_buffer, stamp, seq, fmap, raises),
            "ir": _FakeFrame(self._ir, stamp, seq, fmap, raises),
        }
        self.outstanding = fmap
        return fmap

    def release(self, frame_map: _FrameMap) -> None:
        if frame_map.released:
            self._state.violate("a frame map was released twice")
        if frame_map is not self.outstanding:
            self._state.violate("released a frame map this listener did not hand out")
        frame_map.released = True
        self.outstanding = None
        self.released_maps += 1
        # The buffers are reused: whatever still points into them sees other data.
        self._color[...] = 0x5A
        self._depth[...] = GARBAGE_DEPTH
        self._ir[...] = 77.0
