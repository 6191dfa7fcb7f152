"""A brush's dips: one colour's strokes split into runs that each one dip of paint does.

A brush plotter paints ``reload_length`` mm on one dip, then travels back to its well. Every run
of strokes between two dips starts and ends at the well, so the order of the runs does not
matter and the time of a colour is the sum of its runs' times: a capacitated vehicle routing
problem with the well as depot. :func:`dip_runs` builds the runs with Clarke and Wright's
savings (join the run ending in ``i`` to the run starting with ``j`` where that saves the most
time, while the paint lasts), then moves single strokes between runs, and empties whole runs
into others, while that saves time. Joins and moves are tried between near neighbours only
(``NEIGHBOURS`` per stroke), so a painting of thousands of strokes plans in seconds.

Times follow the estimate's model of a lone move (:mod:`devices.estimate`): a rapid, capped per
axis, takes ``max(|dx|, |dy|) / v + v / a`` (a triangular profile when short), so the metric is
the Chebyshev distance, not the Euclidean one.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial import cKDTree

#: Least time a move must save to be made, s: keeps the search from cycling on rounding.
EPS_S = 1e-9
#: Passes of the stroke-moving search over a colour (each pass tries every stroke once).
MAX_PASSES = 20
#: Strokes whose start is nearest a stroke's end (and whose end is nearest its start) that it
#: may be joined to or moved beside.
NEIGHBOURS = 64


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
    starts, ends = np.asarray(starts, float).reshape(-1, 2), np.asarray(ends, float).reshape(-1, 2)
    if len(starts) == 0:
        return []
    costs = _Costs(starts, ends, well, rate, acceleration, dip_seconds)
    runs = _Runs(costs, np.asarray(lengths, float), capacity, _savings(costs, lengths, capacity))
    runs.relocate()
    runs.dissolve()
    runs.relocate()
    return sorted(runs.lists(), key=lambda r: (starts[r[0], 1], starts[r[0], 0], r[0]))


class _Costs:
    """Seconds of the moves a run is made of: from the well to a stroke's start (``out``), from
    a stroke's end back to the well (``back``), from one stroke's end to another's start
    (``hop``), and a dip; and each stroke's near neighbours."""

    def __init__(self, starts, ends, well, rate, acceleration, dip_seconds):
        well = np.asarray(well, float)
        self.rate, self.acceleration = float(rate), float(acceleration)
        self.ramp = self.rate * self.rate / self.acceleration
        self.out = move_seconds(well, starts, rate, acceleration).tolist()
        self.back = move_seconds(ends, well, rate, acceleration).tolist()
        self.starts, self.ends = starts.tolist(), ends.tolist()
        self.dip = float(dip_seconds)
        k = min(NEIGHBOURS + 1, len(starts))
        # after[i]: strokes whose start is near i's end; before[i]: whose end is near i's start
        self.after = _nearest(starts, ends, k)
        self.before = _nearest(ends, starts, k)

    def hop(self, a: int, b: int) -> float:
        """Seconds from stroke ``a``'s end to stroke ``b``'s start."""
        (x0, y0), (x1, y1) = self.ends[a], self.starts[b]
        d = max(abs(x1 - x0), abs(y1 - y0))
        if d >= self.ramp:
            return d / self.rate + self.rate / self.acceleration
        return 2.0 * math.sqrt(d / self.acceleration)

    def run(self, run: list[int]) -> float:
        """Seconds of ``run``: the dip, out to its first stroke, the hops, back to the well."""
        if not run:
            return 0.0
        hops = sum(self.hop(a, b) for a, b in zip(run[:-1], run[1:], strict=True))
        return self.dip + self.out[run[0]] + hops + self.back[run[-1]]

    def insert_at(self, run: list[int], i: int, k: int) -> float:
        """The time putting stroke ``k`` into ``run`` before its ``i``-th stroke adds."""
        if not run:
            return self.run([k])
        if i == 0:
            return self.out[k] + self.hop(k, run[0]) - self.out[run[0]]
        if i == len(run):
            return self.hop(run[-1], k) + self.back[k] - self.back[run[-1]]
        return self.hop(run[i - 1], k) + self.hop(k, run[i]) - self.hop(run[i - 1], run[i])

    def remove_at(self, run: list[int], i: int) -> float:
        """The time taking the ``i``-th stroke out of ``run`` saves (a lone one: the run's)."""
        if len(run) == 1:
            return self.run(run)
        return self.insert_at(run[:i] + run[i + 1 :], i, run[i])


def _nearest(points: np.ndarray, queries: np.ndarray, k: int) -> list[list[int]]:
    """For each query point, the indices of the ``k`` points nearest it (Chebyshev), itself
    excluded where a query is one of the points."""
    _, idx = cKDTree(points).query(queries, k=k, p=np.inf)
    idx = np.asarray(idx).reshape(len(queries), -1)
    return [[j for j in row if j != i] for i, row in enumerate(idx.tolist())]


def _savings(costs: _Costs, lengths: np.ndarray, capacity: float) -> list[list[int]]:
    """Clarke and Wright's savings: start with a run per stroke; join the run ending in ``i``
    to the run starting with ``j`` (a neighbour) in order of the time that saves (a dip, the
    trip back from ``i`` and out to ``j``, less the hop between them) while their paint fits
    one dip."""
    n = len(lengths)
    lengths = np.asarray(lengths, float)
    pairs = []
    for i in range(n):
        for j in costs.after[i]:
            saving = costs.dip + costs.back[i] + costs.out[j] - costs.hop(i, j)
            if saving > EPS_S and lengths[i] + lengths[j] <= capacity:
                pairs.append((-saving, i, j))
    pairs.sort()
    run_of = list(range(n))
    runs: dict[int, list[int]] = {i: [i] for i in range(n)}
    load = {i: float(lengths[i]) for i in range(n)}
    for _, i, j in pairs:
        a, b = run_of[i], run_of[j]
        if a == b or runs[a][-1] != i or runs[b][0] != j or load[a] + load[b] > capacity:
            continue
        runs[a].extend(runs[b])
        load[a] += load.pop(b)
        for k in runs.pop(b):
            run_of[k] = a
    return [runs[k] for k in sorted(runs)]


class _Runs:
    """Runs being improved: each run's strokes and paint, and the run of each stroke."""

    def __init__(self, costs: _Costs, lengths: np.ndarray, capacity: float, runs):
        self.costs, self.lengths, self.capacity = costs, lengths.tolist(), capacity
        self.runs = {r: list(run) for r, run in enumerate(runs)}
        self.load = {r: sum(self.lengths[k] for k in run) for r, run in self.runs.items()}
        self.run_of = [0] * len(lengths)
        for r, run in self.runs.items():
            for k in run:
                self.run_of[k] = r
        self.next_id = len(runs)

    def lists(self) -> list[list[int]]:
        return [self.runs[r] for r in sorted(self.runs)]

    def places(self, k: int, view) -> list[tuple[int, int]]:
        """Where stroke ``k`` may go among the runs ``view(r)`` shows (None: none there): just
        before a stroke whose start is near its end, or just after one whose end is near its
        start; (run, position) pairs."""
        out = []
        sides = [(j, 0) for j in self.costs.after[k]] + [(j, 1) for j in self.costs.before[k]]
        for j, side in sides:
            r = self.run_of[j]
            run = view(r)
            if run is not None and j in run:
                out.append((r, run.index(j) + side))
        return list(dict.fromkeys(out))

    def put(self, r: int | None, run: list[int]) -> int:
        """Set run ``r`` (None: a new one) to ``run``; an empty run is dropped."""
        if r is None:
            r, self.next_id = self.next_id, self.next_id + 1
        if not run:
            self.runs.pop(r, None)
            self.load.pop(r, None)
            return r
        self.runs[r] = run
        self.load[r] = sum(self.lengths[k] for k in run)
        for k in run:
            self.run_of[k] = r
        return r

    def relocate(self) -> None:
        """Move single strokes to the place (beside a neighbour, in its run or their own, or a
        run of their own) that saves the most time, while one does and the paint fits."""
        costs = self.costs
        for _ in range(MAX_PASSES):
            moved = False
            for k in range(len(self.lengths)):
                a = self.run_of[k]
                run = self.runs[a]
                without = [s for s in run if s != k]
                gain = costs.remove_at(run, run.index(k))
                best, where = gain - costs.run([k]), None  # a run of its own

                def view(r, a=a, without=without):
                    return without if r == a else self.runs.get(r)

                for b, pos in self.places(k, view):
                    if b != a and self.load[b] + self.lengths[k] > self.capacity:
                        continue
                    extra = costs.insert_at(view(b), pos, k)
                    if gain - extra > best + EPS_S:
                        best, where = gain - extra, (b, pos)
                if best <= EPS_S:
                    continue
                moved = True
                self.put(a, without)
                if where is None:
                    self.put(None, [k])
                else:
                    b, pos = where
                    run = self.runs[b]
                    self.put(b, run[:pos] + [k] + run[pos:])
            if not moved:
                break

    def dissolve(self) -> None:
        """Try to do without each run, smallest paint first: its strokes, longest first, each
        put beside a neighbour where it adds least time in another run its paint fits; kept
        when that saves time (a dip fewer and the run's trips, against the detours)."""
        costs = self.costs
        for a in sorted(self.runs, key=lambda r: (self.load[r], r)):
            if a not in self.runs:
                continue
            trial: dict[int, list[int]] = {}

            def view(r, a=a, trial=trial):
                return None if r == a else trial.get(r, self.runs.get(r))

            added = 0.0
            for k in sorted(self.runs[a], key=lambda s: (-self.lengths[s], s)):
                best = None
                for b, pos in self.places(k, view):
                    run = view(b)
                    if sum(self.lengths[s] for s in run) + self.lengths[k] > self.capacity:
                        continue
                    extra = costs.insert_at(run, pos, k)
                    if best is None or extra < best[0]:
                        best = (extra, b, pos)
                if best is None:
                    break
                extra, b, pos = best
                run = view(b)
                trial[b] = run[:pos] + [k] + run[pos:]
                added += extra
            else:
                if added < costs.run(self.runs[a]) - EPS_S:
                    self.put(a, [])
                    for b, run in trial.items():
                        self.put(b, run)
