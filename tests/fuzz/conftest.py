"""Hypothesis profiles of the fuzz suite.

    pytest tests/fuzz                              # "ci": a small run, every parser
    HYPOTHESIS_PROFILE=long pytest tests/fuzz      # >= 10^4 cases per parser (README)

Every property: a valid result or the parser's own typed, one-line error; never another
exception; bounded time (the deadline) and memory (`bounded_memory`).
"""

from __future__ import annotations

import os
import tracemalloc
import warnings
from collections.abc import Iterator
from contextlib import contextmanager

from hypothesis import HealthCheck, settings

_COMMON = {"suppress_health_check": [HealthCheck.too_slow, HealthCheck.data_too_large,
                                     HealthCheck.function_scoped_fixture],
           "derandomize": False}
settings.register_profile("ci", max_examples=40, deadline=2000, **_COMMON)
settings.register_profile("medium", max_examples=500, deadline=5000, **_COMMON)
settings.register_profile("long", max_examples=10_000, deadline=5000, **_COMMON)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))

MAX_BYTES = 200 * 1024 * 1024  # no input of a few kB may cost more (numpy is traced too)


@contextmanager
def bounded_memory(limit: int = MAX_BYTES) -> Iterator[None]:
    """Peak traced memory under `limit`; a warning (it would reach the operator's
    terminal) fails the case too."""
    tracemalloc.start()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            yield
        _, peak = tracemalloc.get_traced_memory()
        assert peak < limit, f"peak {peak / 1e6:.0f} MB"
    finally:
        tracemalloc.stop()


def one_line(exc: BaseException) -> None:
    """A typed error a user reads: one line, not empty."""
    text = str(exc)
    assert text and "\n" not in text, repr(text)
