"""scripts/import_cycles.py finds every module cycle, and the project has none."""

import grimp

from scripts.import_cycles import PACKAGES, import_cycles


def _graph(edges: list[tuple[str, str]]) -> grimp.ImportGraph:
    graph = grimp.ImportGraph()
    for importer, imported in edges:
        graph.add_import(importer=importer, imported=imported)
    return graph


def test_cycles_are_found_whatever_their_length() -> None:
    graph = _graph([("a.x", "a.y"), ("a.y", "a.x"),  # two modules
                    ("b.p", "b.q"), ("b.q", "b.r"), ("b.r", "b.p"),  # three, through others
                    ("a.x", "b.p"), ("c.one", "a.x")])  # links that close no cycle
    assert sorted(import_cycles(graph)) == [["a.x", "a.y"], ["b.p", "b.q", "b.r"]]


def test_a_chain_is_no_cycle() -> None:
    assert import_cycles(_graph([("a", "b"), ("b", "c"), ("a", "c")])) == []


def test_the_project_has_no_import_cycle() -> None:
    graph = grimp.build_graph(*PACKAGES, cache_dir=None)
    assert len(graph.modules) > 100
    assert import_cycles(graph) == []
