"""The compile cache of the numeric core, keyed by the kernel sources.

numba's own cache checks the file that defines a function, not the files whose
functions it inlined: after an edit to :mod:`arm_sim.kernels`, a cached
:mod:`arm_control.kernels` function would still run the old machine code.  And
it keys the cache by the file's directory, so the tests (importing ``src/``)
and the nodes (importing ``install/``) would compile twice.

Here each kernel module registers itself, with the kernel files it inlines,
before it defines a kernel (:func:`register`); its functions are cached under
``<cache root>/<key>/`` where the key hashes the contents of the module and of
every file it depends on (and numba's version).  Any edit to any of them gives a
new key, hence a fresh compile; the same sources give the same key wherever
they are installed.  The root is ``$ARM_KERNEL_CACHE``, else
``$XDG_CACHE_HOME/arm/kernels``, else ``~/.cache/arm/kernels``; old keys are
left there (``make clean-cache`` removes them all).
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Sequence
from pathlib import Path

import numba
from numba.core import caching

__all__ = ["CACHE_ENV", "cache_dir", "cache_root", "register"]

CACHE_ENV = "ARM_KERNEL_CACHE"

_KEYS: dict[str, str] = {}  # real path of a registered kernel module -> its key


def cache_root() -> Path:
    """Where the kernel caches live (see the module doc)."""
    env = os.environ.get(CACHE_ENV)
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "arm" / "kernels"


def _key(files: Sequence[str]) -> str:
    h = hashlib.sha256(numba.__version__.encode())
    for f in files:
        h.update(b"\0")
        h.update(Path(f).read_bytes())
    return h.hexdigest()[:20]


def register(module_file: str, depends: Sequence[str] = ()) -> str:
    """Cache the kernels of ``module_file`` under the key of its contents and of the
    kernel files ``depends`` (those whose functions it inlines); returns the key."""
    key = _key([module_file, *depends])
    _KEYS[os.path.realpath(module_file)] = key
    return key


def cache_dir(module_file: str) -> Path:
    """The cache directory of a registered kernel module."""
    return cache_root() / _KEYS[os.path.realpath(module_file)]


class _SourceKeyedLocator(caching._CacheLocator):
    """numba cache locator for the registered kernel modules (others: numba's own)."""

    def __init__(self, py_func, py_file: str) -> None:
        self._lineno = py_func.__code__.co_firstlineno
        self._key = _KEYS[os.path.realpath(py_file)]
        self._path = str(cache_root() / self._key)

    def get_cache_path(self) -> str:
        return self._path

    def get_source_stamp(self) -> str:
        return self._key

    def get_disambiguator(self) -> str:
        return str(self._lineno)

    @classmethod
    def from_function(cls, py_func, py_file):
        if os.path.realpath(py_file) not in _KEYS:
            return None
        self = cls(py_func, py_file)
        try:
            self.ensure_cache_path()
        except OSError:  # not writable: numba's next locator
            return None
        return self


_IMPL = getattr(caching, "CacheImpl", None) or caching._CacheImpl  # numba >= 0.60: public
if _SourceKeyedLocator not in _IMPL._locator_classes:
    _IMPL._locator_classes.insert(0, _SourceKeyedLocator)
