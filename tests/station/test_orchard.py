"""`station orchard`: one row per tree (its latest session), second looks first, links."""

from __future__ import annotations

import csv
import json
import re
from pathlib import Path

from typer.testing import CliRunner

from station import __version__
from station.cli import exit_codes
from station.cli.app import app

runner = CliRunner()


def _session(root: Path, tree: int, time: str, outcome: dict | None) -> Path:
    s = root / f"tree-{tree:04d}" / time
    s.mkdir(parents=True)
    (s / "manifest.json").write_text(json.dumps(
        {"tree_id": tree, "created_utc": time, "simulated": True, "status": "complete"}))
    if outcome is not None:
        (s / "results").mkdir()
        (s / "results" / "report.html").write_text("<html></html>")
        (s / "results" / "result.json").write_text(json.dumps(
            {"software": {"version": __version__}, "outcome": outcome}))
    return s


def _outcome(level: str, primaries: int, verdict: str) -> dict:
    return {"verdict_level": level, "verdict": verdict, "primaries": primaries,
            "pruning_points": primaries, "registration": "balls",
            "max_ball_residual_m": 0.0012}


def test_orchard_table_and_page(tmp_path: Path) -> None:
    root = tmp_path / "root"
    _session(root, 1, "20260101T000000Z", _outcome("fail", 0, "no primary branch found"))
    _session(root, 2, "20260101T000000Z", _outcome("check", 1, "1 primary; CHECK: only 1"))
    _session(root, 2, "20260102T000000Z", _outcome("ok", 3, "3 primary branches"))  # latest
    _session(root, 3, "20260101T000000Z", _outcome("ok", 4, "4 primary branches"))
    _session(root, 4, "20260101T000000Z", _outcome("check", 1, "CHECK: only 1 primary"))
    _session(root, 5, "20260101T000000Z", None)  # captured, never processed
    result = runner.invoke(app, ["orchard", str(root)])
    assert result.exit_code == exit_codes.OK, result.stderr
    assert result.stdout.strip().splitlines()[-1] == str(root / "orchard.html")

    rows = list(csv.DictReader((root / "orchard.csv").open()))
    assert [(r["tree_id"], r["verdict"]) for r in rows] == [
        ("1", "fail"), ("5", "unprocessed"), ("4", "check"), ("2", "ok"), ("3", "ok")]
    tree2 = rows[3]
    assert tree2["session"] == "tree-0002/20260102T000000Z"
    assert tree2["primaries"] == "3" and tree2["pruning_points"] == "3"
    assert tree2["registration"] == "balls" and tree2["max_ball_residual_mm"] == "1.2"
    assert "1 older session" in tree2["flags"] and "simulated" in tree2["flags"]
    assert rows[1]["report"] == "" and "no results" in rows[1]["reasons"]

    page = (root / "orchard.html").read_text()
    links = re.findall(r'<a href="([^"]+)">', page)
    assert len(links) == 4 and all((root / link).is_file() for link in links)
    assert "http" not in page and "<script>" in page  # self-contained, sortable
    assert page.index(">1</a>") < page.index(">4</a>") < page.index(">3</a>")


def test_orchard_written_elsewhere_links_back(tmp_path: Path) -> None:
    root = tmp_path / "root"
    _session(root, 7, "20260101T000000Z", _outcome("ok", 3, "3 primary branches"))
    out = tmp_path / "views"
    assert runner.invoke(app, ["orchard", str(root), "--out", str(out)]).exit_code == 0
    link = re.findall(r'<a href="([^"]+)">', (out / "orchard.html").read_text())[0]
    assert (out / link).resolve() == (root / "tree-0007/20260101T000000Z/results/report.html")


def test_orchard_of_nothing_is_one_line(tmp_path: Path) -> None:
    result = runner.invoke(app, ["orchard", str(tmp_path)])
    assert result.exit_code == exit_codes.BAD_INPUT
    assert "holds no session" in result.stderr and "Traceback" not in result.stderr
