"""Pen-up travel minimisation: the order, and direction, in which to draw a set of paths.

:func:`order_paths` is the entry point; it reads only the paths' end points. The modules:

- :mod:`.search`: :func:`order_paths`, the effort budgets and the search's settings;
- :mod:`.construct`: the starting orders (greedy matching of end points) and the exact
  choice of directions for a given order;
- ``_open_search``: 2-opt / Or-opt / 3-opt and double-bridge kicks on the open order, for
  one-way paths and inputs under ``COMPILE_FROM`` paths;
- ``_cycle_search``: the search for reversible paths from ``COMPILE_FROM`` on, on the order
  closed into a cycle, with its reversals and run moves (``_cycle_moves``), local moves at
  one item (``_cycle_local``), sequential k-opt (``_kopt``), non-sequential moves
  (``_bridge``) and kicks (``_kicks``);
- ``_shared``: what both searches share; ``_jit``: how the kernels are compiled.
"""

from devices.ordering.search import (
    COMPILE_FROM,
    DEFAULT_EVALUATIONS,
    Order,
    budget_for,
    cycle_budget_for,
    order_paths,
    search_compiled,
    travel_length,
)

__all__ = [
    "COMPILE_FROM",
    "DEFAULT_EVALUATIONS",
    "Order",
    "budget_for",
    "cycle_budget_for",
    "order_paths",
    "search_compiled",
    "travel_length",
]
