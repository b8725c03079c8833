"""Whether the project's modules start from current cached bytecode, in one line for a
benchmark.

Python normally writes `__pycache__/*.pyc` on the first import and loads them after;
with PYTHONDONTWRITEBYTECODE set (some sandboxes and CI images) and no cache written by
an install step, every start compiles the project's ~100 modules from source again
(0.14-0.21 s of `compile` under cProfile on this machine, loaded). A cache older than its
source is just as useless: Python compiles that module again at every start and, with
the variable set, never replaces the cache, so a checkout edited after
scripts/setup.sh measures slower than a fresh install (found on 2026-12-24: ten stale
modules, among them the skeleton analysis and the processing, in the development
checkout). scripts/setup.sh writes the caches (`python -m compileall`), as a wheel install
does; a whole-process figure says which case it measured.
"""

from __future__ import annotations

import importlib.util
import os
import struct
from pathlib import Path

PACKAGES = ("calibration", "config_field", "drivers", "fileio", "geometry", "pipeline",
            "station")
ROOT = Path(__file__).resolve().parents[1]
COMPILE = (f"`.venv/bin/python -m compileall -q {' '.join(PACKAGES)}` writes them")


def cache_state(source: Path) -> str:
    """"current", "missing" or "stale" for one module's cached bytecode, by the checks
    Python makes before it uses a cache (PEP 552: the magic number, then the source's
    mtime and size, or the hash of its bytes)."""
    cache = Path(importlib.util.cache_from_source(str(source)))
    try:
        header = cache.read_bytes()[:16]
    except OSError:
        return "missing"
    if len(header) < 16 or header[:4] != importlib.util.MAGIC_NUMBER:
        return "stale"
    flags = struct.unpack("<I", header[4:8])[0]
    if flags & 0b1:  # hash-based
        current = importlib.util.source_hash(source.read_bytes()) == header[8:16]
    else:
        stat = source.stat()
        current = header[8:16] == struct.pack(
            "<II", int(stat.st_mtime) & 0xFFFFFFFF, stat.st_size & 0xFFFFFFFF)
    return "current" if current else "stale"


def bytecode_problems() -> dict[str, list[str]]:
    """The project's modules whose cached bytecode is "missing" or "stale", by state."""
    problems: dict[str, list[str]] = {"missing": [], "stale": []}
    for package in PACKAGES:
        for source in sorted((ROOT / package).rglob("*.py")):
            state = cache_state(source)
            if state != "current":
                problems[state].append(str(source.relative_to(ROOT)))
    return problems


def bytecode_note() -> str:
    problems = bytecode_problems()
    if not any(problems.values()):
        return "bytecode caches: present and current (as after scripts/setup.sh)"
    writes = "not written (PYTHONDONTWRITEBYTECODE is set)" if os.environ.get(
        "PYTHONDONTWRITEBYTECODE") else "written on first import"
    parts = []
    for state, modules in problems.items():
        if modules:
            shown = ", ".join(modules[:3]) + (", ..." if len(modules) > 3 else "")
            parts.append(f"{state} for {len(modules)} modules ({shown})")
    return (f"bytecode caches: {'; '.join(parts)}, {writes}: each start compiles those "
            f"modules; {COMPILE}")
