"""Who is writing a session: an exclusive lock held for the writer's lifetime.

The lock is an flock on `.session.lock` (released by the kernel when the process dies,
however it dies) with the writer's pid and host inside, so a session left `in_progress`
whose lock nobody holds was ended by a kill or a power cut, not by a scan still running.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import socket
from pathlib import Path

from station.errors import SessionError

LOCK_NAME = ".session.lock"


def take_lock(directory: Path) -> int:
    """An fd holding the exclusive lock on `directory`; SessionError if another has it."""
    try:
        fd = os.open(directory / LOCK_NAME, os.O_RDWR | os.O_CREAT, 0o644)
    except OSError as exc:
        raise SessionError(f"cannot lock session {directory}: {exc.strerror}") from None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        raise SessionError(
            f"session {directory} is being written by another station process"
        ) from None
    with contextlib.suppress(OSError):  # who holds it, for a person reading the file
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()} {socket.gethostname()}\n".encode())
    return fd


def writer_alive(directory: Path) -> bool:
    """True while some process holds the session's lock (a scan is writing it now)."""
    try:
        fd = os.open(directory / LOCK_NAME, os.O_RDONLY)
    except OSError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    except OSError:
        return False
    finally:
        os.close(fd)  # closing drops the shared lock we may have taken
    return False
