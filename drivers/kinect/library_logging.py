"""libfreenect2's own console logging ("[Info] [Freenect2Impl] ..." on every command),
silenced unless the station logs at DEBUG (`-v`).

The binding's logger API (pylibfreenect2/__init__.py, libfreenect2.pyx): LoggerLevel
(NONE, Error, Warning, Info, Debug), createConsoleLogger(level), setGlobalLogger(logger);
setGlobalLogger(None) disables libfreenect2's logging altogether.
"""

from __future__ import annotations

import logging
from typing import Any

logger = logging.getLogger(__name__)


def configure_library_logging(module: Any, verbose: bool | None = None) -> str:
    """Quiet libfreenect2, or (verbose; default: whether this package logs at DEBUG)
    let it print at Debug level. Returns what was done; a binding without the logger API
    is left as it is."""
    if verbose is None:
        verbose = logger.isEnabledFor(logging.DEBUG)
    if not all(hasattr(module, n) for n in ("setGlobalLogger", "createConsoleLogger",
                                            "LoggerLevel")):
        return "unchanged (no logger API in this pylibfreenect2)"
    try:
        if verbose:
            module.setGlobalLogger(module.createConsoleLogger(module.LoggerLevel.Debug))
            return "debug"
        module.setGlobalLogger(None)
        return "silenced"
    except Exception as exc:  # a binding that differs: its logging is not worth failing for
        logger.debug("could not configure libfreenect2's logging: %s", exc)
        return f"unchanged ({exc})"
