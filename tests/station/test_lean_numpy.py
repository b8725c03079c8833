"""The processing path imports scipy without running numpy's unused submodules, and they
stay real for anyone who uses them afterwards."""

from __future__ import annotations

import json
import subprocess
import sys

_PROBE = """
import json, sys
import station.processing  # imports scipy.spatial (cleaning's cKDTree)
ran = {name: name in sys.modules for name in
       ("scipy._lib.array_api_compat.numpy", "numpy.f2py.crackfortran",
        "numpy.testing._private.utils", "unittest", "numpy.polynomial.polynomial")}
import numpy
import numpy.testing as nt
nt.assert_allclose(numpy.ones(2), [1.0, 1.0])
works = {
    "testing": nt is numpy.testing and "numpy.testing._private.utils" in sys.modules,
    "polynomial": float(numpy.polynomial.Polynomial([1.0, 2.0])(2.0)) == 5.0,
    "f2py": callable(numpy.f2py.run_main),
    "ctypeslib": callable(numpy.ctypeslib.as_array),
}
print(json.dumps([ran, works]))
"""

_ALREADY_IMPORTED = """
import json, sys
import numpy.testing
real = sys.modules["numpy.testing"]
import station.lean_numpy  # defers at import
lazy = [n for n in ("numpy.f2py", "numpy.testing", "numpy.polynomial", "numpy.ctypeslib")
        if type(sys.modules[n]).__name__ == "_LazyModule"]
print(json.dumps([lazy, sys.modules["numpy.testing"] is real]))
"""


def _run(code: str) -> list:
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120, check=True)
    return json.loads(run.stdout.splitlines()[-1])


def test_processing_imports_scipy_without_numpys_unused_modules_which_stay_usable() -> None:
    ran, works = _run(_PROBE)
    assert ran == {"scipy._lib.array_api_compat.numpy": True,  # scipy's wrapper did run
                   "numpy.f2py.crackfortran": False, "numpy.testing._private.utils": False,
                   "unittest": False, "numpy.polynomial.polynomial": False}
    assert works == {"testing": True, "polynomial": True, "f2py": True, "ctypeslib": True}


def test_a_module_already_imported_is_left_alone() -> None:
    lazy, same = _run(_ALREADY_IMPORTED)
    assert lazy == ["numpy.f2py", "numpy.polynomial", "numpy.ctypeslib"]
    assert same
