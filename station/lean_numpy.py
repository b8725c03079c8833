"""Numpy submodules that scipy's import loads and the station never uses, made lazy.

`import scipy.spatial` (cKDTree, which cleaning and every later step use) goes through
scipy's vendored array_api_compat, whose numpy wrapper does `from numpy import *`.
numpy 2 lists its lazy submodules in `__all__`, so that one line also imports
numpy.f2py, numpy.testing (unittest with it), numpy.polynomial and numpy.ctypeslib,
which nothing on the processing path uses: about 0.1 s of every `station process`
start on this machine class (issue 11, docs/performance.md). numpy.ma is not among
them: `np.median` uses it, and the pipeline's threads may call that first together
(a lazy module is not safe to load from two threads at once before Python 3.12).

Registering them first through importlib's `LazyLoader` (the standard library's lazy
import recipe) binds the names without running the modules. The first attribute use of
one runs it for real, so a caller that does use, say, numpy.testing gets the real module.
A module already imported, or a process where scipy's wrapper already ran, is left alone.
"""

from __future__ import annotations

import importlib.util
import sys

UNUSED_NUMPY_MODULES = ("f2py", "testing", "polynomial", "ctypeslib")
SCIPY_NUMPY_WRAPPER = "scipy._lib.array_api_compat.numpy"


def defer_unused_numpy_modules() -> list[str]:
    """Make numpy's unused submodules lazy before scipy is imported; the names deferred."""
    if SCIPY_NUMPY_WRAPPER in sys.modules:
        return []  # too late to help: the wildcard import has run
    import numpy

    deferred = []
    for name in UNUSED_NUMPY_MODULES:
        full = f"numpy.{name}"
        if full in sys.modules:
            continue
        spec = importlib.util.find_spec(full)
        if spec is None or spec.loader is None:
            continue
        loader = importlib.util.LazyLoader(spec.loader)
        spec.loader = loader
        module = importlib.util.module_from_spec(spec)
        sys.modules[full] = module
        loader.exec_module(module)
        # As the import system would: numpy's own __getattr__ then never runs for it.
        setattr(numpy, name, module)
        deferred.append(full)
    return deferred


defer_unused_numpy_modules()
