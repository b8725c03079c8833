"""The version is written once (station/_version.py) and read without importlib.metadata."""

from __future__ import annotations

import subprocess
import sys
from importlib import metadata

import station


def test_installed_metadata_carries_the_package_version() -> None:
    assert metadata.version("jujube-station") == station.__version__


def test_importing_the_package_does_not_load_the_metadata_machinery() -> None:
    code = ("import sys, station; v = station.__version__; "
            "print('importlib.metadata' in sys.modules, v)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.split()
    assert out == ["False", station.__version__]
