"""Production code never imports the simulators (except the --sim wiring) or tests."""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PRODUCTION = ("station", "pipeline", "drivers", "calibration", "geometry", "fileio")
SIM_WIRING = ROOT / "station" / "cli" / "sim_wiring.py"


def _imports(path: Path) -> set[str]:
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
    return names


def _files(package: str) -> list[Path]:
    return sorted((ROOT / package).rglob("*.py"))


def test_no_production_module_imports_tests() -> None:
    for package in PRODUCTION:
        for path in _files(package):
            bad = {n for n in _imports(path) if n.split(".")[0] in ("tests", "fixtures")}
            assert not bad, f"{path.relative_to(ROOT)} imports {bad}"


def test_only_the_sim_wiring_imports_the_simulators() -> None:
    for package in ("station", "pipeline", "calibration"):
        for path in _files(package):
            if path == SIM_WIRING:
                continue
            bad = {n for n in _imports(path) if n.startswith("drivers.sim")}
            assert not bad, f"{path.relative_to(ROOT)} imports {bad}"
    for path in _files("drivers"):
        if "sim" in path.relative_to(ROOT).parts:
            continue
        bad = {n for n in _imports(path) if n.startswith("drivers.sim")}
        assert not bad, f"{path.relative_to(ROOT)} imports {bad}"


def test_pipeline_is_pure() -> None:
    for path in _files("pipeline"):
        imports = _imports(path)
        assert not imports & {"station", "typer", "rich", "serial"}, path
        assert not any(n.startswith(("station", "drivers.sim", "drivers.grbl")) for n in imports)
        tree = ast.parse(path.read_text())
        calls = {
            node.func.id for node in ast.walk(tree)
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
        }
        assert not calls & {"print", "open", "input"}, f"{path.relative_to(ROOT)} does I/O"
