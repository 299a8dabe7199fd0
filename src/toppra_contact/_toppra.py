"""toppra, imported without the plotting library it imports for methods a plan never calls.

toppra's ``toppra/algorithm/algorithm.py`` and ``toppra/parametrizer.py`` import ``matplotlib.pyplot`` at
module level, for their plotting methods (``plot_parametrization``, ``inspect``). With matplotlib's
figures, fonts, images and backends that is a third of toppra's import (0.67 s against 0.45 s without)
and 0.14 s of every process that plans (``toppra-contact plan --json`` of the UR5 wipe: 0.95 s against
0.81 s; docs/performance.md).

While toppra is imported here, :data:`sys.modules` holds stand-ins for ``matplotlib`` and
``matplotlib.pyplot``; toppra's two modules bind the second as their ``plt``. On the first name asked
of it, the stand-in imports the real ``matplotlib.pyplot`` and hands the name over, so toppra's plots
work as before. Right after toppra's import both stand-ins leave :data:`sys.modules`: any later
``import matplotlib`` or ``import matplotlib.pyplot``, ours or the user's, gets the real modules.
Where matplotlib or toppra is imported already, nothing is put in place. (The stand-ins are in
:data:`sys.modules` for the length of toppra's import, a few tenths of a second once per process:
another thread that imports matplotlib in those moments would get them.)

Every module of the package that imports toppra imports this one first
(``tests/test_cli_startup.py`` checks both).
"""

from __future__ import annotations

import importlib
import sys
import types
from typing import Any


class _Pyplot(types.ModuleType):
    """``matplotlib.pyplot`` for toppra's plotting methods, imported on their first use."""

    def __getattr__(self, name: str) -> Any:
        if name.startswith("__"):  # the import system's and pickle's questions, not toppra's
            raise AttributeError(name)
        return getattr(importlib.import_module("matplotlib.pyplot"), name)


def _import_toppra() -> types.ModuleType:
    """``import toppra``, with the stand-ins in :data:`sys.modules` for its length (none if it or matplotlib is in)."""
    names = ("matplotlib", "matplotlib.pyplot")
    if "toppra" in sys.modules or any(name in sys.modules for name in names):
        return importlib.import_module("toppra")
    pyplot = _Pyplot("matplotlib.pyplot", "toppra's plt: the real matplotlib.pyplot on first use")
    package = types.ModuleType("matplotlib")
    package.pyplot = pyplot  # what `import matplotlib.pyplot as plt` binds as plt
    stand_ins = {"matplotlib": package, "matplotlib.pyplot": pyplot}
    for name, module in stand_ins.items():
        module.__spec__ = None  # read by the import system: a module being imported has a spec
        sys.modules[name] = module
    try:
        return importlib.import_module("toppra")
    finally:
        for name, module in stand_ins.items():
            if sys.modules.get(name) is module:
                del sys.modules[name]


toppra = _import_toppra()
