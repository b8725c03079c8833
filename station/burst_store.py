"""One burst's frame files, encoded and written while the burst is still being captured.

The camera hands each frame over as soon as it exists (`Camera.capture_burst(n,
on_frame=...)`); two threads encode it (OpenCV and hashing release the GIL) and write its
three files atomically while the camera waits for the next frame, so a view's write
overlaps its capture instead of following it. Nothing changes for a reader: the files
carry this attempt's names, which no manifest names yet, and the view is stored only
once `finish` has synced the directory and the writer has saved the manifest
(session-format.md). Files of a burst that is abandoned (a failed capture, Ctrl-C, a
full disk) are removed; a killed process leaves them unnamed, and the next run that owns
the session removes them, as before.
"""

from __future__ import annotations

import hashlib
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path
from typing import Any

from drivers.kinect.frames import Burst, Frame
from fileio.atomic_io import fsync_dir, write_bytes_atomic
from station import frame_codec

WRITER_THREADS = 2
FIELDS = {"color": "color_bgr", "depth": "depth_mm", "ir": "ir"}
ENCODERS = {
    "color": (frame_codec.encode_color, "jpg"),
    "depth": (frame_codec.encode_depth, "png"),
    "ir": (frame_codec.encode_ir, "png"),
}
Entry = dict[str, Any]  # {"file": "views/LABEL/NAME", "sha256": ..., "bytes": ...}


class BurstStore:
    """The frame files of attempt `attempt` of view `label` under `directory`."""

    def __init__(self, directory: Path, label: str, attempt: int) -> None:
        self.directory, self.label, self.attempt = directory, label, attempt
        self.view_dir = directory / "views" / label
        self.view_dir.mkdir(parents=True, exist_ok=True)
        self._pool: ThreadPoolExecutor | None = ThreadPoolExecutor(max_workers=WRITER_THREADS)
        self._jobs: dict[tuple[int, str], Future[Entry]] = {}

    def add(self, index: int, frame: Frame) -> None:
        """Start encoding and writing frame `index` (its three files)."""
        if self._pool is None:
            raise RuntimeError("this burst's store is finished or abandoned")
        for kind in FIELDS:
            if (index, kind) not in self._jobs:
                self._jobs[(index, kind)] = self._pool.submit(self._store, index, kind, frame)

    def finish(self, burst: Burst) -> list[dict[str, Entry]]:
        """Every frame's file entries, by kind, once all of them are written and the
        directory synced (the frames the camera did not hand over are written now).
        Raises what a write raised (StorageError for a full disk)."""
        for index, frame in enumerate(burst.frames):
            self.add(index, frame)
        entries: list[dict[str, Entry]] = [{} for _ in burst.frames]
        for (index, kind), job in sorted(self._jobs.items()):
            entries[index][kind] = job.result()
        self._close()
        fsync_dir(self.view_dir)  # every frame's rename durable before the manifest names it
        return entries

    def abandon(self) -> None:
        """Stop: jobs not started are dropped, running ones end (the writer then removes
        the files no manifest names)."""
        self._close(cancel=True)

    def _close(self, cancel: bool = False) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=cancel)
            self._pool = None

    def _store(self, index: int, kind: str, frame: Frame) -> Entry:
        encode, ext = ENCODERS[kind]
        data = encode(getattr(frame, FIELDS[kind]))
        name = f"a{self.attempt}_f{index:02d}_{kind}.{ext}"
        write_bytes_atomic(self.view_dir / name, data, sync_dir=False)  # synced in finish
        return {"file": f"views/{self.label}/{name}",
                "sha256": hashlib.sha256(data).hexdigest(), "bytes": len(data)}
