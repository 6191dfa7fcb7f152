"""The package's one numba convention: kernels are plain Python functions over numpy arrays,
compiled on demand as a namespace of copies.

Small inputs run the plain functions interpreted and never pay the compile (20-40 s of CPU on
a machine's first run); tests run them interpreted too. Large inputs run the copies
:func:`njit_namespace` makes, compiled by numba with ``cache=True`` and calling one another
compiled.

Numba checks only a function's own source file before loading it from its disk cache, but a
compiled caller carries the code of every function it calls. So each copy's qualified name
(which names its cache entry) carries a digest of the contents of all the namespace's source
files: an edit to any of them gives new names, and a new cache entry, instead of the old
machine code (old entries stay in ``__pycache__`` until it is cleared; only a developer's
machine, where sources change, gathers them). Whether the cache holds a namespace's code is
told by a marker file written beside the cache once a kernel has compiled
(:func:`note_compiled`, :func:`is_compiled`): a hint, not a promise, since numba also
recompiles silently for another CPU.
"""

from __future__ import annotations

import hashlib
import types
from collections.abc import Iterable
from pathlib import Path


def njit_namespace(module_globals: dict, names: Iterable[str]) -> dict:
    """``module_globals`` with the plain functions ``names`` replaced by numba dispatchers
    (``cache=True``) whose globals are this new namespace, so they call one another compiled
    and the plain functions stay plain. The functions may come from several source files."""
    from numba import njit  # numba is slow to import; small inputs skip it

    names = tuple(names)
    tag = _sources_digest(module_globals[name] for name in names)
    ns = dict(module_globals)
    for name in names:
        f = module_globals[name]
        copy = types.FunctionType(f.__code__, ns, name, f.__defaults__)
        copy.__qualname__ = f"{name}_{tag}"
        ns[name] = njit(cache=True)(copy)
    return ns


def njit_modules(modules: Iterable[types.ModuleType]) -> dict:
    """:func:`njit_namespace` over the globals of ``modules`` merged (a later module's names
    win), compiling every function the modules define: the kernels and every helper they
    call, without a list of names to keep in step with the code."""
    modules = tuple(modules)
    names: dict = {}
    for module in modules:
        names.update(vars(module))
    own = {module.__name__ for module in modules}
    kernels = [
        name
        for name, f in names.items()
        if isinstance(f, types.FunctionType) and f.__module__ in own
    ]
    return njit_namespace(names, kernels)


def _sources_digest(functions: Iterable[types.FunctionType]) -> str:
    """16 hex digits of sha256 over the names and contents of the functions' source files."""
    digest = hashlib.sha256()
    for name in sorted({f.__code__.co_filename for f in functions}):
        digest.update(name.encode() + b"\0" + Path(name).read_bytes())
    return digest.hexdigest()[:16]


def _marker(dispatcher) -> Path:
    return Path(dispatcher.stats.cache_path) / f"{dispatcher.py_func.__qualname__}.compiled"


def note_compiled(dispatchers: Iterable[object]) -> None:
    """Leave a marker beside the cache of every dispatcher that has compiled code (numba
    writes its cache at compile time); the first call per dispatcher only touches the disk."""
    for d in dispatchers:
        if id(d) in _noted or not d.signatures:
            continue
        _noted.add(id(d))
        try:
            _marker(d).touch()
        except OSError:  # a read-only cache: the notice may then repeat, nothing worse
            pass


_noted: set[int] = set()


def is_compiled(dispatcher) -> bool:
    """Whether :func:`note_compiled` has marked ``dispatcher``'s current code compiled in the
    cache numba uses now (``NUMBA_CACHE_DIR`` or ``__pycache__`` beside the source)."""
    return _marker(dispatcher).exists()
