"""engine.jit_cache: the first-run notice tells a cold numba cache from a warm one."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

from events.store import Store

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


def _pen_paths(n: int):
    """``n`` short pen paths at seeded random places on a 400 px page."""
    import numpy as np

    from engine.painting.strokes import Stroke, StrokeList

    rng = np.random.default_rng(0)
    return StrokeList(
        400,
        400,
        (255, 255, 255),
        tuple(Stroke.make(p, np.full(2, 2.0), (0, 0, 0)) for p in rng.uniform(0, 400, (n, 2, 2))),
    )


def test_the_ordering_says_it_compiles_before_it_does(tmp_path):
    """On an empty numba cache a plan below COMPILE_FROM paths says nothing (it runs
    interpreted); one of COMPILE_FROM paths says, before compiling, that the ordering compiles.
    The probe stops at the notice, so nothing is compiled here: a compile into an empty cache
    of its own cost this test minutes and the suite's other tests compile the same kernels."""
    code = textwrap.dedent(
        """
        import os
        from devices.ordering import COMPILE_FROM, search_compiled
        from devices.plan import build_plan
        from devices.profiles import load_profile
        from tests.test_jit_cache import _pen_paths

        def stop(line):
            print("notice:", line, flush=True)
            os._exit(0)

        print(search_compiled(True), flush=True)
        small = []
        build_plan(_pen_paths(COMPILE_FROM - 1), load_profile("pen-z"), notice=small.append)
        print("small:", len(small), flush=True)
        build_plan(_pen_paths(COMPILE_FROM), load_profile("pen-z"), notice=stop)
        print("no notice", flush=True)
        """
    )
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "empty"))
    env["PYTHONPATH"] = str(Path(__file__).parents[1])
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300
    )
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert lines[:2] == ["False", "small: 0"], out.stdout
    assert lines[2].startswith("notice: ") and "compiling the ordering kernels" in lines[2]
    assert len(lines) == 3  # stopped at the notice: before the compile


def test_a_compiled_ordering_says_nothing_and_the_cache_says_so():
    """With the kernels compiled (in the suite's own cache, as ``make setup`` leaves it, or
    compiled here once), plans of any size say nothing and the cache reports them compiled."""
    from devices.ordering import COMPILE_FROM, search_compiled
    from devices.plan import build_plan
    from devices.profiles import load_profile

    strokes = _pen_paths(COMPILE_FROM + 20)
    build_plan(strokes, load_profile("pen-z"))  # loads the kernels, or compiles them once
    assert search_compiled(True)
    said: list[str] = []
    build_plan(strokes, load_profile("pen-z"), notice=said.append)
    assert said == []


def test_warming_compiles_every_stage_s_kernels():
    """``make setup``'s warm-up runs every stage without skipping one, and leaves each group of
    cached kernels compiled (here in the suite's cache: loaded when already there)."""
    import importlib

    from brushgraph import warm
    from devices.ordering import search_compiled
    from engine.jit_cache import (
        HARD_COPY_MODULES,
        PAINT_MODULES,
        PREPARE_MODULES,
        kernels_compiled,
    )

    for _, stage in warm.STAGES:
        stage()  # raises if a stage no longer runs
    for group in (PREPARE_MODULES, PAINT_MODULES, HARD_COPY_MODULES):
        for name in group:
            assert kernels_compiled([importlib.import_module(name)]), name
    assert search_compiled(True) and search_compiled(False)


def test_the_store_commands_say_when_the_engine_compiles(tmp_path):
    """``verify`` (like new, apply, history, replay and import) says so before the engine's
    first compile on a machine: here an empty numba cache and an empty database."""
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "empty"))
    env["PYTHONPATH"] = str(Path(__file__).parents[1])
    db = f"sqlite:///{tmp_path / 'x.db'}"
    Store(db).close()  # read-only commands need the database to exist
    out = subprocess.run(
        [sys.executable, "-m", "brushgraph", "verify", "--db", db],
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert out.returncode == 0, out.stderr
    assert "compiling the contour-graph kernels" in out.stderr


def test_plot_says_when_the_hard_copy_compiles(tmp_path):
    """``plot IMAGE`` on an empty numba cache says the hard-copy kernels compile before they do
    (the process is stopped at that line: the compile itself is not this test's)."""
    import numpy as np
    from PIL import Image

    Image.fromarray(np.full((40, 60, 3), 128, np.uint8)).save(tmp_path / "grey.png")
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "empty"))
    env["PYTHONPATH"] = str(Path(__file__).parents[1])
    args = ["plot", str(tmp_path / "grey.png"), "--profile", "pen-z", "--dry-run"]
    proc = subprocess.Popen(
        [sys.executable, "-m", "brushgraph", *args],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    said = []
    try:
        for line in proc.stderr:
            said.append(line)
            if "compiling the hard-copy kernels" in line:
                break
    finally:
        proc.kill()
        proc.wait(30)
    assert "compiling the hard-copy kernels" in said[-1], said
