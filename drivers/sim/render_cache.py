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
import threading
from collections import OrderedDict
from collections.abc import Hashable
from typing import Generic, TypeVar

import numpy as np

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


class RenderCache(Generic[V]):
    """A byte-bounded LRU map from a render's key to the render."""

    def __init__(self, max_bytes: int = DEFAULT_MAX_BYTES) -> None:
        self.max_bytes = max_bytes
        self._items: OrderedDict[Hashable, tuple[V, int]] = OrderedDict()
        self._bytes = 0
        self._lock = threading.Lock()
        self.hits = self.misses = 0

    def get(self, key: Hashable) -> V | None:
        with self._lock:
            item = self._items.get(key)
            if item is None:
                self.misses += 1
                return None
            self._items.move_to_end(key)
            self.hits += 1
            return item[0]

    def put(self, key: Hashable, value: V, arrays: tuple[np.ndarray, ...]) -> None:
        """Keep `value`, whose memory is `arrays` (made read-only here)."""
        size = sum(a.nbytes for a in arrays)
        for a in arrays:
            a.setflags(write=False)
        with self._lock:
            if size > self.max_bytes:
                return
            old = self._items.pop(key, None)
            if old is not None:
                self._bytes -= old[1]
            self._items[key] = (value, size)
            self._bytes += size
            while self._bytes > self.max_bytes:
                _, (_, dropped) = self._items.popitem(last=False)
                self._bytes -= dropped

    def items(self) -> list[tuple[Hashable, V]]:
        with self._lock:
            return [(k, v) for k, (v, _) in self._items.items()]

    def __len__(self) -> int:
        return len(self._items)

    @property
    def nbytes(self) -> int:
        return self._bytes

    def clear(self) -> None:
        with self._lock:
            self._items.clear()
            self._bytes = 0
