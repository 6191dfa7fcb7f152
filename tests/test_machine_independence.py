"""The same image and events give the same bits on another x86-64 machine.

numpy, numba and OpenCV each pick their SIMD code by the CPU they run on, and their float sums
may differ in the last bit between code paths. This runs the identity fingerprint (prepare, every
kind of edit, the diffs and reports, every SVG, the stroke list, a snapshot) in a child process
that sees an AVX2 machine without AVX-512 (numpy's dispatch limited by
``NPY_DISABLE_CPU_FEATURES``, OpenCV's by ``OPENCV_CPU_DISABLE``, numba compiling for Haswell)
and compares it with this process's.

What it does not cover: CPUs without AVX2 (OpenCV's float filters then take other code, so a
Base prepared there may differ in its last bits; a stored document keeps its own Base, so its
edits replay the same) and non-x86 CPUs.
"""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys
from pathlib import Path

import pytest

from tests.identity_support import fingerprint

ROOT = Path(__file__).resolve().parent.parent
DOC = ("camera", 112, 0.2)
AVX2_MACHINE = {
    "NPY_DISABLE_CPU_FEATURES": "X86_V4 AVX512_ICL",
    "OPENCV_CPU_DISABLE": "AVX512_SKX,AVX512_ICL,AVX512_CLX",
    "NUMBA_CPU_NAME": "haswell",
}
CHILD = """
import json, sys
from numpy._core._multiarray_umath import __cpu_features__ as features
assert not features["X86_V4"] and features["X86_V3"], "the child still dispatches AVX-512"
from tests.identity_support import fingerprint
print(json.dumps(fingerprint(sys.argv[1], int(sys.argv[2]), float(sys.argv[3]))))
"""


def _has_avx512() -> bool:
    from numpy._core._multiarray_umath import __cpu_features__ as features

    return bool(features.get("X86_V4")) and bool(features.get("X86_V3"))


@pytest.mark.slow
@pytest.mark.skipif(
    platform.machine() not in ("x86_64", "AMD64") or not _has_avx512(),
    reason="needs an x86-64 CPU with AVX-512 to stand in for one without it",
)
def test_an_avx2_machine_computes_the_same_bits():
    cache = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache"))
    env = {
        **os.environ,
        **AVX2_MACHINE,
        # kernels compiled for Haswell, kept apart from this machine's own
        "NUMBA_CACHE_DIR": str(cache / "brushgraph-tests" / "numba-haswell"),
        "PYTHONPATH": str(ROOT),
    }
    name, side, lam = DOC
    child = subprocess.run(
        [sys.executable, "-c", CHILD, name, str(side), str(lam)],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert child.returncode == 0, child.stderr[-2000:]
    there = json.loads(child.stdout.strip().splitlines()[-1])
    here = fingerprint(name, side, lam)
    assert {k: v for k, v in there.items() if v != here[k]} == {}
