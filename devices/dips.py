"""A brush's dips: one colour's strokes split into runs that each one dip of paint does.

A brush plotter paints ``reload_length`` mm on one dip, then travels back to its well. Every run
of strokes between two dips starts and ends at the well, so the order of the runs does not
matter and the time of a colour is the sum of its runs' times: a capacitated vehicle routing
problem with the well as depot. :func:`dip_runs` builds the runs with Clarke and Wright's
savings (join the run ending in ``i`` to the run starting with ``j`` where that saves the most
time, while the paint lasts), then moves single strokes between runs while that saves time.

Times follow the estimate's model of a lone move (:mod:`devices.estimate`): a rapid, capped per
axis, takes ``max(|dx|, |dy|) / v + v / a`` (a triangular profile when short), so the metric is
the Chebyshev distance, not the Euclidean one.
"""

from __future__ import annotations

import numpy as np

#: Least time a move must save to be made, s: keeps the search from cycling on rounding.
EPS_S = 1e-9
#: Passes of the stroke-moving search over a colour (each pass tries every stroke once).
MAX_PASSES = 20


def move_seconds(a: np.ndarray, b: np.ndarray, rate: float, acceleration: float) -> np.ndarray:
    """Seconds of lone rapid moves from ``a`` to ``b`` ((..., 2) mm, broadcast), each axis
    capped at ``rate`` mm/s and ``acceleration`` mm/s², starting and ending at rest."""
    d = np.abs(np.asarray(b, float) - np.asarray(a, float)).max(axis=-1)
    ramp = rate * rate / acceleration  # the distance of a move that just reaches the rate
    return np.where(d >= ramp, d / rate + rate / acceleration, 2.0 * np.sqrt(d / acceleration))


def dip_runs(
    starts: np.ndarray,
    ends: np.ndarray,
    lengths: np.ndarray,
    well: np.ndarray,
    capacity: float,
    rate: float,
    acceleration: float,
    dip_seconds: float,
) -> list[list[int]]:
    """Strokes of one colour split into runs, each painted on one dip.

    starts, ends: (N, 2) mm, each stroke's first and last point (strokes keep their direction);
    lengths: (N,) mm painted; well: (2,) mm, where the brush dips; capacity: mm a dip paints;
    rate, acceleration: the travel's, per axis (mm/s, mm/s²); dip_seconds: what a dip costs
    beyond the travel to and from the well (its Z strokes). Returns the runs, lists of stroke
    indices in painting order; every stroke in exactly one run, each run's length at most
    ``capacity`` unless it is a single longer stroke. Deterministic.
    """
    n = len(starts)
    if n == 0:
        return []
    costs = _Costs(starts, ends, well, rate, acceleration, dip_seconds)
    lengths = np.asarray(lengths, float)
    runs = _savings(costs, lengths, capacity)
    runs = _relocate(costs, lengths, capacity, runs)
    runs = _relocate(costs, lengths, capacity, _dissolve(costs, lengths, capacity, runs))
    return sorted(runs, key=lambda r: (float(starts[r[0], 1]), float(starts[r[0], 0]), r[0]))


class _Costs:
    """Seconds of the moves a run is made of: from the well to a stroke's start (``out``), from
    a stroke's end back to the well (``back``), from one stroke's end to another's start
    (``hop``), and a dip."""

    def __init__(self, starts, ends, well, rate, acceleration, dip_seconds):
        starts, ends, well = (np.asarray(v, float) for v in (starts, ends, well))
        self.out = move_seconds(well, starts, rate, acceleration)
        self.back = move_seconds(ends, well, rate, acceleration)
        self.hop = move_seconds(ends[:, None, :], starts[None, :, :], rate, acceleration)
        self.dip = float(dip_seconds)

    def run(self, run: list[int]) -> float:
        """Seconds of ``run``: the dip, out to its first stroke, the hops, back to the well."""
        if not run:
            return 0.0
        hops = sum(float(self.hop[a, b]) for a, b in zip(run[:-1], run[1:], strict=True))
        return self.dip + float(self.out[run[0]]) + hops + float(self.back[run[-1]])


def _savings(costs: _Costs, lengths: np.ndarray, capacity: float) -> list[list[int]]:
    """Clarke and Wright's savings: start with a run per stroke; join the run ending in ``i``
    to the run starting with ``j`` in order of the time that saves (a dip, the trip back from
    ``i`` and out to ``j``, less the hop between them) while their paint fits one dip."""
    n = len(lengths)
    saving = costs.dip + costs.back[:, None] + costs.out[None, :] - costs.hop
    fits = lengths[:, None] + lengths[None, :] <= capacity
    np.fill_diagonal(fits, False)
    ii, jj = np.nonzero(fits & (saving > EPS_S))
    order = np.lexsort((jj, ii, -saving[ii, jj]))
    run_of = list(range(n))
    runs: dict[int, list[int]] = {i: [i] for i in range(n)}
    load = {i: float(lengths[i]) for i in range(n)}
    for i, j in zip(ii[order].tolist(), jj[order].tolist(), strict=True):
        a, b = run_of[i], run_of[j]
        if a == b or runs[a][-1] != i or runs[b][0] != j or load[a] + load[b] > capacity:
            continue
        runs[a].extend(runs[b])
        load[a] += load.pop(b)
        for k in runs.pop(b):
            run_of[k] = a
    return [runs[k] for k in sorted(runs)]


def _best_insertion(costs: _Costs, run: list[int], k: int) -> tuple[float, int]:
    """The least time putting stroke ``k`` into ``run`` adds, and where."""
    before = costs.run(run)
    return min((costs.run(run[:i] + [k] + run[i:]) - before, i) for i in range(len(run) + 1))


def _dissolve(
    costs: _Costs, lengths: np.ndarray, capacity: float, runs: list[list[int]]
) -> list[list[int]]:
    """Try to do without each run, smallest load first: its strokes, longest first, each put
    where it adds least time in another run its paint fits; kept when that saves time (one
    dip fewer and the trips of the run against the detours)."""
    runs = [list(r) for r in runs]
    load = [float(lengths[r].sum()) for r in runs]
    for a in sorted(range(len(runs)), key=lambda i: (load[i], i)):
        trial = {}
        added = 0.0
        for k in sorted(runs[a], key=lambda s: (-lengths[s], s)):
            best = None
            for b, r in enumerate(runs):
                if b == a or not r:
                    continue
                run = trial.get(b, r)
                if sum(float(lengths[s]) for s in run) + lengths[k] > capacity:
                    continue
                extra, pos = _best_insertion(costs, run, k)
                if best is None or extra < best[0]:
                    best = (extra, b, pos)
            if best is None:
                break
            extra, b, pos = best
            run = trial.get(b, runs[b])
            trial[b] = run[:pos] + [k] + run[pos:]
            added += extra
        else:
            if added < costs.run(runs[a]) - EPS_S:
                for b, run in trial.items():
                    runs[b] = run
                    load[b] = float(lengths[run].sum())
                runs[a], load[a] = [], 0.0
    return [r for r in runs if r]


def _relocate(
    costs: _Costs, lengths: np.ndarray, capacity: float, runs: list[list[int]]
) -> list[list[int]]:
    """Move single strokes to the place (in another run, elsewhere in their own, or a run of
    their own) that saves the most time, while one does and the paint fits; drop emptied runs."""
    runs = [list(r) for r in runs]
    load = [float(lengths[r].sum()) for r in runs]
    for _ in range(MAX_PASSES):
        moved = False
        for k in range(len(lengths)):
            a = next(i for i, r in enumerate(runs) if k in r)
            without = [s for s in runs[a] if s != k]
            gain = costs.run(runs[a]) - costs.run(without)
            best, where = gain - costs.run([k]), None  # a run of its own
            for b, r in enumerate(runs):
                if b != a and load[b] + lengths[k] > capacity:
                    continue
                extra, pos = _best_insertion(costs, without if b == a else r, k)
                if gain - extra > best + EPS_S:
                    best, where = gain - extra, (b, pos)
            if best <= EPS_S:
                continue
            moved = True
            runs[a] = without
            load[a] -= float(lengths[k])
            if where is None:
                runs.append([k])
                load.append(float(lengths[k]))
            else:
                b, pos = where
                runs[b].insert(pos, k)
                load[b] += float(lengths[k])
            keep = [i for i, r in enumerate(runs) if r]
            runs, load = [runs[i] for i in keep], [load[i] for i in keep]
        if not moved:
            break
    return runs
