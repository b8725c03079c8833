"""Synthetic two-view scenes (tests/pipeline/synthetic_views.py), cleaned and registered
once per test process: several tests, here and in other modules, assert their own claims
on the same scene and the same registration (a fallback registration costs 0.5-2 s of
CPU). Results are shared, so a test must not change what it is given."""

from __future__ import annotations

import numpy as np

from pipeline.cleaning import CleaningConfig, clean_view
from pipeline.registration import RegistrationConfig, RegistrationResult, register_two_views
from tests.pipeline import synthetic_views as sv

_views: dict[tuple[object, ...], sv.TwoViews] = {}
# Keyed by id(): each entry keeps its TwoViews alive, so an id is never reused.
_cleaned: dict[int, tuple[sv.TwoViews, np.ndarray, np.ndarray]] = {}
_registered: dict[tuple[int, str], tuple[sv.TwoViews, RegistrationResult]] = {}


def _frozen(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False  # shared: no test may change what the others see
    return a


def _key(value: object) -> object:
    if isinstance(value, np.ndarray):
        return (value.shape, value.dtype.str, value.tobytes())
    if isinstance(value, (tuple, list)):
        return tuple(_key(v) for v in value)
    return value


def two_views(seed: int, balls: np.ndarray = sv.BALL_CENTRES, **kwargs: object) -> sv.TwoViews:
    """`sv.two_views(seed, balls, **kwargs)`, built once for the same arguments."""
    key = (seed, _key(balls), *sorted((k, _key(v)) for k, v in kwargs.items()))
    if key not in _views:
        tv = sv.two_views(seed, balls, **kwargs)  # type: ignore[arg-type]
        _views[key] = sv.TwoViews(*(_frozen(a) for a in (tv.view0, tv.labels0, tv.view180,
                                                         tv.labels180, tv.true_transform)))
    return _views[key]


def cleaned(tv: sv.TwoViews) -> tuple[np.ndarray, np.ndarray]:
    """Both views after the default cleaning (seed 0), as registration gets them."""
    hit = _cleaned.get(id(tv))
    if hit is None:
        c0 = clean_view(tv.view0, None, CleaningConfig(), seed=0)
        c180 = clean_view(tv.view180, None, CleaningConfig(), seed=0)
        hit = _cleaned[id(tv)] = (tv, _frozen(tv.view0[c0.kept_indices]),
                                  _frozen(tv.view180[c180.kept_indices]))
    return hit[1], hit[2]


def register(tv: sv.TwoViews, config: RegistrationConfig | None = None) -> RegistrationResult:
    """View 180 registered onto view 0 with `config`, once per scene and configuration
    (the configuration's repr names every field, nested ones included)."""
    config = config or RegistrationConfig()
    key = (id(tv), repr(config))
    hit = _registered.get(key)
    if hit is None:
        v0, v180 = cleaned(tv)
        hit = _registered[key] = (tv, register_two_views(
            v0, v180, sv.BALL_RADIUS, np.pi, config, 0, camera_position=tuple(sv.CAMERA0)))
    return hit[1]
