"""Whether numba's disk cache already holds a module's compiled kernels.

The engine's compiled kernels (``numba.njit(cache=True)``) are compiled on a machine's first
run — 20–40 s of CPU — and loaded from numba's cache on every later run (well under a second).
``make setup`` compiles them all at install (``python -m brushgraph.warm``); when they are not
compiled the command line says so before that long first stage, so it is not taken for a hang.
This is a hint, not a promise: numba also recompiles, silently, for another CPU.

How it tells, from the files numba documents that it writes and nothing of numba's private
API (an attribute such as a dispatcher's cache object can change in any numba release): a
function compiled with ``cache=True`` has one index file, ``.nbi``, in the ``__pycache__`` folder
beside its source (a user-wide cache folder when that is not writable), or under
``NUMBA_CACHE_DIR`` when that is set; it is pickled, and lists the function's compiled
signatures. The index is read as numba reads it (first the numba release that wrote it, then the
source stamp and the signatures) and the kernel counts as compiled when that release is this
one, signatures are listed and the stamp is its source file's now (a hash of the content in
current numba, its mtime and size in older ones). An index that does not read so (a layout this
does not know) counts when it was written after the source was last modified, since numba
documents that a cache no longer serves once its source file is modified.
"""

from __future__ import annotations

import functools
import hashlib
import os
import pickle
import sys
from collections.abc import Iterable
from pathlib import Path
from types import ModuleType


def kernels_compiled(modules: Iterable[ModuleType]) -> bool:
    """True when numba's cache holds current code of at least one cached kernel of
    ``modules`` (in ``__pycache__`` beside the source, or under ``NUMBA_CACHE_DIR``); False
    on a fresh checkout, a new machine or after the sources changed. Without numba, True: there
    is nothing to compile, so nothing to say."""
    return dispatchers_compiled(v for module in modules for v in vars(module).values())


def dispatchers_compiled(dispatchers: Iterable[object]) -> bool:
    """:func:`kernels_compiled` for numba dispatchers given directly (objects that are not
    numba dispatchers are skipped, and uncached ones have no index to find), e.g.
    numba-compiled copies."""
    try:
        import numba
        from numba import config
        from numba.extending import is_jitted
    except ImportError:
        return True
    # numba's configured cache folder (NUMBA_CACHE_DIR, or its config file) is the only one
    # it uses when set; else each source's __pycache__, or the user-wide folder
    shared = _subfolders(config.CACHE_DIR) if config.CACHE_DIR else None
    user_wide = _subfolders(_user_cache_dir()) if shared is None else []
    for value in dispatchers:
        if not is_jitted(value):
            continue
        py_func = value.py_func  # the Python function a dispatcher compiles
        source = Path(py_func.__code__.co_filename)
        folders = shared if shared is not None else [source.parent / "__pycache__", *user_wide]
        name = _index_name(py_func)
        if any(_index_current(f / name, source, numba.__version__) for f in folders):
            return True
    return False


def _index_name(py_func) -> str:
    """The name numba gives the cache index of ``py_func``: ``<source file stem>.<qualified
    name>-<first line>.py<major><minor><abiflags>.nbi``."""
    code = py_func.__code__
    qualname = py_func.__qualname__.replace("<", "").replace(">", "")
    python = f"py{sys.version_info[0]}{sys.version_info[1]}{getattr(sys, 'abiflags', '')}"
    return f"{Path(code.co_filename).stem}.{qualname}-{code.co_firstlineno}.{python}.nbi"


def _index_current(index: Path, source: Path, version: str) -> bool:
    """Whether the cache index file ``index`` holds compiled signatures of the current
    ``source`` for numba ``version`` (see the module docstring)."""
    try:
        with index.open("rb") as f:
            written_by = pickle.load(f)
            if written_by != version:  # numba ignores another release's cache
                return False
            stamp, signatures = pickle.loads(f.read())
        return bool(signatures) and stamp in _source_stamps(source)
    except FileNotFoundError:
        return False
    except Exception:  # not the layout above: when it was written must do
        return _written_after(index, source)


def _source_stamps(source: Path) -> tuple:
    """The stamps numba gives ``source`` as it is now: its content's sha256, and (mtime,
    size) as older numba releases did. Empty when it cannot be read."""
    try:
        st = source.stat()
    except OSError:
        return ()
    return (_content_hash(str(source), st.st_mtime_ns, st.st_size), (st.st_mtime, st.st_size))


@functools.lru_cache(maxsize=256)
def _content_hash(path: str, mtime_ns: int, size: int) -> bytes:
    """sha256 of the file ``path`` (``mtime_ns`` and ``size`` key the memo: an edited file
    is hashed again)."""
    return hashlib.sha256(Path(path).read_bytes()).digest()


def _written_after(index: Path, source: Path) -> bool:
    """Whether ``index`` was written no earlier than ``source`` was last modified."""
    try:
        return index.stat().st_mtime_ns >= source.stat().st_mtime_ns
    except OSError:
        return False


def _subfolders(root: str | Path | None) -> list[Path]:
    """``root`` and the folders directly in it (numba keeps each source folder's cache in a
    folder of its own there), or nothing when there is no such folder."""
    if not root:
        return []
    root = Path(root)
    try:
        return [root, *(p for p in root.iterdir() if p.is_dir())]
    except OSError:
        return []


def _user_cache_dir() -> Path | None:
    """The user-wide folder numba caches in when a source's ``__pycache__`` is not writable."""
    if sys.platform == "darwin":
        return Path.home() / "Library" / "Caches" / "numba"
    if sys.platform.startswith("win"):
        local = os.environ.get("LOCALAPPDATA")
        return Path(local) / "numba" / "Cache" if local else None
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "numba"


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
    "engine.gradient_curves",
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
