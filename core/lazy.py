"""Modules imported on first use: the heavy libraries of the plugin modules.

Every command imports the plugin modules to register the plugins (``hjvision plugins``,
``validate``, ``schema``), but only a run calls into ``scipy.ndimage``, ``scipy.sparse``
or ``scipy.fft`` (each 0.2-1 s to import here). A module-level
``ndimage = lazy_module("scipy.ndimage")`` reads like the import and defers it to the
first attribute use.
"""

from __future__ import annotations

import importlib
import types


class _LazyModule(types.ModuleType):
    def __getattr__(self, name: str):
        if name.startswith("__"):
            raise AttributeError(name)
        module = importlib.import_module(self.__name__)
        # later lookups find the attributes here and skip this method
        vars(self).update(vars(module))
        return getattr(module, name)

    def __repr__(self) -> str:
        return f"<module {self.__name__!r} (imported on first use)>"


def lazy_module(name: str) -> types.ModuleType:
    """The module ``name``, imported the first time one of its attributes is read."""
    return _LazyModule(name)
