"""A tree whose top the camera did not see: the scan is processed to CHECK, the cut's
reason naming the view whose picture ended the branch (pipeline.image_edge)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from benchmarks.sim_sessions import scan_tree
from station.processing import process_session

pytestmark = pytest.mark.slow

# The camera pitched 10 deg down: its picture's top edge (30 deg above its axis) passes
# under standard tree 12's highest primary on the near side.
PITCHED_DOWN = ("rig.camera_pitch_deg=-10",)


@pytest.fixture(scope="module")
def pitched_session(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return scan_tree(12, tmp_path_factory.mktemp("sessions"), frames=4,
                     overrides=PITCHED_DOWN)


def test_a_primary_out_of_the_cameras_picture_is_a_check(pitched_session: Path,
                                                         tmp_path: Path) -> None:
    outcome = process_session(pitched_session, tmp_path / "r", overrides=list(PITCHED_DOWN))
    assert outcome.verdict_level == "check"
    points = json.loads((tmp_path / "r" / "pruning_points.json").read_text())["points"]
    cut_off = [p for p in points if any("edge of view" in r for r in p["flag_reasons"])]
    assert len(cut_off) == 1 and "far_end_unseen" in cut_off[0]["flags"]
    assert "edge of view 000's picture" in outcome.verdict
    # With the test off (analysis.flag_image_edge_reach=0) nothing else saw it.
    off = process_session(pitched_session, tmp_path / "off",
                          overrides=[*PITCHED_DOWN, "analysis.flag_image_edge_reach=0"])
    assert "picture" not in off.verdict
