"""`station calibrate`: camera intrinsics, iai_kinect2 import, the stored calibrations.

Registered by app.py as `app.add_typer(calibrate_app, name="calibrate")`. The platform
calibration lives in calibrate_platform_cmd.py and joins this group when present.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

from station.cli import exit_codes
from station.cli.common import (
    ConfigOption,
    SetOption,
    SimOption,
    err_console,
    escape,
    expected_errors,
    fail,
    load_station_config,
    print_result_path,
    setup_logging,
)

if TYPE_CHECKING:
    import numpy as np

    from calibration.intrinsics import IntrinsicsResult, PatternSpec
    from station.config import StationConfig

calibrate_app = typer.Typer(
    help="Calibrate the camera (intrinsics, iai_kinect2 import) and list calibrations.",
    no_args_is_help=True,
)

GOOD_RMS_PX = 0.5
USABLE_RMS_PX = 1.0
KINECT_SIZES = {"ir": (512, 424), "color": (1920, 1080)}
MIN_LIVE_VIEWS = 5
_SIM_REFUSAL = (
    "--live --sim cannot calibrate: the simulated scene holds no calibration pattern. "
    "Calibrate from photographs of a printed board with --images DIR, or with a real "
    "camera (--live without --sim)"
)

SerialOption = Annotated[str | None, typer.Option(
    "--serial", help="Camera serial number (as `station doctor` shows it).",
    show_default=False)]


@calibrate_app.command("intrinsics")
def intrinsics(
    images: Annotated[Path | None, typer.Option(
        "--images", help="Folder of views (png/jpg/tiff; 16-bit IR PNGs accepted).",
        show_default=False)] = None,
    live: Annotated[bool, typer.Option("--live", help="Capture the views from the camera.")
                    ] = False,
    sim: SimOption = False,
    camera: Annotated[str | None, typer.Option(
        "--camera", help="Which camera the views are from: ir or color.",
        show_default=False)] = None,
    pattern: Annotated[str, typer.Option(
        "--pattern", help="chessboard, circles (symmetric grid) or acircles (asymmetric).")
    ] = "chessboard",
    columns: Annotated[int, typer.Option(
        "--columns", help="Inner corners (chessboard) or circles along a row.")] = 9,
    rows: Annotated[int, typer.Option(
        "--rows", help="Inner corners (chessboard) or circles along a column.")] = 6,
    spacing: Annotated[float, typer.Option(
        "--spacing", help="Square side or circle spacing, metres.")] = 0.025,
    views: Annotated[int, typer.Option(
        "--views", min=5, max=200, help="With --live: views to collect.")] = 20,
    serial: SerialOption = None,
    force: Annotated[bool, typer.Option(
        "--force", help=f"Save even when the RMS error is {USABLE_RMS_PX} px or more.")
    ] = False,
    config: ConfigOption = None,
    set_: SetOption = None,
    verbose: Annotated[bool, typer.Option("--verbose", "-v")] = False,
) -> None:
    """Calibrate the IR or colour camera from views of a printed pattern.

    The saved calibration file's path is the last line of stdout.
    """
    setup_logging(verbose)
    with expected_errors():
        if (images is None) == (not live):
            fail("give either --images DIR or --live", exit_codes.BAD_INPUT)
        if sim and not live:
            fail("--sim goes with --live only; --images needs no device", exit_codes.BAD_INPUT)
        if live and sim:
            fail(_SIM_REFUSAL, exit_codes.BAD_INPUT)
        if camera not in KINECT_SIZES:
            fail(f"--camera ir|color is required (got {camera!r})", exit_codes.BAD_INPUT)
        if images is not None and not serial:
            fail("--images needs --serial: the calibration is stored per camera serial",
                 exit_codes.BAD_INPUT)
        from calibration.intrinsics import PatternSpec

        spec = PatternSpec(kind=pattern, columns=columns, rows=rows, spacing_m=spacing)
        cfg = load_station_config(config, set_)
        if images is not None:
            assert serial is not None
            result, names, source = _from_folder(images, spec, camera)
        else:
            result, names, serial, source = _from_camera(cfg, camera, spec, views, serial)
        _show_result(result, camera, serial, names)
        if result.rms_px >= USABLE_RMS_PX and not force:
            fail(f"not saved: RMS reprojection error {result.rms_px:.2f} px is "
                 f"{USABLE_RMS_PX} px or more; capture new views (or pass --force)",
                 exit_codes.QUALITY)
        from calibration.intrinsics import intrinsics_payload
        from calibration.store import save_calibration

        payload = intrinsics_payload(result)
        payload.update(source)
        kind = f"intrinsics_{camera}"
        path = save_calibration(cfg.calibration.root_path(), serial, kind, payload)
        err_console.print(f"saved {kind} of camera {serial}")
    print_result_path(path)


@calibrate_app.command("import-iai")
def import_iai(
    directory: Annotated[Path, typer.Argument(
        help="Folder holding calib_color.yaml, calib_ir.yaml (and calib_pose.yaml, "
             "calib_depth.yaml).", show_default=False)],
    serial: SerialOption = None,
    config: ConfigOption = None,
    set_: SetOption = None,
    verbose: Annotated[bool, typer.Option("--verbose", "-v")] = False,
) -> None:
    """Import an iai_kinect2 calibration (kinect2_calibration's YAML files).

    The camera's calibration folder is the last line of stdout.
    """
    from rich.table import Table

    setup_logging(verbose)
    with expected_errors():
        if not serial:
            fail("--serial is required: the calibration is stored per camera serial",
                 exit_codes.BAD_INPUT)
        from calibration.iai_import import import_iai_calibration
        from calibration.store import calibration_dir, load_calibration

        cfg = load_station_config(config, set_)
        root = cfg.calibration.root_path()
        saved = import_iai_calibration(root, serial, directory)
        table = Table(title=f"imported from {directory} for camera {serial}",
                      title_justify="left")
        for column in ("kind", "key numbers", "saved as"):
            table.add_column(column, overflow="fold")
        for kind, path in saved.items():
            record = load_calibration(root, serial, kind)
            numbers = summarise(kind, record.payload) if record else ""
            table.add_row(kind, numbers, str(path))
        err_console.print(table)
        missing = [k for k in ("ir_to_color", "depth_offset") if k not in saved]
        if missing:
            err_console.print(f"not in the folder (kept as before): {', '.join(missing)}")
    print_result_path(calibration_dir(root, serial))


@calibrate_app.command("list")
def list_(
    config: ConfigOption = None,
    set_: SetOption = None,
) -> None:
    """List the stored calibrations: camera, kind, date, key numbers."""
    from rich.console import Console
    from rich.table import Table

    from calibration.store import scan_calibrations

    with expected_errors():
        cfg = load_station_config(config, set_)
        root = cfg.calibration.root_path()
        if not root.is_dir():
            err_console.print(f"no calibrations yet: {escape(str(root))} does not exist")
            return
        records, problems = scan_calibrations(root)
    for problem in problems:
        err_console.print(f"[bold red]damaged:[/] {escape(str(problem))}", soft_wrap=True)
    if not records:
        err_console.print(f"no calibrations under {escape(str(root))}")
        return
    table = Table(title=f"calibrations under {root} (<camera>/<kind>.json)",
                  title_justify="left")
    for column in ("camera", "kind", "created (UTC)", "key numbers"):
        table.add_column(column, overflow="fold")
    for r in records:
        created = r.created_utc[:16].replace("T", " ")
        table.add_row(r.serial, r.kind, created, summarise(r.kind, r.payload))
    Console().print(table)


def summarise(kind: str, payload: dict[str, Any]) -> str:
    """The few numbers that identify a calibration at a glance."""
    try:
        if kind.startswith("intrinsics_"):
            d = payload["distortion_coefficients"]
            text = (f"fx {payload['fx']:.1f} fy {payload['fy']:.1f} cx {payload['cx']:.1f} "
                    f"cy {payload['cy']:.1f} k1 {d[0]:+.3f}")
            rms = payload.get("rms_reprojection_px")
            text += f", RMS {rms:.2f} px" if isinstance(rms, (int, float)) else ""
            return text + (f" ({payload['source']})" if payload.get("source") == "iai_kinect2"
                           else "")
        if kind == "ir_to_color":
            import numpy as np

            t = np.asarray(payload["translation_m"], dtype=float) * 1000.0
            r = np.asarray(payload["rotation"], dtype=float)
            angle = np.degrees(np.arccos(np.clip((np.trace(r) - 1.0) / 2.0, -1.0, 1.0)))
            return f"t ({t[0]:.1f}, {t[1]:.1f}, {t[2]:.1f}) mm, rotation {angle:.2f} deg"
        if kind == "depth_offset":
            return f"depth shift {payload['depth_shift_mm']:+.1f} mm"
    except (KeyError, TypeError, ValueError, IndexError):
        return "(payload not understood)"
    scalars = [f"{k} {v:.4g}" for k, v in payload.items()
               if isinstance(v, (int, float)) and not isinstance(v, bool)]
    return ", ".join(scalars[:4])


def _from_folder(
    directory: Path, spec: PatternSpec, which: str
) -> tuple[IntrinsicsResult, list[str], dict[str, Any]]:
    from calibration.image_folder import load_grey_images
    from calibration.intrinsics import calibrate

    with err_console.status(f"reading {directory}"):
        files, grey = load_grey_images(directory)
    other = "color" if which == "ir" else "ir"
    if (grey[0].shape[1], grey[0].shape[0]) == KINECT_SIZES[other]:
        # The other Kinect camera's exact size: certainly a wrong --camera.
        w, h = KINECT_SIZES[other]
        fail(f"{files[0].name} is {w}x{h}, a Kinect V2 {other} image: use --camera {other}",
             exit_codes.BAD_INPUT)
    with err_console.status(f"finding the {spec.describe()} in {len(files)} images"):
        result = calibrate(grey, spec)
    names = [f.name for f in files]
    source = {"image_folder": str(directory),
              "images_used": [names[i] for i in result.used_indices]}
    return result, names, source


def _from_camera(
    cfg: StationConfig, which: str, spec: PatternSpec, n_views: int, serial: str | None
) -> tuple[IntrinsicsResult, list[str], str, dict[str, Any]]:
    from calibration.intrinsics import calibrate
    from station.device_wiring import real_camera
    from station.live_capture import collect_views

    camera = real_camera(cfg)
    identity = camera.open()
    try:
        if serial and serial != identity.serial:
            fail(f"--serial {serial} does not match the camera's serial {identity.serial}",
                 exit_codes.BAD_INPUT)
        err_console.print(f"move the {spec.describe()} through the {which} camera's view: "
                          f"near, far, tilted, and into the corners")
        grabbed = [0]
        with err_console.status("collecting views") as status:
            def progress(kept: int, n_grabbed: int, found: bool) -> None:
                grabbed[0] = n_grabbed
                seen = "pattern seen" if found else "no pattern"
                status.update(f"{kept}/{n_views} views kept, {n_grabbed} frames ({seen})")

            frames: list[np.ndarray] = collect_views(camera, n_views, which, spec,
                                                     progress=progress)
    finally:
        camera.close()
    if len(frames) < MIN_LIVE_VIEWS:
        fail(f"only {len(frames)} distinct views of the {spec.describe()} in {grabbed[0]} "
             f"frames: check the pattern options and move the board more slowly",
             exit_codes.BAD_INPUT)
    result = calibrate(frames, spec)
    names = [f"view {i + 1}" for i in range(len(frames))]
    return result, names, identity.serial, {"live_device": identity.model}


def _verdict(rms: float) -> str:
    if rms < GOOD_RMS_PX:
        return "[green]good[/]"
    if rms < USABLE_RMS_PX:
        return "[yellow]usable[/] (recapture for better)"
    return "[red]redo[/]: capture new views"


def _show_result(
    result: IntrinsicsResult, which: str, serial: str, names: list[str]
) -> None:
    from rich.table import Table

    w, h = result.image_size
    table = Table(title=f"{which} intrinsics of camera {serial}", title_justify="left",
                  show_header=False)
    table.add_column("what")
    table.add_column("value", overflow="fold")
    sd = result.std_fx_fy_cx_cy
    table.add_row("views used", f"{result.n_views} of {result.n_images} images "
                                f"({result.pattern.describe()})")
    table.add_row("image size", f"{w} x {h}")
    table.add_row("fx, fy", f"{result.fx:.2f} ± {sd[0]:.2f}, {result.fy:.2f} ± {sd[1]:.2f} px")
    table.add_row("cx, cy", f"{result.cx:.2f} ± {sd[2]:.2f}, {result.cy:.2f} ± {sd[3]:.2f} px")
    k1, k2, p1, p2, k3 = (float(v) for v in result.dist_coeffs[:5])
    table.add_row("k1, k2, k3", f"{k1:+.4f}, {k2:+.4f}, {k3:+.4f}")
    table.add_row("p1, p2", f"{p1:+.5f}, {p2:+.5f}")
    table.add_row("RMS reprojection", f"{result.rms_px:.3f} px: {_verdict(result.rms_px)}")
    worst = sorted(zip(result.per_view_rms_px, result.used_indices, strict=True),
                   reverse=True)[:3]
    table.add_row("worst views", ", ".join(f"{names[i]} {e:.2f} px" for e, i in worst))
    err_console.print(table)
    if (w, h) != KINECT_SIZES[which]:
        kw, kh = KINECT_SIZES[which]
        err_console.print(f"[yellow]note:[/] the images are {w}x{h}; a Kinect V2 {which} "
                          f"image is {kw}x{kh}; check --camera")


# The platform calibration joins this group when its module exists; a module that exists
# but fails to import is reported, not hidden (and does not take the whole CLI down).
try:
    from station.cli.calibrate_platform_cmd import platform as _platform
except ImportError as _exc:
    if not (isinstance(_exc, ModuleNotFoundError)
            and _exc.name == "station.cli.calibrate_platform_cmd"):
        logging.getLogger(__name__).warning(
            "`station calibrate platform` is unavailable: %s", _exc)
else:
    calibrate_app.command("platform")(_platform)
