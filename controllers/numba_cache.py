"""numba's on-disk cache, made to notice edits of the files a compiled function's code comes from.

numba keys a ``cache=True`` function's cached machine code on its own source file only. The
step kernels (:mod:`controllers.kernels`) compile the laws of :mod:`controllers.laws` and the
transition rules of :mod:`controllers.fsm` into their code, and ``bipedenv.steploop`` compiles
the kernels into its loop; without this module an edit of ``laws.py`` would leave both running
the old law from the cache (the Python controllers running the new one).

:func:`depends_on` records, for a module's file, the other source files its compiled functions
take code from; call it before the module's first ``@njit(cache=True)``. The cache of those
functions is then keyed on the contents of all of them (numba's own stamp of the file plus a
sha256 of each dependency). Files without recorded dependencies are cached as numba does.
"""

from __future__ import annotations

import functools
import hashlib
import os
from typing import Any

from numba.core import caching

__all__ = ["depends_on"]

_DEPENDENCIES: dict[str, tuple[str, ...]] = {}
_CacheLocator: Any = caching._CacheLocator
# numba >= 0.61 names it CacheImpl, earlier versions _CacheImpl
_CACHE_IMPL: Any = getattr(caching, "CacheImpl", None) or caching._CacheImpl


def depends_on(module_file: str, *sources: str) -> None:
    """The cached functions of ``module_file`` also compile code from ``sources`` (files)."""
    key = os.path.realpath(module_file)
    known = _DEPENDENCIES.get(key, ())
    _DEPENDENCIES[key] = known + tuple(os.path.realpath(s) for s in sources
                                       if os.path.realpath(s) not in known)


@functools.cache
def _digest(path: str, mtime: float, size: int) -> str:
    # keyed on (mtime, size) as numba's own stamp: an edit in a running process is re-read
    with open(path, "rb") as f:
        return hashlib.sha256(f.read()).hexdigest()


class _WithDependencies(_CacheLocator):
    """numba's own locator for the function's file, its stamp extended by the dependencies."""

    def __init__(self, inner: Any, sources: tuple[str, ...]) -> None:
        self._inner = inner
        self._sources = sources

    def ensure_cache_path(self) -> None:
        self._inner.ensure_cache_path()

    def get_cache_path(self) -> str:
        return str(self._inner.get_cache_path())

    def get_disambiguator(self) -> str:
        return str(self._inner.get_disambiguator())

    def get_source_stamp(self) -> Any:
        stamps = []
        for path in self._sources:
            st = os.stat(path)
            stamps.append(_digest(path, st.st_mtime, st.st_size))
        return self._inner.get_source_stamp(), tuple(stamps)

    @classmethod
    def from_function(cls, py_func: Any, py_file: str) -> _WithDependencies | None:
        sources = _DEPENDENCIES.get(os.path.realpath(py_file))
        if not sources:
            return None
        for other in _CACHE_IMPL._locator_classes:
            if other is cls:
                continue
            inner = other.from_function(py_func, py_file)
            if inner is not None:
                return cls(inner, sources)
        return None


if _WithDependencies not in _CACHE_IMPL._locator_classes:
    _CACHE_IMPL._locator_classes.insert(0, _WithDependencies)
