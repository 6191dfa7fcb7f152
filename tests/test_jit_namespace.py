"""devices.ordering.jit.njit_namespace: a compiled caller never runs a callee's old code from the
disk cache after the callee's file (not the caller's) was edited."""

from __future__ import annotations

import importlib.util
import sys

CALLER = """
from callee_mod import callee

def caller(x):
    return callee(x) + 1
"""


def load(path, name):
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def compiled_caller(tmp_path, tag):
    from devices.ordering.jit import njit_namespace

    callee = load(tmp_path / "callee_mod.py", f"callee_mod_{tag}")
    sys.modules["callee_mod"] = callee
    caller = load(tmp_path / "caller_mod.py", f"caller_mod_{tag}")
    names = {**vars(callee), **vars(caller)}
    return njit_namespace(names, ("callee", "caller"))["caller"]


def test_an_edited_callee_in_another_file_is_recompiled(tmp_path, monkeypatch):
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    (tmp_path / "caller_mod.py").write_text(CALLER)
    (tmp_path / "callee_mod.py").write_text("def callee(x):\n    return x * 2\n")
    try:
        assert compiled_caller(tmp_path, "a")(5) == 11
        # the same caller file, a new callee: numba alone would load caller's cached code
        (tmp_path / "callee_mod.py").write_text("def callee(x):\n    return x * 3\n")
        assert compiled_caller(tmp_path, "b")(5) == 16
        # unchanged sources load from the cache and give the same answer
        assert compiled_caller(tmp_path, "c")(5) == 16
    finally:
        sys.modules.pop("callee_mod", None)
