"""The document core: a Base, the States events make of it, and the views of a State.

- :mod:`engine.core.base`: :class:`PrepareParams`, :class:`Base`, :func:`prepare` (and its
  cached and byte forms), the Base codec.
- :mod:`engine.core.state`: :class:`Content`, :class:`State`, :func:`state_hash`, undo.
- :mod:`engine.core.fold`: :func:`apply_event` and the one table of State events.
- :mod:`engine.core.views`: regions, diffs, the SVG drawing and the stroke list of a State.
- :mod:`engine.core.snapshot`: a State as bytes and back.

Same Base + same events ⇒ the same State and hash on any machine: nothing here reads a clock,
draws unseeded random numbers, or iterates an unordered container into the output.

Public API: the names in ``__all__``, re-exported from the modules above.
"""

from engine.core.base import (
    BASE_FORMAT,
    Base,
    PrepareParams,
    base_from_bytes,
    base_to_bytes,
    image_id,
    prepare,
    prepare_bytes,
    prepare_cached,
)
from engine.core.fold import BRUSHES, STATE_EVENT_TYPES, STEPS, apply_event
from engine.core.snapshot import state_from_bytes, state_to_bytes, unpack_snapshot
from engine.core.state import (
    UNDO_DEPTH,
    Content,
    State,
    content_graph,
    hash_content,
    initial_state,
    state_hash,
)
from engine.core.views import (
    brush_mask,
    content_faces,
    diff_contents,
    region_labels,
    render_svg,
    state_faces,
    stroke_list,
)

__all__ = [
    "BASE_FORMAT",
    "BRUSHES",
    "STATE_EVENT_TYPES",
    "STEPS",
    "UNDO_DEPTH",
    "Base",
    "Content",
    "PrepareParams",
    "State",
    "apply_event",
    "base_from_bytes",
    "base_to_bytes",
    "brush_mask",
    "content_faces",
    "content_graph",
    "diff_contents",
    "hash_content",
    "image_id",
    "initial_state",
    "prepare",
    "prepare_bytes",
    "prepare_cached",
    "region_labels",
    "render_svg",
    "state_faces",
    "state_from_bytes",
    "state_hash",
    "state_to_bytes",
    "stroke_list",
    "unpack_snapshot",
]
