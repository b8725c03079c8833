"""A small disk for the full-disk cases: every write of the station (they all go through
fileio.atomic_io._write_file) fails with ENOSPC once the files under `root` would pass
`capacity` bytes. Deleting files frees room, as on a real file system."""

from __future__ import annotations

import errno
import os
from pathlib import Path

import pytest

from fileio import atomic_io


def used_bytes(root: Path) -> int:
    return sum(p.stat().st_size for p in root.rglob("*") if p.is_file())


def install_small_disk(monkeypatch: pytest.MonkeyPatch, root: Path, capacity: int) -> None:
    real = atomic_io._write_file

    def write(tmp: Path, data: bytes) -> None:
        if Path(tmp).is_relative_to(root) and used_bytes(root) + len(data) > capacity:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(tmp))
        real(tmp, data)

    monkeypatch.setattr(atomic_io, "_write_file", write)
