"""The simulator's Open3D import leaves Plotly and Dash out, and real for anyone after."""

from __future__ import annotations

import subprocess
import sys

_PROBE = """
import sys
from drivers.sim.open3d_import import import_open3d
o3d = import_open3d()
scene = o3d.t.geometry.RaycastingScene()  # what the simulator needs works
print("dash" in sys.modules, "plotly" in sys.modules)
import dash
import plotly.graph_objects as go
print(hasattr(dash, "Dash") and dash.Dash is not None, hasattr(go, "Figure"))
"""


def test_open3d_comes_without_plotly_and_dash_and_they_stay_importable() -> None:
    run = subprocess.run([sys.executable, "-c", _PROBE], capture_output=True, text=True,
                         timeout=120, check=True)
    before, after = run.stdout.split("\n")[:2]
    assert before == "False False"  # not imported with Open3D
    assert after == "True True"  # the real packages, not the stand-ins
