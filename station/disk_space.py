"""Free-space checks before a scan and before processing: refuse early, say how much.

A view of 10-frame bursts takes about 6 MB (docs/session-format.md); a retried burst,
the manifest and the results come on top, so a scan asks for 15 MB a view. Processing
writes the results (clouds, skeleton, model, report): about 40 MB for a two-view tree.
"""

from __future__ import annotations

import shutil
from pathlib import Path

from station.errors import StorageError

MB = 1024 * 1024
SCAN_BYTES_PER_VIEW = 15 * MB
PROCESSING_BYTES = 40 * MB


def _existing_ancestor(path: Path) -> Path:
    path = Path(path).absolute()
    while not path.exists() and path != path.parent:
        path = path.parent
    return path


def free_bytes(path: Path) -> int:
    return shutil.disk_usage(_existing_ancestor(path)).free


def require_free_space(path: Path, needed: int, what: str) -> None:
    """StorageError unless the file system holding `path` has `needed` bytes free."""
    try:
        free = free_bytes(path)
    except OSError:  # cannot tell: the writes themselves will say
        return
    if free < needed:
        raise StorageError(
            f"not enough free space for {what} on {_existing_ancestor(path)}: it needs about "
            f"{needed / MB:.0f} MB, {free / MB:.1f} MB are free"
        )
