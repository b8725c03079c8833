"""Whether the project's modules start from cached bytecode, in one line for a benchmark.

Python normally writes `__pycache__/*.pyc` on the first import and loads them after;
with PYTHONDONTWRITEBYTECODE set (some sandboxes and CI images) and no cache written by
an install step, every start compiles the project's ~100 modules from source again
(0.14-0.21 s of `compile` under cProfile on this machine, loaded). scripts/setup.sh writes
the caches (`python -m compileall`), as a wheel install does; a whole-process figure
says which case it measured.
"""

from __future__ import annotations

import os
from pathlib import Path

PACKAGES = ("calibration", "config_field", "drivers", "fileio", "geometry", "pipeline",
            "station")
ROOT = Path(__file__).resolve().parents[1]


def missing_bytecode() -> list[str]:
    """The project's packages with no cached bytecode for this interpreter."""
    import importlib.util

    missing = []
    for package in PACKAGES:
        source = ROOT / package / "__init__.py"
        if not Path(importlib.util.cache_from_source(str(source))).is_file():
            missing.append(package)
    return missing


def bytecode_note() -> str:
    missing = missing_bytecode()
    if not missing:
        return "bytecode caches: present (as after scripts/setup.sh)"
    writes = "not written (PYTHONDONTWRITEBYTECODE is set)" if os.environ.get(
        "PYTHONDONTWRITEBYTECODE") else "written on first import"
    return (f"bytecode caches: missing for {', '.join(missing)}, {writes}: each start "
            "compiles those modules; `.venv/bin/python -m compileall -q "
            f"{' '.join(PACKAGES)}` writes them")
