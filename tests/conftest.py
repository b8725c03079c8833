"""Shared fixtures (simulated sessions made once per test session) and the opt-in
hardware flags."""

from __future__ import annotations

from pathlib import Path

import pytest

from benchmarks.sim_sessions import scan_tree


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
    for item in items:
        if "kinect" in item.keywords and not config.getoption("--kinect"):
            item.add_marker(skip_kinect)
        if "platform" in item.keywords and not config.getoption("--platform"):
            item.add_marker(skip_platform)


@pytest.fixture(autouse=True)
def _own_calibration_store(tmp_path_factory: pytest.TempPathFactory,
                           monkeypatch: pytest.MonkeyPatch) -> None:
    """The default calibration root ($XDG_DATA_HOME/...) is a fresh folder per test: a
    developer's own calibrations never leak into a test, nor a test's into theirs."""
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path_factory.mktemp("xdg-data")))


@pytest.fixture(scope="session")
def sim_session_12(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A complete simulated session of tree 12, scanned once for the whole test session.
    Tests that change it work on a copy (shutil.copytree)."""
    return scan_tree(12, tmp_path_factory.mktemp("sessions"), frames=4)
