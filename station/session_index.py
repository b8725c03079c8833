"""Finds the sessions under a sessions root and summarises them for `station sessions`."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from station.errors import SessionError
from station.session_manifest import MANIFEST_NAME


@dataclass(frozen=True)
class SessionSummary:
    directory: Path
    tree_id: int | None
    created_utc: str
    status: str  # complete / incomplete / in_progress / damaged
    ended: str  # how the last run ended and why
    views: str  # "2/2"
    simulated: bool


def find_session_dirs(root: Path) -> list[Path]:
    """Session directories under `root` (tree-*/<time>/ or any directory with a manifest)."""
    if (root / MANIFEST_NAME).is_file():
        return [root]
    return sorted(p.parent for p in root.glob(f"**/{MANIFEST_NAME}") if "results" not in p.parts)


def summarise(directory: Path) -> SessionSummary:
    from station.session_loader import load_session  # numpy and OpenCV: only when listing

    try:
        session = load_session(directory, verify_checksums=False)
    except SessionError as exc:
        return SessionSummary(directory, None, "", "damaged", str(exc), "-", False)
    m = session.manifest
    runs = m["runs"]
    last = runs[-1] if runs else {}
    ended = f"{last.get('outcome') or 'running/killed'}: {last.get('reason', '')}".strip(": ")
    planned = len(m["planned_views"])
    return SessionSummary(
        directory=directory, tree_id=session.tree_id, created_utc=m["created_utc"],
        status=session.status, ended=ended,
        views=f"{len(session.accepted_views)}/{planned}", simulated=bool(m.get("simulated")),
    )


def list_sessions(root: Path) -> list[SessionSummary]:
    return [summarise(d) for d in find_session_dirs(root)]
