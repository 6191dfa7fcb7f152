"""Where the compiled ordering search spends its time: a perf map for numba's code.

Run: ``perf record -F 2000 -o perf.data .venv/bin/python -m bench.profile_ordering coffee``
then ``perf report -i perf.data --no-children --sort symbol``.

perf cannot name jitted functions by itself. This compiles the search afresh (a private
numba cache, so the compiled modules are in memory, about 30 s), writes
``/tmp/perf-<pid>.map`` with the address and size of every function numba made, then orders
the plan ``--repeat`` times. Each caller holds its own copy of the functions it calls, so
one function can appear under several addresses; ``perf report --sort symbol`` adds them up.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time


def write_perf_map(dispatchers, path: str) -> int:
    """Writes ``path`` (perf's map format: start, size, name in hex, one function a line) for
    the machine code of ``dispatchers``; returns the number of functions."""
    starts: dict[int, str] = {}
    for d in dispatchers:
        for cres in d.overloads.values():
            library = cres.library
            module = getattr(library, "_final_module", None)
            if module is None:  # loaded from a disk cache: no module to read
                continue
            for f in module.functions:
                if f.is_declaration:
                    continue
                address = library.get_pointer_to_function(f.name)
                if address:
                    starts[address] = f.name
    addresses = sorted(starts)
    with open(path, "w") as out:
        for k, a in enumerate(addresses):
            gap = addresses[k + 1] - a if k + 1 < len(addresses) else 0
            size = gap if 0 < gap < 1 << 21 else 4096  # the next function, or a page
            out.write(f"{a:x} {size:x} {starts[a]}\n")
    return len(addresses)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("case", nargs="?", default="coffee", help="lines, or a painting's image")
    ap.add_argument("--repeat", type=int, default=3, help="plans to order (default 3)")
    args = ap.parse_args(argv)
    os.environ["NUMBA_CACHE_DIR"] = tempfile.mkdtemp(prefix="bg-profile-")

    import numpy as np  # after NUMBA_CACHE_DIR is set

    from bench.bench_devices import line_paths, painting_paths
    from devices.ordering import (
        _cycle_search,
        order_paths,
    )

    paths = line_paths() if args.case == "lines" else painting_paths(args.case)
    starts = np.array([p[0] for p in paths])
    ends = np.array([p[-1] for p in paths])
    t0 = time.perf_counter()
    order_paths(starts[:400], ends[:400], origin=starts[0], max_evaluations=100_000)
    ns = _cycle_search.compiled_namespace()
    kernels = [f for f in ns.values() if hasattr(f, "overloads")]  # the numba dispatchers
    n = write_perf_map(kernels, f"/tmp/perf-{os.getpid()}.map")
    print(f"compiled in {time.perf_counter() - t0:.1f} s; {n} functions in the perf map")
    for _ in range(args.repeat):
        c0 = time.process_time()
        o = order_paths(starts, ends, origin=starts[0])
        print(f"{len(paths)} paths: {o.travel:.1f} mm in {time.process_time() - c0:.2f} s CPU")


if __name__ == "__main__":
    main()
