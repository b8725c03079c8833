from pathlib import Path

from typer.testing import CliRunner

from station.cli.app import app

FIXTURES = Path(__file__).resolve().parents[2] / "fixtures"


def test_the_fixture_cloud_gives_its_three_primaries(tmp_path: Path) -> None:
    result = CliRunner().invoke(app, ["process", "--cloud", str(FIXTURES / "tree12_merged.ply"),
                                      "--out", str(tmp_path / "r")], env={"COLUMNS": "300"})
    assert result.exit_code == 0, result.stderr
    assert "3 primary branches, 3 pruning points" in result.stderr
