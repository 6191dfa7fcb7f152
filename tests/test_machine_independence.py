"""A stored document replays to the same bits on another x86-64 machine.

numpy, numba and OpenCV each pick their SIMD code by the CPU they run on, and their float sums
may differ in the last bit between code paths. A document keeps the Base it was made on (the
edge map, leaves and boundary strengths), so what must agree across machines is everything
computed from a Base: every kind of edit, the diffs and reports, every SVG, the stroke list and
a snapshot (:func:`tests.identity_support.session_fingerprint`). This computes them in a child
process that sees an AVX2 machine without AVX-512 (numpy's dispatch limited by
``NPY_DISABLE_CPU_FEATURES``, OpenCV's by ``OPENCV_CPU_DISABLE``, numba compiling and OpenBLAS
running for Haswell) and compares them with this process's.

What it does not claim: that a fresh prepare gives the same Base there. It does not, and that
is why a document keeps its Base: the spectral step's eigenvectors (ARPACK over the CPU's
BLAS kernels, from a start vector and affinities that numpy's SIMD ``cos`` and ``exp`` compute)
differ in their last bits, and so do the merge altitudes after them (by about 1e-8 on
astronaut at 256 px); without AVX2, OpenCV's float filters change the edge map too.
"""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys
from pathlib import Path

import pytest

from engine.core import base_to_bytes, prepare
from tests.conftest import small
from tests.identity_support import session_fingerprint

ROOT = Path(__file__).resolve().parent.parent
AVX2_MACHINE = {
    "NPY_DISABLE_CPU_FEATURES": "X86_V4 AVX512_ICL",
    "OPENCV_CPU_DISABLE": "AVX512_SKX,AVX512_ICL,AVX512_CLX",
    "NUMBA_CPU_NAME": "haswell",
    "OPENBLAS_CORETYPE": "Haswell",
}
CHILD = """
import json, sys
from pathlib import Path
from numpy._core._multiarray_umath import __cpu_features__ as features
assert not features["X86_V4"] and features["X86_V3"], "the child still dispatches AVX-512"
from engine.core import base_from_bytes
from tests.identity_support import session_fingerprint
base = base_from_bytes(Path(sys.argv[1]).read_bytes())
print(json.dumps(session_fingerprint(base, float(sys.argv[2]))))
"""


def _has_avx512() -> bool:
    from numpy._core._multiarray_umath import __cpu_features__ as features

    return bool(features.get("X86_V4")) and bool(features.get("X86_V3"))


@pytest.mark.slow
@pytest.mark.skipif(
    platform.machine() not in ("x86_64", "AMD64") or not _has_avx512(),
    reason="needs an x86-64 CPU with AVX-512 to stand in for one without it",
)
def test_an_avx2_machine_replays_a_stored_document_to_the_same_bits(tmp_path):
    cache = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache"))
    env = {
        **os.environ,
        **AVX2_MACHINE,
        # kernels compiled for Haswell, kept apart from this machine's own
        "NUMBA_CACHE_DIR": str(cache / "brushgraph-tests" / "numba-haswell"),
        "PYTHONPATH": str(ROOT),
    }
    base = prepare(small("astronaut", 256))
    lam0 = 0.45
    stored = tmp_path / "base.bin"
    stored.write_bytes(base_to_bytes(base))
    child = subprocess.run(
        [sys.executable, "-c", CHILD, str(stored), str(lam0)],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert child.returncode == 0, child.stderr[-2000:]
    there = json.loads(child.stdout.strip().splitlines()[-1])
    here = session_fingerprint(base, lam0)
    assert {k: v for k, v in there.items() if v != here[k]} == {}
