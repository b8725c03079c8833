"""Jujube Station: controller, session store, configuration and CLI."""

from importlib import metadata

try:
    __version__ = metadata.version("jujube-station")  # pyproject.toml's, once installed
except metadata.PackageNotFoundError:  # a source tree that was never installed
    __version__ = "0+unknown"
