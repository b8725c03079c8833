import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_configuration_key_reference_is_current() -> None:
    generated = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "config_reference.py")],
        capture_output=True, text=True, check=True, cwd=ROOT,
    ).stdout
    on_disk = (ROOT / "docs" / "configuration-keys.md").read_text()
    assert generated == on_disk, "regenerate docs/configuration-keys.md (scripts/)"


def test_readme_starts_with_the_two_commands() -> None:
    head = (ROOT / "README.md").read_text().split("\n## ", 1)[0]
    assert "bash scripts/setup.sh && .venv/bin/station scan --tree 12 --sim" in head
    assert "bash scripts/setup.sh --dev && .venv/bin/python -m pytest -q" in head
    ci = (ROOT / ".ci" / "run").read_text()
    assert "bash scripts/setup.sh --dev" in ci and ".venv/bin/python -m pytest -q" in ci


def test_every_doc_the_readme_links_exists() -> None:
    import re

    readme = (ROOT / "README.md").read_text()
    for link in re.findall(r"\]\((docs/[^)]+)\)", readme):
        assert (ROOT / link).is_file(), link
