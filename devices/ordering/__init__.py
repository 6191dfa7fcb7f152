"""Pen-up travel minimisation: the order, and direction, in which to draw a set of paths.

:func:`order_paths` is the entry point; it reads only the paths' end points. The modules:

- :mod:`.search`: :func:`order_paths`, the effort budgets and the search's settings, the
  neighbour lists and the cycle the cyclic search works on (:func:`cycle_arrays`,
  :func:`open_order`);
- :mod:`.construct`: the starting orders (greedy matching of end points) and the exact
  choice of directions for a given order;
- the open search, for one-way paths and inputs under ``COMPILE_FROM`` paths: ``_open_search``
  (the local search, double-bridge kicks) with its moves at one position (``_open_local``) on
  the order's arrays (``_open_moves``);
- the cyclic search, for reversible paths from ``COMPILE_FROM`` on: ``_cycle_search`` (the
  local search, first descent and kicks) on the order closed into a cycle, with its reversals
  and run moves (``_cycle_moves``), local moves at one item (``_cycle_local``), sequential
  k-opt (``_kopt``, with ``_kopt_cycle``: which cycle a move leaves, and ``_kopt_virtual``:
  the chain's virtual cycle), non-sequential moves (``_bridge``) and kicks (``_kicks``);
- ``_shared``: what both searches share;
- :mod:`.jit`: how the kernels are compiled (numba, one convention: plain functions compiled
  on demand as a namespace, cached on disk, with a marker telling they are),
  :func:`~devices.ordering.jit.njit_namespace` and :func:`~devices.ordering.jit.njit_modules`.

The two searches do not share move kernels: the open order has a fixed start, a free last hop
and complex end points, the cycle wraps around and keeps every hop's length; their moves have
the same names but not the same arithmetic.

Public API: the names below, and :mod:`.jit` for code that compiles plain functions the same
way. The underscore modules are the package's own; the property tests drive their kernels
directly.
"""

from devices.ordering._cycle_moves import hop_arrays
from devices.ordering.construct import best_directions, greedy_matching
from devices.ordering.search import (
    COMPILE_FROM,
    DEFAULT_EVALUATIONS,
    Order,
    budget_for,
    cycle_arrays,
    cycle_budget_for,
    neighbour_lists,
    open_order,
    order_paths,
    search_compiled,
    travel_length,
)

__all__ = [
    "COMPILE_FROM",
    "DEFAULT_EVALUATIONS",
    "Order",
    "best_directions",
    "budget_for",
    "cycle_arrays",
    "cycle_budget_for",
    "greedy_matching",
    "hop_arrays",
    "neighbour_lists",
    "open_order",
    "order_paths",
    "search_compiled",
    "travel_length",
]
