"""The run key that decides whether a batch result is current, and sweep variants."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from station.batch_runs import TaskSpec, Variant, run_key, sweep_variants
from station.config import load_config
from station.errors import ConfigError, SessionError


def _session(tmp_path: Path, serial: str = "CAM1") -> Path:
    s = tmp_path / "tree-0001" / "20260101T000000Z"
    s.mkdir(parents=True)
    (s / "manifest.json").write_text(json.dumps(
        {"config": {"rig": {"camera_pitch_deg": 2.0}},
         "devices": {"camera": {"serial": serial}}}))
    return s


def _key(session: Path, *overrides: str, variant: Variant | None = None) -> str:
    return run_key(TaskSpec(str(session), variant or Variant(), None, overrides))


def test_key_follows_configuration_manifest_and_calibration(tmp_path: Path) -> None:
    s = _session(tmp_path)
    base = _key(s)
    assert _key(s) == base  # deterministic
    assert _key(s, "skeleton.search_radius=0.082") == base  # the default, resolved: same
    assert _key(s, "skeleton.search_radius=0.1") != base
    assert _key(s, variant=Variant("results-x", ("processing.seed=3",))) != base
    manifest = json.loads((s / "manifest.json").read_text())
    manifest["config"]["rig"]["camera_pitch_deg"] = 3.0
    (s / "manifest.json").write_text(json.dumps(manifest))
    changed = _key(s)
    assert changed != base
    cal = load_config().calibration.root_path() / "CAM1"  # the test's own store (conftest)
    cal.mkdir(parents=True)
    (cal / "platform.json").write_text("{}")
    assert _key(s) != changed  # a new calibration of this camera
    assert _key(s, "calibration.use=false") != _key(s)


def test_key_of_a_missing_manifest_is_a_session_error(tmp_path: Path) -> None:
    with pytest.raises(SessionError):
        _key(tmp_path)


def test_sweep_variants_name_every_combination() -> None:
    one = sweep_variants(["skeleton.search_radius=0.06, 0.082,0.1"])
    assert [v.name for v in one] == ["results-skeleton.search_radius=0.06",
                                     "results-skeleton.search_radius=0.082",
                                     "results-skeleton.search_radius=0.1"]
    assert one[1].overrides == ("skeleton.search_radius=0.082",)
    two = sweep_variants(["a.b=1,2", "c.d=x"])
    assert [v.name for v in two] == ["results-a.b=1+c.d=x", "results-a.b=2+c.d=x"]
    assert two[0].values == {"a.b": "1", "c.d": "x"}
    for bad in ("skeleton.search_radius", "=1,2", "a.b=", "a.b=1/2"):
        with pytest.raises(ConfigError):
            sweep_variants([bad])
