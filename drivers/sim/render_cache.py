"""Clean renders of the simulated camera, shared by every SimulatedKinect of a process.

A render (depth, incidence, colour of one camera pose) is a pure function of the scene's
content, the pose, the camera parameters and the noise model's settings: two cameras
looking at the same scene from the same pose (two scans of one tree in one process) get
the same arrays, so the ray casting is done once. The key holds all of these exactly: a
digest of every array and value of the scene's parts, the pose's float64 bytes unrounded,
and the settings themselves (frozen dataclasses, compared field by field), so a render is
only ever reused where a fresh one would be bit for bit the same. Cached arrays are made
read-only. The cache is bounded in bytes (least recently used renders go first).
"""

from __future__ import annotations

import hashlib
from collections.abc import Hashable
from typing import TypeVar

import numpy as np

from drivers.sim.lru_cache import CostBoundedLru
from drivers.sim.scene_model import SimScene

V = TypeVar("V")

DEFAULT_MAX_BYTES = 256 * 1024 * 1024  # about 20 renders of 1920x1080 colour + 512x424 depth


def scene_digest(scene: SimScene) -> bytes:
    """A digest of everything of `scene` that a render reads (its parts, in order)."""
    h = hashlib.blake2b(digest_size=32)
    for part in scene.parts:
        h.update(repr((part.name, part.kind, tuple(part.albedo),
                       float(part.ir_reflectivity))).encode())
        for array in (part.vertices, part.triangles, part.triangle_albedo):
            if array is None:
                h.update(b"none")
                continue
            a = np.ascontiguousarray(array)
            h.update(repr((a.dtype.str, a.shape)).encode())
            h.update(a.tobytes())
    return h.digest()


def pose_key(pose: np.ndarray) -> bytes:
    """The pose exactly: its float64 bytes (no rounding)."""
    return np.ascontiguousarray(pose, dtype=np.float64).tobytes()


class RenderCache(CostBoundedLru[V]):
    """A byte-bounded LRU map from a render's key to the render."""

    def __init__(self, max_bytes: int = DEFAULT_MAX_BYTES) -> None:
        super().__init__(max_bytes)

    @property
    def max_bytes(self) -> int:
        return self.capacity

    def put(self, key: Hashable, value: V, arrays: tuple[np.ndarray, ...]) -> None:
        """Keep `value`, whose memory is `arrays` (made read-only here)."""
        for a in arrays:
            a.setflags(write=False)
        self._keep(key, value, sum(a.nbytes for a in arrays))

    @property
    def nbytes(self) -> int:
        return self._cost
