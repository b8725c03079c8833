"""Jujube Station: controller, session store, configuration and CLI."""

from __future__ import annotations

from functools import cache


@cache
def _installed_version() -> str:
    from importlib import metadata  # here, not at import: `import station` stays instant

    try:
        return metadata.version("jujube-station")  # pyproject.toml's, once installed
    except metadata.PackageNotFoundError:  # a source tree that was never installed
        return "0+unknown"


def __getattr__(name: str) -> str:
    # `station.__version__` is read from the package metadata when first asked for, so
    # that importing the package costs nothing (a Ctrl-C in the first moments of a
    # command finds the CLI's handler already in place).
    if name == "__version__":
        return _installed_version()
    raise AttributeError(f"module 'station' has no attribute {name!r}")
