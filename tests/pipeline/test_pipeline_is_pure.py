"""The pipeline is pure computation: no I/O, no printing, no user interface.

The layers (who may import whom) are import-linter's contracts in pyproject.toml, run by
.ci/run; this checks what those cannot express: calls and third-party imports.
"""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
IO_PACKAGES = {"typer", "rich", "serial", "subprocess", "socket", "shutil"}
IO_CALLS = {"print", "open", "input"}


def _imports(tree: ast.AST) -> set[str]:
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
    return names


def _called_names(tree: ast.AST) -> set[str]:
    return {node.func.id for node in ast.walk(tree)
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Name)}


def test_pipeline_does_no_io_and_never_prints() -> None:
    paths = sorted((ROOT / "pipeline").rglob("*.py"))
    assert len(paths) > 10  # the walk found the package
    for path in paths:
        tree = ast.parse(path.read_text())
        io_imports = {name.split(".")[0] for name in _imports(tree)} & IO_PACKAGES
        assert not io_imports, f"{path.relative_to(ROOT)} imports {io_imports}"
        calls = _called_names(tree) & IO_CALLS
        assert not calls, f"{path.relative_to(ROOT)} does I/O: {calls}"


def test_the_check_sees_io() -> None:
    tree = ast.parse("import rich\n\ndef f():\n    print(open('x').read())\n")
    assert _imports(tree) == {"rich"}
    assert _called_names(tree) >= {"print", "open"}
