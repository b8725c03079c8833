"""The simulated Kinect V2, its noise, the orchard scene and mesh scenes.

The libfreenect2 formulas (undistortion, back-projection, depth-to-colour mapping) are
re-implemented here from the Kinect notes, independently of the code under test.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np
import pytest

from drivers.errors import CameraError, DeviceError
from drivers.protocols import Camera
from drivers.sim import kinect_sim
from drivers.sim.errors import SceneError
from drivers.sim.kinect_sim import SimFaults, SimKinectSettings, SimulatedKinect
from drivers.sim.mesh_scene import load_mesh_scene
from drivers.sim.orchard_scene import build_orchard_scene, sphere_mesh
from drivers.sim.rig import RigMechanics, SimRig
from drivers.sim.scene_model import ScenePart, SimScene
from drivers.sim.tof_noise import ToFNoiseSettings
from geometry.kinect_params import ColorParams, IrParams
from geometry.station_pose import view0_camera_pose

CAMERA_AT = (0.0, -2.0, 0.9)  # view-0 camera, looking +y


# --- libfreenect2's formulas, written again for the tests -------------------------------

def undistorted_depth(depth: np.ndarray, ir: IrParams) -> np.ndarray:
    rows, cols = np.mgrid[0:424, 0:512].astype(float)
    dx, dy = (cols - ir.cx) / ir.fx, (rows - ir.cy) / ir.fy
    r2 = dx * dx + dy * dy
    kr = 1 + ((ir.k3 * r2 + ir.k2) * r2 + ir.k1) * r2
    xd = ir.fx * (dx * kr + ir.p2 * (r2 + 2 * dx * dx) + 2 * ir.p1 * dx * dy) + ir.cx
    yd = ir.fy * (dy * kr + ir.p1 * (r2 + 2 * dy * dy) + 2 * ir.p2 * dx * dy) + ir.cy
    ix, iy = np.floor(xd + 0.5).astype(int), np.floor(yd + 0.5).astype(int)
    inside = (ix >= 0) & (ix < 512) & (iy >= 0) & (iy < 424)
    out = np.zeros((424, 512), dtype=np.float32)
    out[inside] = depth[iy[inside], ix[inside]]
    return out


def camera_points(und: np.ndarray, ir: IrParams) -> tuple[np.ndarray, np.ndarray]:
    """Points (N, 3) in metres of the valid undistorted pixels, and those pixels (N, 2)."""
    r, c = np.nonzero(und > 1.0)
    z = und[r, c].astype(float) / 1000.0
    pts = np.stack([(c + 0.5 - ir.cx) * z / ir.fx, (r + 0.5 - ir.cy) * z / ir.fy, z], axis=1)
    return pts, np.stack([c, r], axis=1)


def to_station(pts: np.ndarray, pose: np.ndarray) -> np.ndarray:
    return pts @ pose[:3, :3].T + pose[:3, 3]


def colour_pixel(
    x: np.ndarray, y: np.ndarray, z_mm: np.ndarray, ir: IrParams, color: ColorParams
) -> tuple[np.ndarray, np.ndarray]:
    mx, my = (x - ir.cx) * 0.01, (y - ir.cy) * 0.01
    terms = [mx**3, my**3, mx**2 * my, my**2 * mx, mx**2, my**2, mx * my, mx, my, np.ones_like(mx)]
    wx = sum(c * t for c, t in zip(color.mx, terms, strict=True))
    wy = sum(c * t for c, t in zip(color.my, terms, strict=True))
    rx = wx / (color.fx * 0.002199) - color.shift_m / color.shift_d
    ry = wy / 0.002199 + color.cy
    col = np.round((rx + color.shift_m / z_mm) * color.fx + color.cx).astype(int)
    return col, np.round(ry).astype(int)


# --- scenes and cameras -----------------------------------------------------------------

def quad(name: str, centre, u, v, albedo=(0.5, 0.5, 0.5)) -> ScenePart:
    c, u, v = (np.asarray(a, dtype=float) for a in (centre, u, v))
    verts = np.stack([c - u - v, c + u - v, c + u + v, c - u + v])
    tris = np.array([[0, 1, 2], [0, 2, 3]], dtype=np.int32)
    return ScenePart(name, "mesh", verts, tris, albedo, 0.5)


def wall(distance: float, tilt_deg: float = 0.0, albedo=(0.5, 0.5, 0.5)) -> ScenePart:
    """A plane `distance` ahead of the view-0 camera, turned by `tilt_deg` about z."""
    t = math.radians(tilt_deg)
    centre = (0.0, CAMERA_AT[1] + distance, CAMERA_AT[2])
    return quad("wall", centre, (6 * math.cos(t), 6 * math.sin(t), 0.0), (0, 0, 4.0), albedo)


def ball(name: str, centre, radius: float, albedo=(0.9, 0.1, 0.1)) -> ScenePart:
    v, t = sphere_mesh(np.asarray(centre, dtype=float), radius)
    return ScenePart(name, "ball", v, t, albedo, 0.8)


def make_rig(motor_deg: float = 0.0) -> SimRig:
    rig = SimRig(RigMechanics(0.0, 0.0, (0.0, 0.0)), view0_camera_pose(CAMERA_AT, 0.0))
    rig.set_motor(motor_deg, False)
    return rig


def exact(**kw) -> SimKinectSettings:
    """No noise at all: only the camera model is left."""
    base = dict(seed=1, pace_frames=False, depth_noise_mm=(0.0, 0.0),
                tof=ToFNoiseSettings.noiseless(), color_noise_levels=0)
    return SimKinectSettings(**{**base, **kw})


def capture(scene: SimScene, settings: SimKinectSettings, n: int = 1, motor_deg: float = 0.0):
    rig = make_rig(motor_deg)
    cam = SimulatedKinect(scene, rig, settings)
    cam.open()
    try:
        return cam.capture_burst(n), rig.camera_pose()
    finally:
        cam.close()


# --- frames -----------------------------------------------------------------------------

def test_frames_are_normalised_kinect_frames() -> None:
    cam = SimulatedKinect(SimScene((wall(1.5),)), make_rig(), SimKinectSettings(pace_frames=False))
    assert isinstance(cam, Camera)
    ident = cam.open()
    assert (ident.kind, ident.model, ident.serial) == ("kinect-v2", "Kinect V2 (simulated)",
                                                       "SIM0000001")
    assert ident.simulated and ident.firmware.startswith("sim-")
    burst = cam.capture_burst(4)
    cam.close()
    cam.close()  # twice is fine
    assert len(burst) == 4
    for f in burst.frames:
        assert f.color_bgr.shape == (1080, 1920, 3) and f.color_bgr.dtype == np.uint8
        assert f.depth_mm.shape == (424, 512) and f.depth_mm.dtype == np.float32
        assert f.ir.shape == (424, 512) and f.ir.dtype == np.float32
        assert f.color_bgr.flags["C_CONTIGUOUS"]
    seq = [f.sequence for f in burst.frames]
    assert np.all(np.diff(seq) == 1)
    steps = np.diff([f.timestamp for f in burst.frames])
    assert np.all((steps >= 266) & (steps <= 267))


def test_flat_wall_gives_its_distance_within_the_noise() -> None:
    burst, _ = capture(SimScene((wall(1.5),)), SimKinectSettings(seed=3, pace_frames=False), n=3)
    depth = np.stack([f.depth_mm for f in burst.frames])
    valid = depth > 0
    assert valid.mean() > 0.97  # a small random dropout only
    # z along the optical axis, not the range: the same at every pixel of a frontal wall.
    assert abs(depth[valid].mean() - 1500.0) < 0.1
    # Near the optical axis the incidence is frontal: sigma is the setting at 1.5 m.
    sigma_expected = 1.0 + (2.0 - 1.0) * (1.5 - 0.5) / 4.0
    centre = depth[:, 162:262, 205:305]
    assert centre[centre > 0].std() == pytest.approx(sigma_expected, rel=0.05)
    # Off axis the wall is seen obliquely and the noise grows.
    corner = depth[:, :60, :60]
    assert corner[corner > 0].std() > 1.1 * sigma_expected


def test_back_projection_recovers_a_tilted_plane() -> None:
    part = wall(1.5, tilt_deg=40.0)
    burst, pose = capture(SimScene((part,)), exact())
    params = kinect_sim.SimKinectSettings().params
    pts, _ = camera_points(undistorted_depth(burst.frames[0].depth_mm, params.ir), params.ir)
    assert len(pts) > 0.9 * 424 * 512
    p = to_station(pts, pose)
    v = part.vertices
    n = np.cross(v[1] - v[0], v[3] - v[0])
    n /= np.linalg.norm(n)
    off_plane = np.abs((p - v[0]) @ n)
    # Nearest-neighbour undistortion moves a ray by up to half a raw pixel.
    assert np.percentile(off_plane, 99) < 0.003
    assert off_plane.max() < 0.006


def _fit_sphere(p: np.ndarray) -> tuple[np.ndarray, float]:
    a = np.column_stack([2 * p, np.ones(len(p))])
    sol, *_ = np.linalg.lstsq(a, (p**2).sum(axis=1), rcond=None)
    return sol[:3], float(np.sqrt(sol[3] + sol[:3] @ sol[:3]))


def test_a_sphere_near_the_frame_corner_projects_as_libfreenect2_says() -> None:
    # Camera frame (1.2, 0.9, 2.0): far off-axis, where the Brown distortion is ~7 pixels.
    centre, radius = np.array([1.2, 0.0, 0.0]), 0.12
    scene = SimScene((wall(3.5), ball("b", centre, radius)))
    burst, pose = capture(scene, exact())
    ir = SimKinectSettings().params.ir
    depth = burst.frames[0].depth_mm
    pts, _ = camera_points(undistorted_depth(depth, ir), ir)
    near = pts[pts[:, 2] < 3.0]
    assert len(near) > 500
    c, r = _fit_sphere(to_station(near, pose))
    assert np.linalg.norm(c - centre) < 0.003
    assert r == pytest.approx(radius, abs=0.003)
    # Ignoring the distortion would miss by centimetres: the test can tell.
    naive, _ = camera_points(depth, ir)
    c_naive, _ = _fit_sphere(to_station(naive[naive[:, 2] < 3.0], pose))
    assert np.linalg.norm(c_naive - centre) > 0.015


def test_colour_is_where_the_registration_formula_maps_depth() -> None:
    red, grey = (0.9, 0.1, 0.1), (0.5, 0.5, 0.5)
    # Camera frame (-0.5, -0.3, 1.8) and a wall at 2.5 m: two depths, so the parallax
    # term (shift_m / z) matters.
    scene = SimScene((wall(2.5, albedo=grey), ball("red", (-0.5, -0.2, 1.2), 0.1, red)))
    burst, _ = capture(scene, exact())
    params = SimKinectSettings().params
    frame = burst.frames[0]
    und = undistorted_depth(frame.depth_mm, params.ir)
    on_ball = (und > 0) & (und < 2200)
    # Interior pixels only: the silhouette itself may round to either side.
    from scipy.ndimage import binary_erosion

    inner = binary_erosion(on_ball, iterations=3)
    wall_px = binary_erosion(und > 2400, iterations=3)
    for mask, want_red in ((inner, True), (wall_px, False)):
        r, c = np.nonzero(mask)
        col, row = colour_pixel(c.astype(float), r.astype(float), und[r, c], params.ir,
                                params.color)
        ok = (col >= 0) & (col < 1920) & (row >= 0) & (row < 1080)
        bgr = frame.color_bgr[row[ok], col[ok]].astype(int)
        is_red = (bgr[:, 2] > bgr[:, 1] + 60) & (bgr[:, 2] > bgr[:, 0] + 60)
        assert ok.sum() > 200
        if want_red:
            assert is_red.mean() > 0.99
        else:
            # Wall pixels hidden from the colour camera by the ball (baseline) are few.
            assert is_red.mean() < 0.02


def test_noise_is_independent_per_frame_and_reproducible_from_the_seed() -> None:
    scene = SimScene((wall(2.0, tilt_deg=20.0), ball("b", (0.3, 0.0, 1.0), 0.15)))
    a, _ = capture(scene, SimKinectSettings(seed=11, pace_frames=False), n=2)
    b, _ = capture(scene, SimKinectSettings(seed=11, pace_frames=False), n=2)
    c, _ = capture(scene, SimKinectSettings(seed=12, pace_frames=False), n=1)
    for fa, fb in zip(a.frames, b.frames, strict=True):
        np.testing.assert_array_equal(fa.depth_mm, fb.depth_mm)
        np.testing.assert_array_equal(fa.color_bgr, fb.color_bgr)
        np.testing.assert_array_equal(fa.ir, fb.ir)
    f0, f1 = a.frames
    both = (f0.depth_mm > 0) & (f1.depth_mm > 0)
    assert np.mean(f0.depth_mm[both] != f1.depth_mm[both]) > 0.99
    assert np.mean(f0.color_bgr != f1.color_bgr) > 0.5
    assert not np.array_equal(f0.depth_mm, c.frames[0].depth_mm)
    # The mean is the clean render: frame differences are zero-mean noise.
    assert abs(float(np.mean(f0.depth_mm[both] - f1.depth_mm[both]))) < 0.2


def test_flying_pixels_and_dropouts_appear_at_edges_and_grazing_angles() -> None:
    settings = SimKinectSettings(seed=5, pace_frames=False)
    scene = SimScene((wall(3.0), ball("b", (0.0, 0.0, 0.9), 0.25)))
    burst, _ = capture(scene, settings, n=1)
    d = burst.frames[0].depth_mm
    # Depths well between the ball's front (1.75 m) and the wall (3.0 m): mixed pixels.
    between = (d > 2400) & (d < 2900)
    assert 20 < between.sum() < 2000
    clean, _ = capture(scene, exact(), n=1)
    assert not ((clean.frames[0].depth_mm > 2400) & (clean.frames[0].depth_mm < 2900)).any()
    # A floor seen at grazing incidence loses most of its far pixels.
    floor = quad("floor", (0, 1.0, 0.0), (6, 0, 0), (0, 6, 0))
    g, _ = capture(SimScene((floor,)), settings)
    gd = g.frames[0].depth_mm
    assert (gd[-40:] > 0).mean() > 0.9  # steep, near: kept
    ray_rows = gd[212:235]  # just below the horizon: beyond 80 deg from the normal
    assert (ray_rows > 0).mean() < 0.3


def test_raw_frames_are_mirrored_and_ir_is_dark_without_return(monkeypatch) -> None:
    raws = []
    real = kinect_sim.normalise_raw

    def spy(raw):
        raws.append(raw)
        return real(raw)

    monkeypatch.setattr(kinect_sim, "normalise_raw", spy)
    # A ball to the camera's right (+x) and nothing else: sky everywhere else.
    burst, _ = capture(SimScene((ball("b", (0.6, 0.0, 0.9), 0.15),)), exact())
    frame, raw = burst.frames[0], raws[0]
    cols_true = np.nonzero(frame.depth_mm > 0)[1]
    cols_raw = np.nonzero(raw.depth_mm > 0)[1]
    assert cols_true.min() > 300  # true view: right half
    assert cols_raw.max() < 212  # raw: mirrored to the left half
    np.testing.assert_array_equal(raw.depth_mm[:, ::-1], frame.depth_mm)
    assert raw.color_bgrx.shape == (1080, 1920, 4)
    assert np.all(frame.ir[frame.depth_mm > 0] > 0)
    assert np.all(frame.ir[frame.depth_mm == 0] == 0)


def test_capture_errors_and_faults() -> None:
    rig = make_rig()
    scene = SimScene((wall(2.0), ball("b", (0.0, -0.5, 0.9), 0.2)))
    cam = SimulatedKinect(scene, rig, SimKinectSettings(pace_frames=False))
    with pytest.raises(CameraError, match="not open"):
        cam.capture_burst(1)
    with pytest.raises(CameraError, match="not open"):
        cam.camera_params()
    cam.open()
    with pytest.raises(CameraError, match="at least one"):
        cam.capture_burst(0)
    rig.set_motor(10.0, True)
    with pytest.raises(CameraError, match="moving"):
        cam.capture_burst(1)
    rig.set_motor(10.0, False)
    cam.inject_faults(SimFaults(drop_frames=(2,), blank_color_frames=(1,), bursts=1))
    b = cam.capture_burst(4)
    seq = [f.sequence for f in b.frames]
    assert np.diff(seq).tolist() == [1, 2, 1]
    assert b.frames[1].color_bgr.max() == 0
    assert b.frames[0].color_bgr.std() > 2.0
    ok = cam.capture_burst(3)  # the fault was for one burst only
    assert np.diff([f.sequence for f in ok.frames]).tolist() == [1, 1]
    assert all(f.color_bgr.std() > 2.0 for f in ok.frames)
    cam.close()


def test_frames_are_paced_to_the_frame_rate() -> None:
    cam = SimulatedKinect(SimScene((wall(2.0),)), make_rig(),
                          SimKinectSettings(frame_rate_hz=30.0, pace_frames=True))
    cam.open()
    cam.capture_burst(1)  # render the pose first
    start = time.monotonic()
    cam.capture_burst(4)
    assert time.monotonic() - start >= 3 / 30.0 - 0.005
    cam.close()


# --- the orchard scene ------------------------------------------------------------------

@pytest.mark.parametrize("tree_id", [1, 2])
def test_orchard_balls_are_seen_from_both_views(tree_id: int) -> None:
    scene = build_orchard_scene(tree_id)
    truth = scene.ground_truth()
    centres = np.array([b["centre"] for b in truth["balls"]])
    radius = truth["balls"][0]["radius"]
    ir = SimKinectSettings().params.ir
    cam = SimulatedKinect(scene, make_rig(), exact())
    cam.open()
    for motor in (0.0, 180.0):
        cam.rig.set_motor(motor, False)
        depth = cam.capture_burst(1).frames[0].depth_mm
        pts, _ = camera_points(undistorted_depth(depth, ir), ir)
        p = to_station(pts, cam.rig.camera_pose())
        for c in centres:
            on_ball = np.abs(np.linalg.norm(p - c, axis=1) - radius) < 0.005
            # A whole hemisphere at about 2 m is ~600 pixels.
            assert on_ball.sum() > 300, (motor, c)
    cam.close()


def test_orchard_scene_layout_and_ground_truth() -> None:
    scene = build_orchard_scene(4, ball_radius=0.07)
    kinds = [p.kind for p in scene.parts]
    assert kinds.count("tree") == 1 and kinds.count("neighbour") == 2
    assert kinds.count("ball") == 3 and kinds.count("stand") == 3 and kinds.count("ground") == 1
    for p in scene.parts:
        assert p.triangles.max() < len(p.vertices)
        if p.triangle_albedo is not None:
            assert p.triangle_albedo.shape == (len(p.triangles), 3)
    neighbours = [p for p in scene.parts if p.kind == "neighbour"]
    xs = sorted(float(np.median(p.vertices[:, 0])) for p in neighbours)
    assert xs[0] == pytest.approx(-1.5, abs=0.3) and xs[1] == pytest.approx(1.5, abs=0.3)

    truth = json.loads(json.dumps(scene.ground_truth()))
    assert truth["schema_version"] == 1 and truth["tree_id"] == 4
    assert {"branches", "pruning_points", "balls", "root_radius", "height"} <= set(truth)
    assert 3 <= len(truth["pruning_points"]) <= 4
    c = np.array([b["centre"] for b in truth["balls"]])
    assert all(b["radius"] == 0.07 for b in truth["balls"])
    rho = np.hypot(c[:, 0], c[:, 1])
    assert np.all((rho >= 0.8) & (rho <= 1.1)) and np.all((c[:, 2] >= 0.5) & (c[:, 2] <= 1.1))
    assert np.all(np.abs(c[:, :2]) < 1.2)
    assert np.all(np.abs(c[:, 0]) > np.abs(c[:, 1]))  # on the +-x sides
    sides = np.sort([np.linalg.norm(c[i] - c[j]) for i, j in ((0, 1), (1, 2), (0, 2))])
    assert np.diff(sides).min() >= 0.1  # clearly scalene
    # Same id, same scene.
    again = build_orchard_scene(4, ball_radius=0.07).ground_truth()
    assert again["balls"] == truth["balls"]


# --- mesh scenes ------------------------------------------------------------------------

def test_mesh_scene_loads_ply_with_vertex_colours(tmp_path: Path) -> None:
    import open3d as o3d

    mesh = o3d.geometry.TriangleMesh.create_box(1.0, 0.2, 1.0)
    mesh.translate((-0.5, 0.0, 0.4))
    mesh.paint_uniform_color((0.1, 0.8, 0.2))
    path = tmp_path / "box.ply"
    o3d.io.write_triangle_mesh(str(path), mesh)
    scene = load_mesh_scene(path)
    assert len(scene.parts) == 1 and scene.parts[0].kind == "mesh"
    np.testing.assert_allclose(scene.parts[0].triangle_albedo[0], (0.1, 0.8, 0.2), atol=0.01)
    truth = scene.ground_truth()
    assert truth["branches"] == [] and truth["pruning_points"] == [] and truth["tree_id"] is None
    burst, _ = capture(scene, exact())
    d = burst.frames[0].depth_mm
    assert abs(float(np.median(d[d > 0])) - 2000.0) < 1.0  # the box face at y = 0
    bgr = burst.frames[0].color_bgr[540, 960].astype(int)
    assert bgr[1] > bgr[0] + 50 and bgr[1] > bgr[2] + 50


def test_mesh_scene_errors_name_the_file(tmp_path: Path) -> None:
    missing = tmp_path / "nope.ply"
    with pytest.raises(SceneError, match="nope.ply"):
        load_mesh_scene(missing)
    empty = tmp_path / "empty.obj"
    empty.write_text("# nothing\n")
    with pytest.raises(SceneError, match="empty.obj"):
        load_mesh_scene(empty)
    garbage = tmp_path / "garbage.ply"
    garbage.write_bytes(b"\x00\x01not a ply")
    with pytest.raises(SceneError, match="garbage.ply"):
        load_mesh_scene(garbage)
    nan = tmp_path / "nan.obj"
    nan.write_text("v 0 0 0\nv 1 0 0\nv nan 1 0\nf 1 2 3\n")
    with pytest.raises(SceneError, match="non-finite"):
        load_mesh_scene(nan)
    with pytest.raises(SceneError, match="PLY or OBJ"):
        load_mesh_scene(tmp_path / "scene.stl")
    assert issubclass(SceneError, DeviceError)
