"""Finds the sessions under a sessions root and summarises them for `station sessions`."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from station.errors import SessionError
from station.session_lock import writer_alive
from station.session_manifest import MANIFEST_NAME, OUTCOME_KILLED, STATUS_IN_PROGRESS

STATUS_SCANNING = "scanning"  # in_progress and its writer holds the lock
STATUS_KILLED = "killed"  # in_progress, but its writer died without recording the end
STATUS_DAMAGED = "damaged"
PURPOSE_TREE = "tree"
PURPOSE_CALIBRATION = "platform calibration"
CALIBRATION_SUBDIR = "calibration"  # sessions_root/calibration/tree-NNNN/<time>/


@dataclass(frozen=True)
class SessionSummary:
    directory: Path
    tree_id: int | None
    created_utc: str
    status: str  # complete / incomplete / scanning / killed / damaged
    ended: str  # how the last run ended and why
    views: str  # "2/2"
    simulated: bool
    purpose: str = "tree"  # or "platform calibration"


def find_session_dirs(root: Path) -> list[Path]:
    """Session directories under `root` (tree-*/<time>/ or any directory with a manifest)."""
    if (root / MANIFEST_NAME).is_file():
        return [root]
    return sorted(p.parent for p in root.glob(f"**/{MANIFEST_NAME}") if "results" not in p.parts)


def summarise(directory: Path, verify_checksums: bool = True) -> SessionSummary:
    """What a session holds and how it ended; a damaged one names its damaged file."""
    from station.session_loader import load_session  # numpy and OpenCV: only when listing

    try:
        session = load_session(directory, verify_checksums=verify_checksums)
    except SessionError as exc:
        return SessionSummary(directory, None, "", STATUS_DAMAGED, str(exc), "-", False)
    m = session.manifest
    runs = m["runs"]
    last = runs[-1] if runs else {}
    status = session.status
    if status == STATUS_IN_PROGRESS:
        status = STATUS_SCANNING if writer_alive(directory) else STATUS_KILLED
    outcome = last.get("outcome") or (OUTCOME_KILLED if status == STATUS_KILLED else "running")
    reason = last.get("reason", "") or (
        "the station process died before recording how the scan ended"
        if status == STATUS_KILLED else "")
    ended = f"{outcome}: {reason}".strip(": ")
    planned = len(m["planned_views"])
    return SessionSummary(
        directory=directory, tree_id=session.tree_id, created_utc=m["created_utc"],
        status=status, ended=ended,
        views=f"{len(session.accepted_views)}/{planned}", simulated=bool(m.get("simulated")),
        purpose=_purpose(m, directory),
    )


def _purpose(manifest: dict[str, object], directory: Path) -> str:
    """A calibration scan is not a tree (older sessions: known by their folder)."""
    purpose = manifest.get("purpose")
    if isinstance(purpose, str) and purpose:
        return purpose
    if CALIBRATION_SUBDIR in directory.parts[-3:-2]:
        return PURPOSE_CALIBRATION
    return PURPOSE_TREE


def list_sessions(root: Path, verify_checksums: bool = True) -> list[SessionSummary]:
    return [summarise(d, verify_checksums) for d in find_session_dirs(root)]
