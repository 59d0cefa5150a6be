"""The compile cache of the numeric core, keyed by the kernel sources.

numba's own cache checks the file that defines a function, not the files whose
functions it inlined: after an edit to :mod:`arm_sim.kernels`, a cached
:mod:`arm_control.kernels` function would still run the old machine code.  And
it keys the cache by the file's directory, so the tests (importing ``src/``)
and the nodes (importing ``install/``) would compile twice.

Here each kernel module registers itself before it defines a kernel
(:func:`register`); its functions are cached under ``<cache root>/<key>/`` where
the key hashes the module's contents, numba's version and the keys of every kernel
module and of every other module it imports (the project's, not Python's or an
installed distribution's) (read from its
top-level imports, followed through the modules that are not kernel modules: a
package's ``__init__`` that re-exports, a module of constants that numba freezes
into the machine code).  No list of dependencies is kept by
hand: a kernel can only inline what its module imports.  Any edit to any of them
gives a new key, hence a fresh compile; the same sources give the same key
wherever they are installed.  The root is ``$ARM_KERNEL_CACHE``, else
``$XDG_CACHE_HOME/arm/kernels``, else ``~/.cache/arm/kernels``; old keys are
left there (``make clean-cache`` removes them all).
"""

from __future__ import annotations

import ast
import hashlib
import os
import sys
import sysconfig
from pathlib import Path

import numba
from numba.core import caching

__all__ = ["CACHE_ENV", "cache_dir", "cache_root", "dependencies", "njit", "register"]

CACHE_ENV = "ARM_KERNEL_CACHE"

_KEYS: dict[str, str] = {}  # real path of a registered kernel module -> its key


def cache_root() -> Path:
    """Where the kernel caches live (see the module doc)."""
    env = os.environ.get(CACHE_ENV)
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "arm" / "kernels"


def njit(fn):
    """Compile ``fn`` in nopython mode, cached on disk (the core's one decorator).

    Kernels are inlined where another kernel calls them: a call between compiled
    functions passes each array with reference counting, which for the 3-link arm
    costs more than the arithmetic.
    """
    return numba.njit(cache=True, nogil=True, inline="always")(fn)


def _real(path: str) -> str:
    return os.path.realpath(path)


def _module_name(path: str) -> str | None:
    real = _real(path)
    for name, mod in list(sys.modules.items()):
        f = getattr(mod, "__file__", None)
        if f and _real(f) == real:
            return name
    return None


def _imported(path: str) -> list[str]:
    """The modules a file imports at its top level, relative imports resolved:
    ``from a import b`` is ``a.b`` where that is a module, else ``a`` (whose attribute
    ``b`` is); a package's ``__init__`` is not imported by importing its modules."""
    name = _module_name(path) or ""
    package = name if path.endswith("__init__.py") else name.rpartition(".")[0]
    names: list[str] = []
    for node in ast.parse(Path(path).read_bytes()).body:
        if isinstance(node, ast.Import):
            names += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = package.split(".")
                up = parts[: len(parts) - node.level + 1]
                base = ".".join([*up, base] if base else up)
            subs = [f"{base}.{a.name}" for a in node.names]
            modules = [n for n in subs if n in sys.modules]
            names += modules if len(modules) == len(subs) else [base, *modules]
    return [n for n in names if n in sys.modules]


def _library(path: str) -> bool:
    """Whether a file is Python's or an installed distribution's (not followed)."""
    real = _real(path)
    return any(real.startswith(root + os.sep) for root in _LIBRARY_ROOTS)


_LIBRARY_ROOTS = sorted(
    {
        _real(sysconfig.get_paths(vars=v)[k])
        for v in ({}, {"base": sys.base_prefix, "platbase": sys.base_exec_prefix})
        for k in ("stdlib", "platstdlib", "purelib", "platlib")
    }
)


def dependencies(module_file: str) -> dict[str, str]:
    """What the kernels of ``module_file`` may inline or freeze as constants: the modules
    it imports, directly or through others (a package's ``__init__`` that re-exports, a
    module of constants), Python's own and the installed distributions' aside.  Real path -> the key of a
    registered kernel module, or the digest of another module's source."""
    found: dict[str, str] = {}
    todo = [module_file]
    while todo:
        for name in _imported(todo.pop()):
            f = getattr(sys.modules[name], "__file__", None)
            if not f or not f.endswith(".py") or _library(f):
                continue
            real = _real(f)
            if real in found or real == _real(module_file):
                continue
            if real in _KEYS:  # its key covers what it imports
                found[real] = _KEYS[real]
            else:
                found[real] = hashlib.sha256(Path(f).read_bytes()).hexdigest()[:20]
                todo.append(f)
    return found


def register(module_file: str) -> str:
    """Cache the kernels of ``module_file`` under the key of its contents and of the
    kernel modules it imports (:func:`dependencies`); returns the key.  Call it after
    the module's imports and before its first kernel."""
    h = hashlib.sha256(numba.__version__.encode())
    h.update(Path(module_file).read_bytes())
    for key in sorted(dependencies(module_file).values()):
        h.update(b"\0" + key.encode())
    key = h.hexdigest()[:20]
    _KEYS[_real(module_file)] = key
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
