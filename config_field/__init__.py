"""The one way to declare a configuration field (a leaf package: imports no other
project package, so every layer's typed config uses it).

    @dataclass(frozen=True)
    class CleaningConfig:
        sor_k: int = opt(40, "Statistical Outlier Removal neighbours k (paper: 40)", min=1)

`doc` is the key's one-line meaning (docs/configuration-keys.md); the keywords are the
validation the station applies to TOML and `--set` values (station/config_schema.py):
"min", "max" (inclusive bounds), "choices", "length", "min_length".
"""

from __future__ import annotations

from dataclasses import field
from typing import Any

__all__ = ["opt"]


def opt(default: Any, doc: str, **limits: Any) -> Any:
    """A dataclass field with its default, its documentation and its limits."""
    return field(default=default, metadata={"doc": doc, **limits})
