"""Parameter sets the Kinect pipeline tests share: the factory IR values of kinect-v2.md
and a second unit with tangential distortion."""

from geometry.kinect_params import IrParams

FACTORY_IR = IrParams()
SECOND_IR = IrParams(
    fx=366.4, fy=365.1, cx=258.3, cy=203.7, k1=0.0921, k2=-0.2713, k3=0.0987, p1=0.0013,
    p2=-0.0009,
)
