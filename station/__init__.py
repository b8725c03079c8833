"""Jujube Station: controller, session store, configuration and CLI."""

from station._version import __version__

# `station/_version.py` holds the version and pyproject.toml reads it from there
# (setuptools' dynamic version), so a result is stamped without importlib.metadata:
# looking the installed version up cost about 34 ms of every command's start (issue 11).
__all__ = ["__version__"]
