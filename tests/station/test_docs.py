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
    [tests] = [ln for ln in head.splitlines()
               if ln.startswith("bash scripts/setup.sh --dev && ")]
    command = tests.removeprefix("bash scripts/setup.sh --dev && ")
    assert command.startswith(".venv/bin/python -m pytest -q")
    # CI runs exactly the README's test command (the suite, its flags included).
    ci = (ROOT / ".ci" / "run").read_text().splitlines()
    assert "bash scripts/setup.sh --dev" in ci and command in ci


def test_every_doc_the_readme_links_exists() -> None:
    import re

    readme = (ROOT / "README.md").read_text()
    for link in re.findall(r"\]\((docs/[^)]+)\)", readme):
        path, _, anchor = link.partition("#")
        assert (ROOT / path).is_file(), link
        if anchor:  # a heading of that doc, as GitHub makes its anchor
            headings = re.findall(r"^#+ (.+)$", (ROOT / path).read_text(), flags=re.M)
            slugs = {re.sub(r"[^\w\- ]", "", h.strip().lower()).replace(" ", "-")
                     for h in headings}
            assert anchor in slugs, link


def _local_links(path: Path) -> list[str]:
    import re

    text = re.sub(r"```.*?```", "", path.read_text(), flags=re.S)  # code is not links
    links = re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", text)
    return [link for link in links if "://" not in link and not link.startswith("mailto:")]


def test_no_link_in_the_docs_points_nowhere() -> None:
    pages = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
    assert len(pages) > 10
    broken = [f"{page.relative_to(ROOT)} -> {link}" for page in pages
              for link in _local_links(page) if not (page.parent / link).exists()]
    assert not broken, broken


def test_the_link_check_sees_a_broken_link(tmp_path: Path) -> None:
    page = tmp_path / "page.md"
    page.write_text("[a](missing.md) [b](https://example.org) [c](page.md#top)\n"
                    "```\n[d](in-code.md)\n```\n")
    assert _local_links(page) == ["missing.md", "page.md"]


def test_the_architecture_doc_states_the_layers_the_contracts_enforce() -> None:
    try:
        import tomllib
    except ModuleNotFoundError:  # Python 3.10
        import tomli as tomllib

    contracts = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["importlinter"]
    layers = next(c["layers"] for c in contracts["contracts"] if c["type"] == "layers")
    stated = " ".join((ROOT / "docs" / "architecture.md").read_text().split())
    assert f"`{' > '.join(layers)}`" in stated, " > ".join(layers)
