"""Kinect V2 camera parameter sets, as libfreenect2 reports them.

The parameters apply to the un-mirrored images that `drivers.kinect.frames.normalise_raw`
produces (columns already flipped to the true view).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields
from typing import Any

DEPTH_Q = 0.01  # libfreenect2 registration constants
COLOR_Q = 0.002199

IR_WIDTH, IR_HEIGHT = 512, 424
COLOR_WIDTH, COLOR_HEIGHT = 1920, 1080

POLY_TERMS = ("x3y0", "x0y3", "x2y1", "x1y2", "x2y0", "x0y2", "x1y1", "x1y0", "x0y1", "x0y0")


@dataclass(frozen=True)
class IrParams:
    """Depth (IR) camera intrinsics and Brown distortion, pixels."""

    fx: float = 365.456
    fy: float = 365.456
    cx: float = 254.878
    cy: float = 205.395
    k1: float = 0.0905474
    k2: float = -0.26819
    k3: float = 0.0950862
    p1: float = 0.0
    p2: float = 0.0


@dataclass(frozen=True)
class ColorParams:
    """Colour camera parameters of libfreenect2's reverse-engineered registration model.

    `mx` and `my` hold the ten polynomial coefficients in the order of `POLY_TERMS`
    (mx_x3y0 ... mx_x0y0). They are not a pinhole extrinsic.
    """

    fx: float
    fy: float
    cx: float
    cy: float
    shift_d: float
    shift_m: float
    mx: tuple[float, ...]
    my: tuple[float, ...]

    def __post_init__(self) -> None:
        if len(self.mx) != len(POLY_TERMS) or len(self.my) != len(POLY_TERMS):
            raise ValueError(f"colour polynomial needs {len(POLY_TERMS)} mx and my terms")


@dataclass(frozen=True)
class CameraParams:
    ir: IrParams
    color: ColorParams

    def to_dict(self) -> dict[str, Any]:
        color = asdict(self.color)
        color["mx"] = dict(zip(POLY_TERMS, self.color.mx, strict=True))
        color["my"] = dict(zip(POLY_TERMS, self.color.my, strict=True))
        return {"ir": asdict(self.ir), "color": color}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> CameraParams:
        ir_names = {f.name for f in fields(IrParams)}
        ir = IrParams(**{k: float(v) for k, v in data["ir"].items() if k in ir_names})
        c = data["color"]
        color = ColorParams(
            fx=float(c["fx"]),
            fy=float(c["fy"]),
            cx=float(c["cx"]),
            cy=float(c["cy"]),
            shift_d=float(c["shift_d"]),
            shift_m=float(c["shift_m"]),
            mx=tuple(float(c["mx"][t]) for t in POLY_TERMS),
            my=tuple(float(c["my"][t]) for t in POLY_TERMS),
        )
        return cls(ir=ir, color=color)


def color_params_for_pinhole(
    ir: IrParams,
    fx: float = 1081.37,
    cx: float = 959.5,
    cy: float = 539.5,
    baseline_mm: float = 52.0,
    shift_d: float = 863.0,
) -> ColorParams:
    """Registration coefficients of an ideal colour pinhole beside the IR camera.

    The colour camera has the IR camera's orientation and sits `baseline_mm` along -x of
    the IR frame (shift_m = baseline). With these coefficients libfreenect2's mapping is
    exact for that camera:
        col = fx * (X + baseline) / Z + cx,   row = fx * Y / Z + cy
    where (X, Y, Z) is the point in the IR frame and X/Z = (c + 0.5 - ir.cx) / ir.fx.
    The simulator uses this to build a colour camera the registration model describes.
    """
    mx = [0.0] * len(POLY_TERMS)
    my = [0.0] * len(POLY_TERMS)
    mx[POLY_TERMS.index("x1y0")] = COLOR_Q * fx / (DEPTH_Q * ir.fx)
    mx[POLY_TERMS.index("x0y0")] = COLOR_Q * fx * (0.5 / ir.fx + baseline_mm / shift_d)
    my[POLY_TERMS.index("x0y1")] = COLOR_Q * fx / (DEPTH_Q * ir.fy)
    my[POLY_TERMS.index("x0y0")] = COLOR_Q * fx * 0.5 / ir.fy
    return ColorParams(
        fx=fx, fy=fx, cx=cx, cy=cy, shift_d=shift_d, shift_m=baseline_mm, mx=tuple(mx), my=tuple(my)
    )


def default_camera_params() -> CameraParams:
    """Factory-style parameters of a typical unit (kinect-v2 notes)."""
    ir = IrParams()
    return CameraParams(ir=ir, color=color_params_for_pinhole(ir))
