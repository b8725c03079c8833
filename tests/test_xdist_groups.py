"""Modules that read a per-process cache of shared inputs run on one xdist worker: each
declares the cache's xdist_group (`--dist loadgroup`, tests/conftest.py), so a module
added later that forgets it would grow the same skeletons again on the other worker."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

TESTS = Path(__file__).parent
SHARED_CACHES = ("grown_trees", "registered_views")


def _modules_reading(cache: str) -> list[Path]:
    pattern = re.compile(rf"^\s*from tests\.pipeline(\.{cache} import| import .*\b{cache}\b)",
                         re.M)
    return [p for p in sorted(TESTS.rglob("test_*.py")) if pattern.search(p.read_text())]


@pytest.mark.parametrize("cache", SHARED_CACHES)
def test_modules_sharing_a_cache_are_one_group(cache: str) -> None:
    modules = _modules_reading(cache)
    assert len(modules) >= 2  # else the group has nothing to do (or the pattern is stale)
    mark = f'pytestmark = pytest.mark.xdist_group("{cache}")'
    assert [p.relative_to(TESTS) for p in modules if mark not in p.read_text()] == []


def test_an_unmarked_module_is_its_own_group(request: pytest.FixtureRequest) -> None:
    if not request.config.pluginmanager.hasplugin("xdist"):
        pytest.skip("pytest-xdist not installed")
    marker = request.node.get_closest_marker("xdist_group")
    assert marker is not None and marker.args == ("tests/test_xdist_groups.py",)
