"""A simulated session shared by the processing tests (scanned once per test session)."""

from pathlib import Path

import pytest

from benchmarks.sim_sessions import scan_tree


@pytest.fixture(scope="session")
def sim_session_12(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return scan_tree(12, tmp_path_factory.mktemp("sessions"), frames=4)
