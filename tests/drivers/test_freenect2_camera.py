"""The pylibfreenect2 Kinect V2 adapter, against a stand-in module with the binding's
documented behaviour and traps (tests/drivers/fake_pylibfreenect2.py)."""

from __future__ import annotations

import builtins
import logging
import threading
import time
from collections.abc import Iterator
from dataclasses import fields
from typing import Any

import numpy as np
import pytest

from drivers.errors import CameraError, CameraUnavailableError, DeviceTimeoutError
from drivers.kinect import freenect2_camera as fc
from drivers.kinect.freenect2_camera import (
    Freenect2Camera,
    Freenect2Settings,
    available_pipelines,
    choose_pipeline,
    list_kinects,
    raw_params,
    true_view_params,
)
from drivers.protocols import Camera
from geometry.kinect_color_map import rays_at
from geometry.kinect_params import COLOR_Q, DEPTH_Q, POLY_TERMS, CameraParams
from geometry.kinect_undistort import distort
from tests.drivers import fake_pylibfreenect2 as fake

FAST = Freenect2Settings(frame_timeout_s=0.2, watchdog_margin_s=0.2)


@pytest.fixture(autouse=True)
def _display(monkeypatch: pytest.MonkeyPatch) -> None:
    """A known environment: no pipeline override, a display."""
    monkeypatch.delenv("LIBFREENECT2_PIPELINE", raising=False)
    monkeypatch.setenv("DISPLAY", ":0")


@pytest.fixture
def modules() -> Iterator[list[Any]]:
    """Stand-in modules made by a test; their hung waits are released at the end."""
    made: list[Any] = []
    yield made
    for mod in made:
        mod.state.unblock.set()


def module(made: list[Any], *args: Any, **kwargs: Any) -> Any:
    mod = fake.make_module(*args, **kwargs)
    made.append(mod)
    return mod


def camera(mod: Any, settings: Freenect2Settings = FAST) -> Freenect2Camera:
    return Freenect2Camera(settings, module=mod)


# --- the library and the devices -----------------------------------------------------

def test_missing_library_says_what_to_install(monkeypatch: pytest.MonkeyPatch) -> None:
    real_import = builtins.__import__

    def no_binding(name: str, *args: Any, **kwargs: Any) -> Any:
        if name == "pylibfreenect2":
            raise ImportError("No module named 'pylibfreenect2'")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_binding)
    monkeypatch.setattr(fc.importlib, "import_module", lambda name: no_binding(name))
    with pytest.raises(CameraUnavailableError) as info:
        Freenect2Camera(FAST).open()
    message = str(info.value)
    assert "libfreenect2" in message and "docs/hardware.md" in message
    assert "pip install 'jujube-station[kinect]'" in message
    assert list_kinects() == []  # the doctor's listing never raises


def test_no_device_explains_udev_usb3_permissions(modules: list[Any]) -> None:
    mod = module(modules, serials=())
    with pytest.raises(CameraUnavailableError) as info:
        camera(mod).open()
    message = str(info.value)
    assert "90-kinect2.rules" in message and "USB 3" in message and "permission" in message
    assert "openDevice" not in mod.state.calls
    assert list_kinects(mod) == []


def test_first_device_by_default_serials_are_bytes(modules: list[Any]) -> None:
    mod = module(modules, serials=(b"000123", b"000456"))
    cam = camera(mod)
    identity = cam.open()
    assert mod.state.opened == [b"000123"]  # bytes passed to openDevice
    assert identity.serial == "000123" and isinstance(identity.serial, str)
    assert identity.kind == "kinect-v2" and identity.model == "Kinect V2"
    assert identity.firmware == "4.0.3911.0.7"
    assert identity.extra == {"pipeline": "cl"} and not identity.simulated
    assert isinstance(cam, Camera)
    assert list_kinects(mod) == ["000123", "000456"]
    cam.close()


def test_camera_chosen_by_serial(modules: list[Any]) -> None:
    mod = module(modules, serials=(b"000123", b"000456", b"000789"))
    cam = camera(mod, Freenect2Settings(serial="000456", frame_timeout_s=0.2))
    assert cam.open().serial == "000456"
    assert mod.state.opened == [b"000456"]
    assert cam.open().address == "libfreenect2 device 1"  # open twice: same identity
    cam.close()


def test_unknown_serial_refused_without_opening(modules: list[Any]) -> None:
    mod = module(modules, serials=(b"000123", b"000456"))
    with pytest.raises(CameraUnavailableError) as info:
        camera(mod, Freenect2Settings(serial="999999")).open()
    assert "999999" in str(info.value)
    assert "000123" in str(info.value) and "000456" in str(info.value)
    assert "openDevice" not in mod.state.calls
    assert mod.state.violations == []


def test_the_stand_in_punishes_a_failed_open_and_str_serials(modules: list[Any]) -> None:
    """The traps the adapter avoids are real in the stand-in."""
    mod = module(modules)
    context = mod.Freenect2()
    with pytest.raises(TypeError):
        context.openDevice("000123", pipeline=mod.CpuPacketPipeline())
    null = context.openDevice(b"not-there", pipeline=mod.CpuPacketPipeline())
    with pytest.raises(fake.NullPointerUse, match="called a method on a failed open"):
        null.start()
    assert mod.state.violations == ["called start on a failed open"]


def test_a_new_pipeline_for_every_open(modules: list[Any]) -> None:
    mod = module(modules, pipelines=("cpu",))
    cam = camera(mod)
    cam.open()
    cam.close()
    cam.open()
    cam.close()
    assert len(mod.state.pipelines_made) == 2
    assert [d.pipeline for d in mod.state.devices] == mod.state.pipelines_made
    assert mod.state.violations == []


# --- pipelines -------------------------------------------------------------------------

@pytest.mark.parametrize(("present", "display", "expected"), [
    (("cpu", "gl", "cl", "cuda"), ":0", "cuda"),
    (("cpu", "gl", "cl"), ":0", "cl"),
    (("cpu", "gl"), ":0", "gl"),
    (("cpu", "gl"), "", "cpu"),  # OpenGL needs a display: skipped over ssh
    (("cpu",), ":0", "cpu"),
])
def test_auto_takes_the_fastest_available(present: tuple[str, ...], display: str,
                                          expected: str) -> None:
    mod = fake.make_module(pipelines=present)
    assert choose_pipeline("auto", mod, {"DISPLAY": display}) == expected


def test_available_pipelines_in_preference_order() -> None:
    mod = fake.make_module(pipelines=("cpu", "gl", "cuda", "clkde"))
    assert available_pipelines(mod) == ["cuda", "gl", "cpu"]


def test_environment_variable_honoured(modules: list[Any],
                                       monkeypatch: pytest.MonkeyPatch) -> None:
    mod = module(modules, pipelines=("cpu", "cl", "cuda"))
    monkeypatch.setenv("LIBFREENECT2_PIPELINE", "cpu")
    cam = camera(mod)
    assert cam.open().extra["pipeline"] == "cpu"
    assert type(mod.state.devices[0].pipeline).__name__ == "CpuPacketPipeline"
    cam.close()
    # An explicit configuration wins over the environment.
    cam = camera(mod, Freenect2Settings(pipeline="cl", frame_timeout_s=0.2))
    assert cam.open().extra["pipeline"] == "cl"
    cam.close()


def test_environment_variable_naming_a_missing_pipeline(
        monkeypatch: pytest.MonkeyPatch) -> None:
    mod = fake.make_module(pipelines=("cpu", "cl"))
    monkeypatch.setenv("LIBFREENECT2_PIPELINE", "cuda")
    with pytest.raises(CameraError, match=r"LIBFREENECT2_PIPELINE=cuda.*available: cl, cpu"):
        camera(mod).open()
    assert "openDevice" not in mod.state.calls


@pytest.mark.parametrize("requested", ["cuda", "gl"])
def test_explicit_missing_pipeline_refused(requested: str) -> None:
    mod = fake.make_module(pipelines=("cpu", "cl"))
    with pytest.raises(CameraError) as info:
        camera(mod, Freenect2Settings(pipeline=requested)).open()
    assert "available: cl, cpu" in str(info.value)
    assert "openDevice" not in mod.state.calls


def test_explicit_opengl_without_display_refused(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("DISPLAY")
    mod = fake.make_module(pipelines=("cpu", "gl"))
    with pytest.raises(CameraError, match="needs a display"):
        camera(mod, Freenect2Settings(pipeline="gl")).open()
    with pytest.raises(CameraError, match="unknown libfreenect2 pipeline"):
        choose_pipeline("vulkan", mod, {})


# --- parameters ------------------------------------------------------------------------

def test_params_read_after_start_and_converted_exactly(modules: list[Any]) -> None:
    mod = module(modules)
    cam = camera(mod)
    cam.open()
    calls = mod.state.calls
    assert calls.index("start") < calls.index("getIrCameraParams")
    assert calls.index("start") < calls.index("getColorCameraParams")
    params = cam.camera_params()
    ir, color = fake.IR_PARAMS, fake.COLOR_PARAMS
    # The un-mirrored view: column c' = W - 1 - c.
    assert params.ir.fx == ir["fx"] and params.ir.fy == ir["fy"] and params.ir.cy == ir["cy"]
    assert params.ir.cx == pytest.approx(511.0 - ir["cx"], abs=1e-12)
    assert (params.ir.k1, params.ir.k2, params.ir.k3) == (ir["k1"], ir["k2"], ir["k3"])
    assert params.ir.p1 == ir["p1"] and params.ir.p2 == -ir["p2"]
    assert params.color.fx == color["fx"] and params.color.cy == color["cy"]
    assert params.color.cx == pytest.approx(1919.0 - color["cx"], abs=1e-12)
    assert params.color.shift_d == color["shift_d"]
    assert params.color.shift_m == -color["shift_m"]
    for term, mx, my in zip(POLY_TERMS, params.color.mx, params.color.my, strict=True):
        odd = int(term[1]) % 2 == 1
        assert mx == (1 if odd else -1) * color[f"mx_{term}"]
        assert my == (-1 if odd else 1) * color[f"my_{term}"]
    CameraParams.from_dict(params.to_dict())  # stores and reloads
    cam.close()


def test_true_view_params_reproduce_libfreenect2_on_the_mirrored_images() -> None:
    """libfreenect2's formulas on the raw (mirrored) grid with the device's parameters
    and the pipeline's on the un-mirrored grid with the converted ones agree."""
    mirrored = raw_params(fake._params(fake.IR_PARAMS, True),
                          fake._params(fake.COLOR_PARAMS, True))
    true = true_view_params(mirrored)
    rows, cols = np.mgrid[0:424:7, 0:512:5].astype(np.float64)
    z = 600.0 + 3.0 * cols + 2.0 * rows  # mm

    # libfreenect2, written out, on the mirrored grid.
    ir, c = mirrored.ir, mirrored.color
    dx, dy = (cols - ir.cx) / ir.fx, (rows - ir.cy) / ir.fy
    r2 = dx * dx + dy * dy
    kr = 1 + ((ir.k3 * r2 + ir.k2) * r2 + ir.k1) * r2
    xd = ir.fx * (dx * kr + ir.p2 * (r2 + 2 * dx * dx) + 2 * ir.p1 * dx * dy) + ir.cx
    yd = ir.fy * (dy * kr + ir.p1 * (r2 + 2 * dy * dy) + 2 * ir.p2 * dx * dy) + ir.cy
    mx, my = (cols - ir.cx) * DEPTH_Q, (rows - ir.cy) * DEPTH_Q

    def poly(coeffs: tuple[float, ...]) -> np.ndarray:
        return sum(k * mx ** int(t[1]) * my ** int(t[3])
                   for t, k in zip(POLY_TERMS, coeffs, strict=True))

    rx = poly(c.mx) / (c.fx * COLOR_Q) - c.shift_m / c.shift_d
    ry = poly(c.my) / COLOR_Q + c.cy
    col = (rx + c.shift_m / z) * c.fx + c.cx

    # The pipeline, on the un-mirrored grid.
    t_cols = 511.0 - cols
    t_xd, t_yd = distort(t_cols, rows, true.ir)
    t_rx, t_ry = rays_at(t_cols, rows, true.ir, true.color)
    t_col = (t_rx + true.color.shift_m / z) * true.color.fx + true.color.cx
    np.testing.assert_allclose(t_xd, 511.0 - xd, atol=1e-9)
    np.testing.assert_allclose(t_yd, yd, atol=1e-9)
    np.testing.assert_allclose(t_col, 1919.0 - col, atol=1e-7)
    np.testing.assert_allclose(t_ry, ry, atol=1e-7)


def test_garbage_params_refused() -> None:
    zeros = raw_params(fake._params(fake.IR_PARAMS, False),
                       fake._params(fake.COLOR_PARAMS, False))
    with pytest.raises(CameraError, match="implausible"):
        fc.check_params(zeros)
    with pytest.raises(CameraError, match="lack a numeric 'k3'"):
        partial = {k: v for k, v in fake.IR_PARAMS.items() if k != "k3"}
        raw_params(fake._params(partial, True), fake._params(fake.COLOR_PARAMS, True))


def test_params_need_an_open_camera(modules: list[Any]) -> None:
    with pytest.raises(CameraError, match="not open"):
        camera(module(modules)).camera_params()


# --- frames ----------------------------------------------------------------------------

def test_burst_copied_before_release_and_unmirrored(modules: list[Any]) -> None:
    mod = module(modules)
    cam = camera(mod)
    cam.open()
    burst = cam.capture_burst(3)
    listener = mod.state.listeners[0]
    assert listener.frame_types == 7  # Color | Ir | Depth
    assert listener.released_maps == 3 and listener.outstanding is None
    assert len(burst) == 3
    for k, frame in enumerate(burst.frames):
        seq = fake.SEQUENCE0 + k
        assert frame.sequence == seq
        assert frame.color_bgr.shape == (1080, 1920, 3) and frame.color_bgr.dtype == np.uint8
        assert frame.depth_mm.shape == (424, 512) and frame.depth_mm.dtype == np.float32
        assert frame.ir.dtype == np.float32
        # The stand-in overwrote its buffers at release: these are the delivered frames.
        np.testing.assert_array_equal(frame.color_bgr, fake.true_color(seq))
        np.testing.assert_array_equal(frame.depth_mm, fake.true_depth(seq))
        np.testing.assert_array_equal(frame.ir, fake.true_ir(seq))
    first = burst.frames[0]
    assert first.color_bgr[5, 10, 0] == 10  # column 10 of the true view, not 1909
    assert first.depth_mm[0, :5].tolist() == [0.0] * 5  # NaN, 0, inf, <0, >4.5 m
    steps = np.diff([f.timestamp for f in burst.frames])
    assert steps.tolist() in ([267, 266], [266, 267], [267, 267], [266, 266])
    assert burst.frames[0].timestamp == fake.TIMESTAMP0  # the depth frame's (colour +3)
    assert cam.last_frame_checks["gaps"] == [] and cam.last_frame_checks["backwards"] == 0
    cam.close()


def test_frames_released_when_the_copy_fails(modules: list[Any]) -> None:
    mod = module(modules, asarray_raises_at=(1,))
    cam = camera(mod)
    cam.open()
    with pytest.raises(CameraError, match="cannot read the Kinect V2 frame"):
        cam.capture_burst(3)
    listener = mod.state.listeners[0]
    assert listener.released_maps == 2 and listener.outstanding is None
    assert len(cam.capture_burst(2)) == 2  # not stuck: the listener still delivers
    cam.close()


def test_frames_released_when_normalisation_fails(modules: list[Any]) -> None:
    mod = module(modules, corrupt_depth_shape_at=(0,))
    cam = camera(mod)
    cam.open()
    with pytest.raises(CameraError, match="unexpected frame"):
        cam.capture_burst(1)
    listener = mod.state.listeners[0]
    assert listener.released_maps == 1 and listener.outstanding is None
    assert cam.capture_burst(1).frames[0].sequence == fake.SEQUENCE0 + 1
    cam.close()


def test_a_missing_release_would_show_as_timeouts(modules: list[Any]) -> None:
    """The stand-in drops frames while a map is held, as libfreenect2 does."""
    mod = module(modules)
    cam = camera(mod)
    cam.open()
    listener = mod.state.listeners[0]
    held = listener.waitForNewFrame(milliseconds=10)
    assert held is not None and listener.waitForNewFrame(milliseconds=10) is None
    assert listener.dropped == 1
    listener.release(held)
    with pytest.raises(AssertionError, match="released"):
        held["depth"].asarray()
    assert listener.waitForNewFrame(milliseconds=10) is not None


def test_a_gap_after_the_first_set_starts_the_burst_at_the_second(modules: list[Any]) -> None:
    """The first set of a burst may be stale (pending in the listener), and the set after
    it dropped while it was copied: the burst then starts one set later, contiguous."""
    from station.burst_checks import check_burst

    mod = module(modules, gaps_at=(1,))
    cam = camera(mod)
    cam.open()
    burst = cam.capture_burst(4)
    s0 = fake.SEQUENCE0
    assert [f.sequence for f in burst.frames] == [s0 + 2, s0 + 3, s0 + 4, s0 + 5]
    assert cam.last_frame_checks["gaps"] == []
    np.testing.assert_array_equal(burst.frames[0].depth_mm, fake.true_depth(s0 + 2))
    assert {r.name: r for r in check_burst(burst, 4, 0.1, 1.0)}["sequence_continuous"].passed
    cam.close()



def test_sequence_gap_preserved_for_the_station_checks(modules: list[Any],
                                                       caplog: pytest.LogCaptureFixture) -> None:
    from station.burst_checks import check_burst

    mod = module(modules, gaps_at=(2,))
    cam = camera(mod)
    cam.open()
    with caplog.at_level(logging.WARNING, logger=fc.__name__):
        burst = cam.capture_burst(4)
    s0 = fake.SEQUENCE0
    assert [f.sequence for f in burst.frames] == [s0, s0 + 1, s0 + 3, s0 + 4]
    assert cam.last_frame_checks["gaps"] == [(s0 + 1, s0 + 3)]
    assert "gaps" in caplog.text
    results = {r.name: r for r in check_burst(burst, 4, 0.1, 1.0)}
    assert not results["sequence_continuous"].passed
    assert results["timestamps_increasing"].passed
    cam.close()


def test_honoured_timeout_is_a_device_timeout(modules: list[Any]) -> None:
    mod = module(modules, timeouts_at=(1,))
    cam = camera(mod)
    cam.open()
    with pytest.raises(DeviceTimeoutError, match="no frame"):
        cam.capture_burst(3)
    assert len(cam.capture_burst(1)) == 1  # a timeout that returned leaves it usable
    cam.close()


def test_hanging_wait_is_bounded_and_close_does_not_hang(modules: list[Any]) -> None:
    mod = module(modules, hang=True)
    cam = camera(mod)
    cam.open()
    t0 = time.monotonic()
    with pytest.raises(DeviceTimeoutError, match="did not return within 0.4 s"):
        cam.capture_burst(2)
    assert time.monotonic() - t0 < 3.0  # frame_timeout_s + margin = 0.4 s
    with pytest.raises(CameraError, match="hung"):
        cam.capture_burst(1)  # unusable until reopened
    t1 = time.monotonic()
    cam.close()
    cam.close()
    assert time.monotonic() - t1 < 3.0
    with pytest.raises(CameraError, match="not open"):
        cam.capture_burst(1)
    device = mod.state.devices[0]
    assert device.counts == {"start": 1, "stop": 1, "close": 1}


def test_late_frames_after_a_hang_are_released_and_reopen_works(modules: list[Any]) -> None:
    mod = module(modules, hang_at=(0,))
    cam = camera(mod)
    cam.open()
    with pytest.raises(DeviceTimeoutError):
        cam.capture_burst(1)
    listener = mod.state.listeners[0]
    mod.state.unblock.set()  # the stuck wait finally returns a frame map...
    deadline = time.monotonic() + 2.0
    while listener.released_maps == 0 and time.monotonic() < deadline:
        time.sleep(0.01)
    assert listener.released_maps == 1 and listener.outstanding is None  # ...released
    cam.close()
    # Reopening gives a working camera: a new device, listener and pipeline.
    cam.open()
    assert len(cam.capture_burst(2)) == 2
    cam.close()
    assert len(mod.state.devices) == 2 and len(mod.state.pipelines_made) == 2
    assert mod.state.violations == []


def test_close_bounded_when_stop_hangs(modules: list[Any]) -> None:
    mod = module(modules, stop_hangs=True)
    cam = camera(mod)
    cam.open()
    t0 = time.monotonic()
    cam.close()  # logs and abandons the stuck stop()
    assert time.monotonic() - t0 < 3.0
    cam.close()
    assert mod.state.devices[0].counts["stop"] == 1


def test_close_idempotent_and_never_raises(modules: list[Any]) -> None:
    mod = module(modules)
    cam = camera(mod)
    cam.close()  # never opened
    cam.open()
    device = mod.state.devices[0]

    def dead() -> None:
        raise RuntimeError("LIBUSB_ERROR_NO_DEVICE")

    device.stop = dead
    cam.close()
    cam.close()
    assert device.counts["close"] == 1
    with pytest.raises(CameraError, match="not open"):
        cam.capture_burst(1)


def test_burst_needs_a_frame(modules: list[Any]) -> None:
    cam = camera(module(modules))
    cam.open()
    with pytest.raises(CameraError, match="at least one frame"):
        cam.capture_burst(0)
    cam.close()


def test_a_failed_start_is_reported_at_the_first_frame_wait(modules: list[Any]) -> None:
    mod = module(modules, start_fails=True)
    cam = camera(mod)
    cam.open()  # start() returned None, as the real binding does: nothing to see yet
    assert mod.state.devices[0].start() is None
    with pytest.raises(CameraError, match="did not start streaming.*USB 3"):
        cam.capture_burst(1)
    cam.close()
    assert mod.state.devices[0].counts["close"] == 1


def test_the_stand_in_returns_what_the_binding_returns(modules: list[Any]) -> None:
    """pylibfreenect2.pyx: start/stop/close return None; the logger API exists."""
    mod = module(modules)
    context = mod.Freenect2()
    assert context.enumerateDevices() == 1
    device = context.openDevice(b"000123", pipeline=mod.CpuPacketPipeline())
    assert (device.start(), device.stop(), device.close()) == (None, None, None)
    assert [lvl.name for lvl in mod.LoggerLevel] == ["NONE", "Error", "Warning", "Info",
                                                     "Debug"]
    assert mod.createConsoleLogger(mod.LoggerLevel.Debug).level() == 4
    with pytest.raises(TypeError):
        mod.setGlobalLogger("not a logger")


@pytest.mark.parametrize(("verbose", "expected", "printed"),
                         [(False, "silenced", 0), (True, "debug", 2)])
def test_libfreenect2_logging_silenced_unless_verbose(
        modules: list[Any], verbose: bool, expected: str, printed: int) -> None:
    from drivers.kinect.library_logging import configure_library_logging

    mod = module(modules)
    assert configure_library_logging(mod, verbose) == expected
    cam = camera(mod)
    with _debug_logging(verbose):
        cam.open()
    cam.close()
    assert len(mod.state.logged) == printed  # enumerate + start lines, or none


def test_load_module_silences_the_library(monkeypatch: pytest.MonkeyPatch,
                                          modules: list[Any]) -> None:
    import sys

    mod = module(modules)
    monkeypatch.setitem(sys.modules, "pylibfreenect2", mod)
    assert fc.load_module() is mod
    assert mod.state.global_logger is None


class _debug_logging:
    """Set the Kinect package's loggers to DEBUG (as -v does) for a block."""

    def __init__(self, on: bool) -> None:
        self._on = on
        self._logger = logging.getLogger("drivers.kinect")
        self._saved = self._logger.level

    def __enter__(self) -> None:
        self._logger.setLevel(logging.DEBUG if self._on else logging.WARNING)

    def __exit__(self, *exc: object) -> None:
        self._logger.setLevel(self._saved)


def test_settings_carry_schema_metadata() -> None:
    docs = {f.name: f.metadata.get("doc") for f in fields(Freenect2Settings)}
    assert all(docs.values()) and set(docs) == {
        "serial", "pipeline", "frame_timeout_s", "watchdog_margin_s"}
    assert Freenect2Settings().pipeline == "auto"


def test_no_thread_left_waiting_after_a_normal_burst(modules: list[Any]) -> None:
    cam = camera(module(modules))
    cam.open()
    cam.capture_burst(3)
    cam.close()

    def waiting() -> list[threading.Thread]:
        return [t for t in threading.enumerate() if t.name.startswith("kinect-")]

    deadline = time.monotonic() + 2.0  # the helper threads end as soon as they return
    while waiting() and time.monotonic() < deadline:
        time.sleep(0.005)
    assert not waiting()


def test_enumeration_failure_is_camera_unavailable(modules: list[Any]) -> None:
    mod = module(modules)

    class BrokenUsb:
        def __init__(self) -> None:
            raise RuntimeError("libusb_init failed")

    mod.Freenect2 = BrokenUsb
    with pytest.raises(CameraUnavailableError, match="libusb_init failed"):
        camera(mod).open()
    assert list_kinects(mod) == []
