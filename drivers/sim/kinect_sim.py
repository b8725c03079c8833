"""The simulated Kinect V2: renders a SimScene from the rig's true camera pose.

Depth follows libfreenect2's camera model exactly: the raw pixel (xd, yd) sees the ray of
the undistorted pixel (x, y) with distort(x, y) = (xd, yd) (Brown model, inverted by
fixed-point iteration), and that ray is ((x + 0.5 - cx) / fx, (y + 0.5 - cy) / fy, 1) in
the IR camera frame; depth is z along the optical axis. Colour comes from the ideal
pinhole that `color_params_for_pinhole` describes (52 mm along -x of the IR camera, same
orientation), so libfreenect2's depth-to-colour mapping is exact for simulated frames.

The clean render (depth, incidence, colour) is computed once per pose and cached, per
camera and, keyed exactly by the scene's content, the pose and the settings it depends on,
for every camera of the process (render_cache.py); every frame adds fresh, seeded noise.
Frames are built in the sensor's raw conventions (mirrored, BGRX, 0.125 ms ticks) and go
through `normalise_raw`, like the real adapter's.
"""

from __future__ import annotations

import hashlib
import logging
import time
from collections import OrderedDict
from dataclasses import dataclass, field, replace
from functools import lru_cache

import numpy as np

from config_field import opt
from drivers.errors import CameraError
from drivers.kinect.frames import TIMESTAMP_TICK_S, Burst, Frame, RawFrame, normalise_raw
from drivers.protocols import DeviceIdentity, FrameSink
from drivers.sim import tof_noise
from drivers.sim.open3d_import import import_open3d
from drivers.sim.render_cache import RenderCache, pose_key, scene_digest
from drivers.sim.rig import SimRig
from drivers.sim.scene_model import SimScene
from drivers.sim.tof_noise import ToFNoiseSettings
from geometry.kinect_params import (
    COLOR_HEIGHT,
    COLOR_WIDTH,
    IR_HEIGHT,
    IR_WIDTH,
    CameraParams,
    ColorParams,
    IrParams,
    default_camera_params,
)
from geometry.kinect_undistort import distort

logger = logging.getLogger(__name__)

SIM_VERSION = "1.0"
IR_GAIN = 8000.0  # IR value of a frontal surface of reflectivity 1 at 1 m
IR_NOISE = 0.04  # peak-to-peak relative IR noise (uniform)
SKY_RGB = (0.80, 0.86, 0.93)
SUN_DIRECTION = (0.35, -0.45, 0.82)  # station frame, toward the light
AMBIENT = 0.40  # share of light that does not depend on the surface's orientation
_POSE_CACHE_SIZE = 4



@dataclass(frozen=True)
class SimFaults:
    """Faults injected into upcoming bursts (tests of the capture checks)."""

    drop_frames: tuple[int, ...] = ()  # burst frame indices preceded by a lost frame
    blank_color_frames: tuple[int, ...] = ()  # burst frame indices with a black colour image
    bursts: int | None = None  # how many upcoming bursts; None = every one


@dataclass(frozen=True)
class SimKinectSettings:
    seed: int = opt(0, "seed of all noise of this simulated camera", min=0)
    frame_rate_hz: float = opt(30.0, "frame rate", min=1.0, max=120.0)
    pace_frames: bool = opt(True, "deliver frames no faster than the frame rate")
    depth_noise_mm: tuple[float, float] = opt(
        (1.0, 2.0), "ToF noise sigma at 0.5 m and at 4.5 m, mm (wins over tof)", length=2, min=0.0
    )
    serial: str = opt("SIM0000001", "serial number the camera reports")
    color_noise_levels: int = opt(2, "per-frame colour noise, +- grey levels", min=0, max=20)
    params: CameraParams = field(default_factory=default_camera_params)
    tof: ToFNoiseSettings = field(default_factory=ToFNoiseSettings)
    faults: SimFaults = field(default_factory=SimFaults)

    def noise_settings(self) -> ToFNoiseSettings:
        near, far = self.depth_noise_mm
        return replace(self.tof, sigma_near_mm=near, sigma_far_mm=far)


def undistort_points(
    xd: np.ndarray, yd: np.ndarray, ir: IrParams, iterations: int = 40
) -> tuple[np.ndarray, np.ndarray]:
    """Undistorted pixel (x, y) with distort(x, y) = (xd, yd), by fixed-point iteration."""
    ud, vd = (xd - ir.cx) / ir.fx, (yd - ir.cy) / ir.fy
    u, v = ud.copy(), vd.copy()
    for _ in range(iterations):
        r2 = u * u + v * v
        kr = 1.0 + ((ir.k3 * r2 + ir.k2) * r2 + ir.k1) * r2
        du = ir.p2 * (r2 + 2.0 * u * u) + 2.0 * ir.p1 * u * v
        dv = ir.p1 * (r2 + 2.0 * v * v) + 2.0 * ir.p2 * u * v
        u, v = (ud - du) / kr, (vd - dv) / kr
    x, y = u * ir.fx + ir.cx, v * ir.fy + ir.cy
    rx, ry = distort(x, y, ir)
    residual = float(np.max(np.hypot(rx - xd, ry - yd)))
    if not residual < 1e-4:
        raise CameraError(
            f"IR distortion (k1={ir.k1}, k2={ir.k2}, k3={ir.k3}) cannot be inverted over "
            f"the frame: residual {residual:.3g} px"
        )
    return x, y


@lru_cache(maxsize=4)
def ir_pixel_rays(ir: IrParams) -> np.ndarray:
    """(424, 512, 3) rays (z = 1, IR camera frame) seen by the pixels of the normalised
    (un-mirrored) raw depth image. Read-only (cached)."""
    rows, cols = np.mgrid[0:IR_HEIGHT, 0:IR_WIDTH].astype(np.float64)
    x, y = undistort_points(cols, rows, ir)
    rays = np.stack([(x + 0.5 - ir.cx) / ir.fx, (y + 0.5 - ir.cy) / ir.fy, np.ones_like(x)], -1)
    rays.setflags(write=False)
    return rays


@lru_cache(maxsize=4)
def color_pixel_rays(color: ColorParams) -> np.ndarray:
    """(1080, 1920, 3) float32 rays (z = 1, colour camera frame) of the normalised colour
    image: pixel (c, r) is centred on the projection fx * X / Z + cx = c (libfreenect2
    rounds the projected coordinate). Read-only (cached)."""
    rows, cols = np.mgrid[0:COLOR_HEIGHT, 0:COLOR_WIDTH].astype(np.float32)
    rays = np.stack(
        [(cols - color.cx) / color.fx, (rows - color.cy) / color.fy, np.ones_like(cols)], -1
    )
    rays.setflags(write=False)
    return rays


@lru_cache(maxsize=4)
def _raw_order_rays(params: CameraParams) -> tuple[np.ndarray, np.ndarray]:
    """IR rays (true view) and colour rays in raw (mirrored) column order, flat, float32:
    the colour cast then lands directly in the sensor's layout."""
    ir = ir_pixel_rays(params.ir).reshape(-1, 3).astype(np.float32)
    color = np.ascontiguousarray(color_pixel_rays(params.color)[:, ::-1]).reshape(-1, 3)
    ir.setflags(write=False)
    color.setflags(write=False)
    return ir, color


@dataclass(frozen=True)
class _Hits:
    valid: np.ndarray  # (N,) bool
    t: np.ndarray  # (N,) float32 ray parameter (= camera z for z = 1 rays)
    part: np.ndarray  # (N,) uint32 part index (undefined where not valid)
    triangle: np.ndarray  # (N,) int64 global triangle index, n_triangles where not valid
    normal: np.ndarray  # (N, 3) float32 station frame


class _SceneRaycaster:
    """The scene in an Open3D RaycastingScene, one geometry per part, with the per-part
    and per-triangle tables the shading needs."""

    CHUNK = 65536  # rays per call: small result buffers are reused, not page-faulted anew

    def __init__(self, scene: SimScene) -> None:
        o3d = import_open3d()  # heavy: only when a simulated camera opens

        self._o3d = o3d
        self._scene = o3d.t.geometry.RaycastingScene()
        offsets, albedo, normals, first_vertex = [], [], [], []
        total = 0
        for k, part in enumerate(scene.parts):
            v = np.ascontiguousarray(part.vertices, dtype=np.float32)
            t = np.ascontiguousarray(part.triangles, dtype=np.uint32)
            gid = self._scene.add_triangles(o3d.core.Tensor(v), o3d.core.Tensor(t))
            if gid != k:
                raise CameraError(f"raycasting scene numbered part {part.name!r} {gid}, not {k}")
            offsets.append(total)
            total += len(t)
            if part.triangle_albedo is not None:
                albedo.append(np.asarray(part.triangle_albedo, dtype=np.float32))
            else:
                albedo.append(np.tile(np.asarray(part.albedo, dtype=np.float32), (len(t), 1)))
            tri = part.vertices[part.triangles]
            n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
            normals.append(n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-30))
            first_vertex.append(tri[:, 0])
        self.n_triangles = total
        self.triangle_offset = np.asarray(offsets, dtype=np.int64)
        self.triangle_albedo = np.vstack(albedo)
        self.triangle_normal = np.vstack(normals)
        self.triangle_vertex = np.vstack(first_vertex)
        self.reflectivity = np.asarray([p.ir_reflectivity for p in scene.parts], dtype=np.float32)
        self._buffers: dict[int, tuple[np.ndarray, ...]] = {}

    def prepare(self, n: int) -> tuple[np.ndarray, ...]:
        """The result buffers for casts of `n` rays, allocated and touched once; the first
        call also builds the BVH (Open3D builds it at the first cast)."""
        if n not in self._buffers:
            if not self._buffers:
                self._scene.cast_rays(self._o3d.core.Tensor(np.zeros((1, 6), np.float32)))
            self._buffers[n] = (
                np.zeros((min(n, self.CHUNK), 6), dtype=np.float32),
                np.zeros(n, dtype=np.float32),
                np.zeros(n, dtype=np.uint32),
                np.zeros(n, dtype=np.uint32),
                np.zeros((n, 3), dtype=np.float32),
            )
            for b in self._buffers[n]:
                b.fill(0)  # zeros() may map lazily: fault the pages in now
        return self._buffers[n]

    def cast(self, origin: np.ndarray, camera_rays: np.ndarray, rotation: np.ndarray) -> _Hits:
        """Cast the rays `camera_rays` (N, 3), given in a camera frame rotated by `rotation`
        into the station frame, from `origin`. The result arrays are buffers that the next
        cast of as many rays reuses (fresh memory is slow to fault in): use them first."""
        n = len(camera_rays)
        rays, t, gid, prim, normal = self.prepare(n)
        rays[:, :3] = origin
        rot_t = np.ascontiguousarray(np.asarray(rotation, dtype=np.float32).T)
        for a in range(0, n, self.CHUNK):
            b = min(n, a + self.CHUNK)
            chunk = rays[: b - a]
            chunk[:, 3:] = camera_rays[a:b] @ rot_t
            ans = self._scene.cast_rays(self._o3d.core.Tensor.from_numpy(chunk))
            t[a:b] = ans["t_hit"].numpy()
            gid[a:b] = ans["geometry_ids"].numpy()
            prim[a:b] = ans["primitive_ids"].numpy()
            normal[a:b] = ans["primitive_normals"].numpy()
        valid = (gid != self._o3d.t.geometry.RaycastingScene.INVALID_ID) & np.isfinite(t)
        part = np.where(valid, gid, 0)
        triangle = np.where(valid, self.triangle_offset[part] + prim, self.n_triangles)
        return _Hits(valid, t, part, triangle, normal)

    def color_table(self, camera: np.ndarray, levels: int) -> np.ndarray:
        """(n_triangles + 1,) uint32: each triangle's BGRX colour seen from `camera` (the
        last entry is the sky), lowered by `levels` so that adding 0..2*levels of noise is
        unbiased and cannot overflow. Lambert shading under one sun on the side facing
        the camera (a flat triangle shows one side to a pinhole)."""
        sun = np.asarray(SUN_DIRECTION, dtype=float)
        sun /= np.linalg.norm(sun)
        toward_camera = np.einsum("ij,ij->i", self.triangle_normal, camera - self.triangle_vertex)
        facing = np.where(toward_camera < 0.0, -1.0, 1.0)
        lambert = np.maximum((self.triangle_normal @ sun) * facing, 0.0)
        shade = AMBIENT + (1.0 - AMBIENT) * lambert
        rgb = np.vstack([self.triangle_albedo * shade[:, None], [SKY_RGB]])
        bgr = np.clip(rgb[:, ::-1] * 255.0, levels, 255.0 - levels) - levels
        table = np.empty((len(rgb), 4), dtype=np.uint8)
        table[:, :3] = np.round(bgr).astype(np.uint8)
        table[:, 3] = 255
        return table.view(np.uint32).ravel()


@dataclass(frozen=True)
class _PoseRender:
    """The clean images of one camera pose."""

    noise: tof_noise.ToFNoiseContext
    ir: np.ndarray  # (424, 512) float32 true view
    color_base: np.ndarray  # (1080, 1920, 4) uint8 BGRX raw (mirrored), lowered for noise

    def arrays(self) -> tuple[np.ndarray, ...]:
        """Every array of the render (its memory, for the shared cache's bound)."""
        n = self.noise
        return (self.ir, self.color_base, n.depth_mm, n.sigma_mm, n.drop_probability,
                n.edge_index, n.edge_near_mm, n.edge_far_mm)


# The renders of every simulated camera of this process (two scans of one tree and pose
# ray-cast once).
SHARED_RENDERS: RenderCache[_PoseRender] = RenderCache()


class SimulatedKinect:
    """A Kinect V2 looking at `scene` from wherever `rig` has carried it."""

    def __init__(
        self, scene: SimScene, rig: SimRig, settings: SimKinectSettings | None = None
    ) -> None:
        self.scene = scene
        self.rig = rig
        self.settings = settings or SimKinectSettings()
        self._noise_settings = self.settings.noise_settings()
        self._faults = self.settings.faults
        self._faulty_bursts_left = self._faults.bursts
        self._raycaster: _SceneRaycaster | None = None
        self._ir_rays: np.ndarray | None = None
        self._color_rays: np.ndarray | None = None
        self._color_noise: np.ndarray | None = None
        self._raw_color: np.ndarray | None = None
        self._cache: OrderedDict[bytes, _PoseRender] = OrderedDict()
        self._render_key_prefix = b""  # what besides the pose a render depends on (open())
        self._opened_at = 0.0
        self._next_sequence = 0
        self._frames_made = 0  # seeds each frame's noise, whatever the wall clock did
        self._timestamp0 = 0
        self.last_render_s: dict[str, float] = {}  # timings of the last new pose (benchmarks)

    # Camera protocol -------------------------------------------------------------------

    def open(self) -> DeviceIdentity:
        if self._raycaster is None:
            if not self.scene.parts:
                raise CameraError("the simulated scene has no parts to render")
            s = self.settings
            self._raycaster = _SceneRaycaster(self.scene)
            self._render_key_prefix = _render_key_prefix(
                self.scene, s.params, self._noise_settings, s.color_noise_levels)
            self._ir_rays, self._color_rays = _raw_order_rays(s.params)
            rng = np.random.default_rng([s.seed, 0xC010])
            self._color_noise = _color_noise_bank(rng, s.color_noise_levels)
            self._raw_color = np.zeros((COLOR_HEIGHT, COLOR_WIDTH, 4), dtype=np.uint8)
            self._timestamp0 = int(rng.integers(1_000_000, 50_000_000))
            # Build the BVH and fault in the ray buffers now, not on the first capture.
            for rays in (self._ir_rays, self._color_rays):
                self._raycaster.prepare(len(rays))
            self._opened_at = time.monotonic()
            self._next_sequence = self._frames_made = 0
        return self.identity()

    def identity(self) -> DeviceIdentity:
        return DeviceIdentity(
            kind="kinect-v2",
            model="Kinect V2 (simulated)",
            serial=self.settings.serial,
            firmware=f"sim-{SIM_VERSION}",
            address="sim://kinect-v2",
            simulated=True,
            extra={"seed": str(self.settings.seed), "scene": self.scene.source},
        )

    def camera_params(self) -> CameraParams:
        self._require_open()
        return self.settings.params

    def capture_burst(self, n_frames: int, on_frame: FrameSink | None = None) -> Burst:
        self._require_open()
        if n_frames < 1:
            raise CameraError(f"a burst needs at least one frame, got n_frames={n_frames}")
        if self.rig.moving:
            raise CameraError("the platform is moving: capture only once it has stopped")
        # The frame clock starts at the call: rendering a new pose stands for the sensor's
        # own wait for the next frame, so a paced burst lasts about (n - 1) / rate, or the
        # compute time when that is longer.
        start = time.monotonic()
        render = self._render(self.rig.camera_pose())
        faults = self._take_faults()
        period = 1.0 / self.settings.frame_rate_hz
        if self.settings.pace_frames:
            # The sensor streams all the time: the sequence has moved on since the last burst.
            streamed = int((start - self._opened_at) * self.settings.frame_rate_hz)
            self._next_sequence = max(self._next_sequence, streamed)
        frames: list[Frame] = []
        for k in range(n_frames):
            if k in faults.drop_frames:
                self._next_sequence += 1  # the listener missed one: a sequence gap
            raw = self._raw_frame(render, self._next_sequence, blank=k in faults.blank_color_frames)
            self._next_sequence += 1
            self._frames_made += 1
            if self.settings.pace_frames:
                ahead = start + k * period - time.monotonic()
                if ahead > 0.0:
                    time.sleep(ahead)
            frames.append(normalise_raw(raw))
            if on_frame is not None:
                on_frame(k, frames[-1])
        return Burst(tuple(frames))

    def close(self) -> None:
        self._raycaster = None
        self._cache.clear()
        self._ir_rays = self._color_rays = self._color_noise = self._raw_color = None

    # Test hooks ------------------------------------------------------------------------

    def inject_faults(self, faults: SimFaults) -> None:
        """Apply `faults` to the next `faults.bursts` bursts (every burst when None)."""
        self._faults = faults
        self._faulty_bursts_left = faults.bursts

    def __enter__(self) -> SimulatedKinect:
        self.open()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # Internals -------------------------------------------------------------------------

    def _require_open(self) -> None:
        if self._raycaster is None:
            raise CameraError("the simulated Kinect is not open: call open() first")

    def _take_faults(self) -> SimFaults:
        if self._faulty_bursts_left is None:
            return self._faults
        if self._faulty_bursts_left <= 0:
            return SimFaults()
        self._faulty_bursts_left -= 1
        return self._faults

    def _render(self, pose: np.ndarray) -> _PoseRender:
        key = np.round(np.asarray(pose, dtype=float), 9).tobytes()
        cached = self._cache.get(key)
        if cached is not None:
            self._cache.move_to_end(key)
            return cached
        pose = np.asarray(pose, dtype=float)
        shared_key = self._render_key_prefix + pose_key(pose)
        render = SHARED_RENDERS.get(shared_key)
        if render is None:
            render = self._render_pose(pose)
            SHARED_RENDERS.put(shared_key, render, render.arrays())
        self._cache[key] = render
        if len(self._cache) > _POSE_CACHE_SIZE:
            self._cache.popitem(last=False)
        return render

    def _render_pose(self, pose: np.ndarray) -> _PoseRender:
        assert self._raycaster is not None and self._ir_rays is not None
        assert self._color_rays is not None
        rc = self._raycaster
        rot = pose[:3, :3].astype(np.float32)
        origin = pose[:3, 3]
        t0 = time.perf_counter()

        hits = rc.cast(origin, self._ir_rays, rot)
        d = self._ir_rays @ rot.T
        z = np.where(hits.valid, hits.t, 0.0).astype(np.float32)
        cos_i = np.abs(np.einsum("ij,ij->i", hits.normal, d)) / np.linalg.norm(d, axis=1)
        cos_i = np.where(hits.valid, cos_i, 1.0)
        shape = (IR_HEIGHT, IR_WIDTH)
        noise = tof_noise.prepare((z * 1000.0).reshape(shape), cos_i.reshape(shape),
                                  self._noise_settings)
        ir = IR_GAIN * rc.reflectivity[hits.part] * cos_i / np.maximum(z, 0.05) ** 2
        ir = np.where(hits.valid, np.minimum(ir, 65535.0), 0.0).astype(np.float32)
        t1 = time.perf_counter()

        baseline = self.settings.params.color.shift_m * 1e-3
        color_origin = origin + pose[:3, :3] @ np.array([-baseline, 0.0, 0.0])
        chits = rc.cast(color_origin, self._color_rays, rot)
        t2 = time.perf_counter()
        table = rc.color_table(color_origin, self.settings.color_noise_levels)
        color_base = table[chits.triangle].view(np.uint8).reshape(COLOR_HEIGHT, COLOR_WIDTH, 4)
        t3 = time.perf_counter()
        self.last_render_s = {"depth": t1 - t0, "color_raycast": t2 - t1, "color_shade": t3 - t2}
        logger.debug("rendered a new pose in %.3f s (%s)", t3 - t0, self.last_render_s)
        return _PoseRender(noise=noise, ir=ir.reshape(shape), color_base=color_base)

    def _raw_frame(self, render: _PoseRender, sequence: int, blank: bool) -> RawFrame:
        assert self._color_noise is not None
        rng = np.random.default_rng([self.settings.seed, 0xF4A3E, self._frames_made])
        depth, u = tof_noise.apply(render.noise, rng, self._noise_settings)
        ir = render.ir * (1.0 + IR_NOISE * (u - 0.5))
        # Like the sensor library's frame buffer, the raw colour image is reused: frames
        # are normalised (copied) before the next one is made.
        assert self._raw_color is not None
        color = self._raw_color
        if blank:
            color[...] = 0
        else:
            bank = self._color_noise
            r0 = int(rng.integers(0, bank.shape[0] - COLOR_HEIGHT + 1))
            c0 = int(rng.integers(0, bank.shape[1] - COLOR_WIDTH + 1))
            window = bank[r0 : r0 + COLOR_HEIGHT, c0 : c0 + COLOR_WIDTH]
            np.add(render.color_base, window, out=color)
        ticks_per_frame = 1.0 / (self.settings.frame_rate_hz * TIMESTAMP_TICK_S)
        return RawFrame(
            color_bgrx=color,
            depth_mm=np.ascontiguousarray(depth[:, ::-1]),  # the sensor's mirrored images
            ir=np.ascontiguousarray(ir[:, ::-1], dtype=np.float32),
            timestamp=self._timestamp0 + round(sequence * ticks_per_frame),
            sequence=sequence,
        )


def _render_key_prefix(scene: SimScene, params: CameraParams, noise: ToFNoiseSettings,
                       color_levels: int) -> bytes:
    """The part of a render's shared key that is not the pose: the scene's content and the
    settings a render reads, exactly (a float's repr is its exact value)."""
    settings = repr((params, noise, color_levels, IR_GAIN, SKY_RGB, SUN_DIRECTION, AMBIENT))
    return scene_digest(scene) + hashlib.blake2b(settings.encode(), digest_size=32).digest()


def _color_noise_bank(rng: np.random.Generator, levels: int) -> np.ndarray:
    """Noise rows 0..2*levels (X byte 0); every frame adds a random window of them."""
    shape = (COLOR_HEIGHT + 61, COLOR_WIDTH + 67, 4)
    bank = rng.integers(0, 2 * levels + 1, size=shape, dtype=np.uint8)
    bank[..., 3] = 0
    return bank


__all__ = [
    "SimFaults",
    "SimKinectSettings",
    "SimulatedKinect",
    "color_pixel_rays",
    "ir_pixel_rays",
    "undistort_points",
]
