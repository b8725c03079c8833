"""Atomic file writes: temporary file in the same directory, fsync, rename, fsync dir.

The directory's fsync (which makes the rename durable) is done once for many files
where that is enough: a file written into a temporary (staging) directory is not
visible under its final name until that directory is renamed into place, and its
writer syncs the directory once before the rename; a batch of frames syncs its
directory once before the manifest that names them is saved (`sync_dir=False`, then
`fsync_dir`). A file's own fsync is never skipped; inside a staging directory it may
be deferred to the end of the batch (`deferred_file_syncs`), where all the files are
fsynced at once on several threads before the directory is synced and renamed.

A reader never sees a half-written file under the final name: a process killed
mid-write leaves at most a hidden `.NAME.tmp-<pid>-*` file, which no loader looks at and
which the next run that owns the directory removes (`remove_stale_temporaries`).
A failed write (a full disk above all) raises StorageError naming the file.
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import re
import shutil
import threading
import uuid
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

from fileio.errors import StorageError

TMP_MARKER = ".tmp-"
_TMP_PID = re.compile(r"\.tmp-(\d+)-[0-9a-f]+$")
_SYNC_THREADS = 8
# Staging directories whose files' fsyncs wait for the end of their batch, and the files
# written there so far (deferred_file_syncs).
_deferred: dict[Path, list[Path]] = {}
_deferred_lock = threading.Lock()


@contextlib.contextmanager
def deferred_file_syncs(directory: Path) -> Iterator[None]:
    """Files written atomically into the staging `directory` inside this block are
    fsynced together when it ends without an error, on several threads, instead of each
    right after its write: the kernel then commits one journal transaction for many
    files (12 result files: about 55 against 90 ms on this machine's ext4). Only for a
    temporary directory (`is_temporary`): no one sees its files under their final names
    until its writer syncs and renames it into place, so until then a crash can only
    leave a temporary that the next run removes. StorageError if a sync fails."""
    directory = Path(directory)
    if not is_temporary(directory):
        raise ValueError(f"{directory} is not a temporary (staging) directory")
    with _deferred_lock:
        _deferred[directory] = []
    try:
        yield
        with _deferred_lock:
            files = list(_deferred[directory])
        sync_files(files)
    finally:
        with _deferred_lock:
            _deferred.pop(directory, None)


def _defers(directory: Path) -> bool:
    with _deferred_lock:
        return directory in _deferred


def _deferred_written(path: Path) -> None:
    with _deferred_lock:
        files = _deferred.get(path.parent)
        if files is not None:
            files.append(path)


def sync_files(paths: list[Path]) -> None:
    """fsync every file of `paths`, on several threads (fsync releases the GIL)."""
    if len(paths) <= 1:
        for path in paths:
            _fsync_path(path)
        return
    with ThreadPoolExecutor(max_workers=min(_SYNC_THREADS, len(paths))) as pool:
        list(pool.map(_fsync_path, paths))


def fsync_dir(directory: Path) -> None:
    """Make the renames into `directory` durable (StorageError if the OS refuses)."""
    _fsync_path(directory)


def _fsync_path(path: Path) -> None:
    """fsync a file or a directory by path (StorageError if the OS refuses)."""
    try:
        fd = os.open(path, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
    except OSError as exc:
        raise storage_error(path, exc) from None


def storage_error(path: Path, exc: OSError) -> StorageError:
    """One line that says what could not be written and why (a full disk by name)."""
    if exc.errno in (errno.ENOSPC, errno.EDQUOT):
        return StorageError(f"cannot write {path}: the disk is full (no space left on device)")
    if exc.errno == errno.EROFS:
        return StorageError(f"cannot write {path}: the file system is read-only")
    return StorageError(f"cannot write {path}: {exc.strerror or exc}")


def temporary_name(path: Path) -> Path:
    """`.NAME.tmp-<pid>-<random>` beside `path`: the pid says whether its writer lives."""
    return path.with_name(f".{path.name}{TMP_MARKER}{os.getpid()}-{uuid.uuid4().hex[:8]}")


def _write_file(tmp: Path, data: bytes) -> None:
    """The one place bytes reach the disk (tests inject a full disk here)."""
    with open(tmp, "xb") as fh:
        fh.write(data)
        fh.flush()
        if not _defers(tmp.parent):  # else synced at the end of its batch, by its final name
            os.fsync(fh.fileno())


def write_bytes_atomic(path: Path, data: bytes, sync_dir: bool = True) -> None:
    """sync_dir=False: the caller syncs the directory once after a batch (module doc);
    inside a temporary directory it is never synced here (its writer syncs it before
    renaming it into place)."""
    path = Path(path)
    tmp = temporary_name(path)
    try:
        _write_file(tmp, data)
        os.replace(tmp, path)
        _deferred_written(path)
        if sync_dir and not is_temporary(path.parent):
            fsync_dir(path.parent)
    except BaseException as exc:
        with contextlib.suppress(OSError):
            tmp.unlink()
        if isinstance(exc, OSError):
            raise storage_error(path, exc) from None
        raise


def write_text_atomic(path: Path, text: str) -> None:
    write_bytes_atomic(path, text.encode("utf-8"))


def write_json_atomic(path: Path, obj: Any) -> None:
    write_text_atomic(path, json.dumps(obj, indent=2, sort_keys=False) + "\n")


def is_temporary(path: Path) -> bool:
    return path.name.startswith(".") and TMP_MARKER in path.name


def _pid_alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def is_stale_temporary(path: Path) -> bool:
    """A temporary left by a writer that no longer runs (or by an older version)."""
    if not is_temporary(path):
        return False
    match = _TMP_PID.search(path.name)
    return match is None or not _pid_alive(int(match.group(1)))


def remove_stale_temporaries(directory: Path, recursive: bool = True) -> list[Path]:
    """Remove the temporaries dead writers left under `directory`; returns what went."""
    removed: list[Path] = []
    if not directory.is_dir():
        return removed
    candidates = directory.rglob(".*") if recursive else directory.glob(".*")
    for path in list(candidates):
        if not is_stale_temporary(path):
            continue
        with contextlib.suppress(OSError):
            if path.is_dir() and not path.is_symlink():
                shutil.rmtree(path)
            else:
                path.unlink()
            removed.append(path)
    return removed
