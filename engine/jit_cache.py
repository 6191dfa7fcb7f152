"""Whether numba's disk cache already holds a module's compiled kernels.

The engine's compiled kernels (``numba.njit(cache=True)``) are compiled on a machine's first
run — 20–40 s of CPU — and loaded from numba's cache on every later run (well under a second).
``make setup`` compiles them all at install (``python -m brushgraph.warm``); when they are not
compiled the command line says so before that long first stage, so it is not taken for a hang.
This is a hint, not a promise: numba also recompiles, silently, for another CPU.
"""

from __future__ import annotations

from collections.abc import Iterable
from types import ModuleType


def kernels_compiled(modules: Iterable[ModuleType]) -> bool:
    """True when numba's cache holds current code of at least one cached kernel of
    ``modules`` (in ``__pycache__`` beside the source, or under ``NUMBA_CACHE_DIR``); False
    on a fresh checkout, a new machine or after the sources changed. Errors (a numba whose
    cache internals differ) count as compiled: say nothing rather than something wrong."""
    return dispatchers_compiled(v for module in modules for v in vars(module).values())


def dispatchers_compiled(dispatchers: Iterable[object]) -> bool:
    """:func:`kernels_compiled` for numba dispatchers given directly (objects that are not
    cached dispatchers are skipped), e.g. numba-compiled copies."""
    try:
        from numba.core.caching import FunctionCache
    except ImportError:
        return True
    for value in dispatchers:
        cache = getattr(value, "_cache", None)  # a dispatcher's; NullCache unless cache=True
        if not isinstance(cache, FunctionCache):
            continue
        try:
            # the index lists the compiled signatures; numba empties it when the source
            # file's timestamp or size no longer match
            if cache._cache_file._load_index():
                return True
        except Exception:  # numba's private layout: never fail a run on it
            return True
    return False


#: The modules whose kernels a stage compiles on first use.
PREPARE_MODULES = (
    "engine.cue_kernels",
    "engine.grid",
    "engine.pieces",
    "engine.watershed",
    "engine.ward",
    "engine.chains",
    "engine.regions",
    "engine.bezier",
    "engine.svg_text",
    "engine.gradients",
    "engine.texture",
    "engine.centre_lines",
)
PAINT_MODULES = (
    "engine.painting._segmentation_kernels",
    "engine.painting._axes_kernels",
    "engine.painting._thinning_kernels",
    "engine.painting._tokens_kernels",
    "engine.painting._grouping_kernels",
    "engine.painting._economy_kernels",
    "engine.painting._rendering_kernels",
)
HARD_COPY_MODULES = ("engine.hardcopy._hatch_kernels", "engine.hardcopy._palette_kernels")


def first_run_notice(what: str, module_names: Iterable[str]) -> str | None:
    """A line for the progress display when ``what``'s kernels are not compiled yet on this
    machine (see :func:`kernels_compiled`), else None."""
    import importlib

    if kernels_compiled(importlib.import_module(name) for name in module_names):
        return None
    return compiling_notice(what)


def compiling_notice(what: str) -> str:
    """The first-run line for ``what``'s kernels."""
    return f"first run here: compiling the {what} kernels (20–40 s, once; later runs load them)"
