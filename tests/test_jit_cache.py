"""engine.jit_cache: the first-run notice tells a cold numba cache from a warm one."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

KERNEL = textwrap.dedent(
    """
    from numba import njit

    @njit(cache=True)
    def twice(x):
        return 2 * x

    @njit
    def not_cached(x):
        return x
    """
)

PROBE = textwrap.dedent(
    """
    import sys
    import kernelmod
    from engine.jit_cache import kernels_compiled
    if sys.argv[1] == "call":
        kernelmod.twice(3)
    print(kernels_compiled([kernelmod]))
    """
)


def _probe(tmp_path: Path, action: str) -> str:
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"))
    env["PYTHONPATH"] = os.pathsep.join([str(tmp_path), str(Path(__file__).parents[1])])
    out = subprocess.run(
        [sys.executable, "-c", PROBE, action],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
        check=True,
    )
    return out.stdout.strip().splitlines()[-1]


def test_cold_then_warm_then_cold_after_the_source_changes(tmp_path):
    (tmp_path / "kernelmod.py").write_text(KERNEL)
    assert _probe(tmp_path, "look") == "False"  # nothing compiled yet
    assert _probe(tmp_path, "call") == "True"  # compiled in this process, written to the cache
    assert _probe(tmp_path, "look") == "True"  # a later process finds it
    (tmp_path / "kernelmod.py").write_text(KERNEL + "\n# edited\n")
    assert _probe(tmp_path, "look") == "False"  # numba would recompile: stale index


def test_first_run_notice_on_an_empty_cache(tmp_path):
    code = (
        "from engine.jit_cache import PAINT_MODULES, first_run_notice\n"
        "print(first_run_notice('painting', PAINT_MODULES))"
    )
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "empty"))
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 0, out.stderr
    assert "compiling the painting kernels" in out.stdout


def test_the_ordering_reports_its_first_compile_once(tmp_path):
    # an empty numba cache: a plan of 300+ pen paths says, once, that the ordering compiles;
    # once compiled, the cache says so and a second plan says nothing
    code = textwrap.dedent(
        """
        import numpy as np
        from devices.ordering import search_compiled
        from devices.plan import build_plan
        from devices.profiles import load_profile
        from engine.painting.strokes import Stroke, StrokeList
        rng = np.random.default_rng(0)
        strokes = StrokeList(400, 400, (255, 255, 255), tuple(
            Stroke.make(p, np.full(2, 2.0), (0, 0, 0)) for p in rng.uniform(0, 400, (320, 2, 2))))
        print(search_compiled(True))
        said = []
        build_plan(strokes, load_profile("pen-z"), notice=said.append)
        build_plan(strokes, load_profile("pen-z"), notice=said.append)
        print(len(said), "compiling the ordering kernels" in said[0])
        print(search_compiled(True))
        """
    )
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "empty"))
    env["PYTHONPATH"] = str(Path(__file__).parents[1])
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["False", "1", "True", "True"]
