"""Shared fixtures (simulated sessions made once per test run, shared by the xdist
workers), a fixed console width, and the opt-in hardware flags."""

from __future__ import annotations

import fcntl
import os
import shutil
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

# rich fixes a console's width for good when COLUMNS is set as it is created (at import of
# station.cli.common), and otherwise reads the terminal: a pytest-xdist worker inherits
# COLUMNS=80, a developer's terminal may be 200 wide. Neither may decide how a panel
# wraps: the width is unset here, before any station import (this conftest imports none
# at its top), and set per test below.
os.environ.pop("COLUMNS", None)
os.environ.pop("LINES", None)
TEST_COLUMNS = "80"
# One BLAS/OpenMP thread per test process (subprocesses inherit it), as the benchmarks do:
# the suite runs on two xdist workers, and OpenBLAS threads spinning against each other
# on 2 cores more than doubled the CPU time of the least-squares fits (9 s instead of 4 s
# for one registration test). Set before numpy, scipy or Open3D is imported; also fixes
# the summation order, so results do not depend on the machine's core count.
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")
# Test modules are cached compiled (pytest's assertion-rewritten .pyc in tests/**/__pycache__,
# ignored by git) even where PYTHONDONTWRITEBYTECODE is set, as on the station's machine
# class: otherwise each xdist worker parses, rewrites and compiles all ~100 test modules
# on every run (collection 8.5 s of CPU per worker instead of 3.6 s). Only this process;
# the subprocesses the tests start keep the environment's setting.
sys.dont_write_bytecode = False


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption("--kinect", action="store_true", help="run tests on a real Kinect V2")
    parser.addoption("--platform", metavar="PORT", default=None,
                     help="run tests on a real GRBL platform at PORT (--platform=PORT; with "
                     "a space, put a test path after it)")
    parser.addoption("--platform-origin", metavar="DEG", type=float, default=0.0,
                     help="platform.origin_deg of the board under test (soft limits on: "
                     "docs/hardware.md)")


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line("markers", "kinect: needs a real Kinect V2 (pytest --kinect)")
    config.addinivalue_line("markers", "platform: needs a real GRBL platform (--platform PORT)")


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    skip_kinect = pytest.mark.skip(reason="needs a real Kinect V2: run pytest --kinect")
    skip_platform = pytest.mark.skip(reason="needs a real platform: run pytest --platform PORT")
    xdist = config.pluginmanager.hasplugin("xdist")
    for item in items:
        if "kinect" in item.keywords and not config.getoption("--kinect"):
            item.add_marker(skip_kinect)
        if "platform" in item.keywords and not config.getoption("--platform"):
            item.add_marker(skip_platform)
        # `--dist loadgroup` (the README's command): a test module is one unit of work, on
        # one worker, so its module fixtures are built once (what loadscope does); modules
        # that share a per-process cache (tests/pipeline/grown_trees.py, registered_views.py)
        # say so with one xdist_group mark and run on the same worker.
        if xdist and item.get_closest_marker("xdist_group") is None:
            item.add_marker(pytest.mark.xdist_group(item.nodeid.split("::", 1)[0]))


@pytest.fixture(autouse=True)
def _fixed_console_width(monkeypatch: pytest.MonkeyPatch) -> None:
    """Every test's console is TEST_COLUMNS wide unless it asks for another width
    (CliRunner(env={"COLUMNS": ...}) or a subprocess's env)."""
    monkeypatch.setenv("COLUMNS", TEST_COLUMNS)


@pytest.fixture(autouse=True)
def _own_calibration_store(tmp_path_factory: pytest.TempPathFactory,
                           monkeypatch: pytest.MonkeyPatch) -> None:
    """The default calibration root ($XDG_DATA_HOME/...) is a fresh folder per test: a
    developer's own calibrations never leak into a test, nor a test's into theirs."""
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path_factory.mktemp("xdg-data")))


def shared_once(tmp_path_factory: pytest.TempPathFactory, name: str,
                make: Callable[[Path], Path]) -> Path:
    """`make(root)` run once for the whole test run: the first xdist worker to get here
    builds it under a lock in the run's common temporary directory, the others wait and
    reuse it (without xdist: simply once). Returns the path `make` returned."""
    base = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):
        base = base.parent  # popen-gwN/ lives in the run's own directory
    root = base / f"shared-{name}"
    done = root.with_name(root.name + ".done")
    with (base / f"shared-{name}.lock").open("w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # released when the file closes
        if not done.is_file():
            shutil.rmtree(root, ignore_errors=True)  # a half-built one: start again
            root.mkdir()
            done.write_text(str(make(root)))
    return Path(done.read_text())


@pytest.fixture(scope="session")
def sim_session_12(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A complete simulated session of tree 12, scanned once for the whole test run.
    Tests that change it work on a copy (shutil.copytree)."""
    # Imported here: a pytest that only collects (tests/drivers/test_hardware_options.py
    # runs some) does not pay for the simulator's imports.
    from benchmarks.sim_sessions import scan_tree

    return shared_once(tmp_path_factory, "sim-session-12",
                       lambda root: scan_tree(12, root, frames=4))


@pytest.fixture(scope="session")
def quick_session_6(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A complete simulated session of tree 6 as `station scan --sim --no-process` writes
    it with the fault tests' quick options (two-frame bursts), scanned once for the whole
    test run (the session-damage and session-truth tests). Tests work on a copy."""
    from tests.faults.conftest import scanned_session

    return shared_once(tmp_path_factory, "quick-session-6",
                       lambda root: scanned_session(root, 6))
