"""Heavy modules imported when first used, so that ``import biped7`` stays light (python-control,
scipy.linalg and matplotlib take seconds to import; most scripts need one of them at most)."""
from __future__ import annotations

import importlib


class LazyModule:
    """Stands for the module ``name`` and imports it at the first attribute access:
    ``control = LazyModule("control")`` then ``control.lqr(...)``. An attribute that is a submodule
    (``scipy.linalg`` of ``LazyModule("scipy")``) is imported as well."""

    def __init__(self, name):
        self.__dict__["_name"] = name

    def __getattr__(self, attr):
        name = self.__dict__["_name"]
        mod = importlib.import_module(name)
        try:
            return getattr(mod, attr)
        except AttributeError:
            try:
                return importlib.import_module(f"{name}.{attr}")
            except ImportError:
                raise AttributeError(f"module {name!r} has no attribute {attr!r}") from None

    def __repr__(self):
        return f"<biped7 lazy module {self.__dict__['_name']!r}>"
