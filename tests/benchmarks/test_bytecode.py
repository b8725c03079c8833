"""The benchmarks' bytecode note tells a current cache from a missing or stale one."""

from __future__ import annotations

import os
import py_compile
from pathlib import Path

from benchmarks.bytecode import cache_state


def _module(tmp_path: Path) -> Path:
    source = tmp_path / "mod.py"
    source.write_text("X = 1\n")
    return source


def test_a_compiled_module_is_current(tmp_path: Path) -> None:
    source = _module(tmp_path)
    py_compile.compile(str(source), doraise=True)
    assert cache_state(source) == "current"


def test_no_cache_is_missing(tmp_path: Path) -> None:
    assert cache_state(_module(tmp_path)) == "missing"


def test_an_edited_source_makes_its_cache_stale(tmp_path: Path) -> None:
    source = _module(tmp_path)
    py_compile.compile(str(source), doraise=True)
    source.write_text("X = 22\n")  # another size
    os.utime(source, (1_700_000_000, 1_700_000_000))  # and another mtime
    assert cache_state(source) == "stale"


def test_a_hash_based_cache_follows_the_source_bytes(tmp_path: Path) -> None:
    source = _module(tmp_path)
    py_compile.compile(str(source), doraise=True,
                       invalidation_mode=py_compile.PycInvalidationMode.CHECKED_HASH)
    assert cache_state(source) == "current"
    source.write_text("X = 2\n")  # same size: only the hash tells
    assert cache_state(source) == "stale"
