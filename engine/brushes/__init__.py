"""The editing brushes of seed 000 (Local Editing): Split (Paint / Cut / Freehand), Merge, Smooth.

Each handler is a pure function ``(base, content, payload, event_id) -> (Content, report)``;
:mod:`engine.core.fold` registers :data:`HANDLERS` into its table of State events, and its
``apply_event`` keeps the undo / redo stacks. This package imports nothing of
``engine.core``, so that package can import it.

The modules, from the handlers down:

- the brushes: :mod:`engine.brushes.split` (Paint, Cut, else Freehand),
  :mod:`engine.brushes.merge`, :mod:`engine.brushes.smooth`, :mod:`engine.brushes.freehand`
  (a new edge drawn by hand) with :mod:`engine.brushes.freehand_fix` (what an insertion leaves,
  made to match the drawing);
- what they share: :mod:`engine.brushes.brush_stroke` (the stroke: checks, resampling, stroke
  map), :mod:`engine.brushes.context` (a Content's map, faces and index; the post-edit
  cleanup), :mod:`engine.brushes.bounds` (limits on a brush's work), :mod:`engine.brushes.index`
  (which edge runs where), :mod:`engine.brushes.kmeans` (K = 2 on strengths),
  :mod:`engine.brushes.paths` (shortest paths over edges);
- the planar map after Freehand insertions: :mod:`engine.brushes.topology`, with
  :mod:`engine.brushes.leaf_cut` (leaves cut by the path) and :mod:`engine.brushes.retrace`
  (the contour graph re-traced);
- for tests and studies: :mod:`engine.brushes.synthetic` (a Base of a known partition) and
  :mod:`engine.brushes.metric` (the seed's error metric between two drawings).

Public API: :data:`HANDLERS` and the four handlers; the modules above for the rest.
"""

from engine.brushes.freehand import freehand_stroke
from engine.brushes.merge import merge_stroke
from engine.brushes.smooth import smooth_stroke
from engine.brushes.split import split_stroke

HANDLERS = {
    "split.stroke": split_stroke,
    "merge.stroke": merge_stroke,
    "smooth.stroke": smooth_stroke,
    "freehand.stroke": freehand_stroke,
}

__all__ = ["HANDLERS", "freehand_stroke", "merge_stroke", "smooth_stroke", "split_stroke"]
