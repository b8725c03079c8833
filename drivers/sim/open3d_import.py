"""Open3D for the simulator's ray casting, imported without its Plotly/Dash viewer.

`import open3d` always runs `open3d.visualization.draw_plotly`, which imports
`plotly.graph_objects` and `dash`: 0.5-0.8 s of its 1.3-1.5 s import on this machine
class, for a notebook viewer the simulator never calls. While Open3D is imported, those
two packages are stood in for by empty modules and removed again afterwards, so that any
later `import plotly` or `import dash` gets the real package; only Open3D's own
`draw_plotly` keeps the stand-ins (calling it fails). When Plotly or Dash is already
imported, or the stand-ins do not satisfy this Open3D version, the import is the plain one.
"""

from __future__ import annotations

import sys
import types
from typing import Any

_STANDING_IN = ("plotly", "plotly.graph_objects", "dash")


def import_open3d() -> Any:
    """The `open3d` module (imported once per process)."""
    if "open3d" in sys.modules or any(name in sys.modules for name in _STANDING_IN):
        import open3d

        return open3d
    stand_ins = {name: types.ModuleType(name) for name in _STANDING_IN}
    stand_ins["plotly"].graph_objects = stand_ins["plotly.graph_objects"]  # type: ignore[attr-defined]
    for attr in ("html", "dcc", "Dash"):  # what draw_plotly takes from dash
        setattr(stand_ins["dash"], attr, None)
    sys.modules.update(stand_ins)
    try:
        import open3d
    except ImportError:  # this version needs more of them: import it plainly
        for name in [n for n in sys.modules if n == "open3d" or n.startswith("open3d.")]:
            del sys.modules[name]
        _remove(stand_ins)
        import open3d
    finally:
        _remove(stand_ins)
    return open3d


def _remove(stand_ins: dict[str, types.ModuleType]) -> None:
    for name, module in stand_ins.items():
        if sys.modules.get(name) is module:
            del sys.modules[name]
