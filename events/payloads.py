"""The payload of every event type, one pydantic model per type and schema version.

:data:`PAYLOADS` maps each type to its versions; the newest (:data:`CURRENT_VERSION`) is what
clients send and what the engine's fold reads, and :data:`UPCASTERS` bring an older stored
payload up to it. The models are strict (no string-to-number coercion, no NaN, no unknown
fields); :mod:`events.schema` validates envelopes against them and exports their JSON Schema.
Coordinates are pixels of the document's working image.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field

from engine.defaults import PRESET_SUMMARIES
from engine.limits import MAX_ENHANCE_LEVELS, MAX_POINTS, MAX_RADIUS, MIN_ENHANCE_LEVELS, MIN_RADIUS

#: Largest absolute pixel coordinate accepted (no working image is anywhere near this).
MAX_COORD = 65536.0


class _Payload(BaseModel):
    # Strict: "3" is not a number and 1 is not a bool; ints are still accepted for floats.
    model_config = ConfigDict(
        strict=True, extra="forbid", allow_inf_nan=False, populate_by_name=True, frozen=True
    )


Coord = Annotated[float, Field(ge=-MAX_COORD, le=MAX_COORD)]
Point = Annotated[list[Coord], Field(min_length=2, max_length=2, description="[x, y] in pixels")]
Points = Annotated[
    list[Point],
    Field(
        min_length=1,
        max_length=MAX_POINTS,
        description="The brush path in image pixel coordinates of the working image.",
    ),
]
Radius = Annotated[
    float, Field(ge=MIN_RADIUS, le=MAX_RADIUS, description="Brush radius in pixels.")
]
JobId = Annotated[str, Field(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9_.:-]+$")]
Sha256 = Annotated[str, Field(pattern=r"^[0-9a-f]{64}$")]
Count = Annotated[int, Field(ge=0)]


class DocumentCreated(_Payload):
    """The first event of every document (seq 1); written by ``Store.create_document`` only."""

    image_sha256: Sha256
    params: dict[str, Any] = Field(description="engine.core.PrepareParams as a dict.")
    title: Annotated[str, Field(max_length=500)] = ""
    # a view choice, not an edit: the State and its hash are the same with or without it, and
    # a payload without one is stored (and hashed) exactly as before presets existed
    preset: Annotated[
        Literal[tuple(PRESET_SUMMARIES)] | None,
        Field(
            description="The engine.presets drawing the document's SVG export and editor default "
            "to (absent: the plain drawing, each region its mean colour).",
            exclude_if=lambda v: v is None,
        ),
    ] = None


class ThresholdSet(_Payload):
    """Set the global threshold lambda of the contour graph."""

    lambda_: Annotated[float, Field(alias="lambda", ge=0.0, le=1.0)]


class SplitStroke(_Payload):
    """Split brush ("Add edges"); ``shift`` forces freehand."""

    points: Points
    radius: Radius
    shift: bool = False


class MergeStroke(_Payload):
    """Merge brush ("Remove edges")."""

    points: Points
    radius: Radius


class SmoothStroke(_Payload):
    """Smooth brush: a geometry override of the edges matched to the stroke."""

    points: Points
    radius: Radius


class FreehandStroke(_Payload):
    """A new edge drawn by hand: snapped to image features, or placed as drawn."""

    points: Points
    radius: Radius
    mode: Literal["snap", "manual"]


class Undo(_Payload):
    """Undo the document's last undoable edit (the undo stack lives in the State)."""


class Redo(_Payload):
    """Redo the last undone edit."""


class PaintConfigured(_Payload):
    """Painting parameters; the config object is checked by engine.painting.PaintConfig."""

    config: dict[str, Any]


class PaintEnhanced(_Payload):
    """User-directed enhancement: the region under the mask re-segmented with more levels."""

    mask_points: Points
    radius: Radius
    levels: Annotated[int, Field(ge=MIN_ENHANCE_LEVELS, le=MAX_ENHANCE_LEVELS)]


class PlotStarted(_Payload):
    """A plot job began (devices). ``resume_from_line`` > 0 when it continues an earlier job."""

    job_id: JobId
    profile: Annotated[str, Field(min_length=1, max_length=200)]
    total_lines: Count = 0
    gcode_sha256: Sha256 | None = None
    device: Annotated[str, Field(max_length=500)] = ""
    resume_from_line: Count = 0
    options: dict[str, Any] = Field(default_factory=dict)


class PlotProgress(_Payload):
    """The plotter acknowledged G-code line ``line`` (0-based), in stroke ``stroke``."""

    job_id: JobId
    line: Count
    stroke: Count


class PlotFinished(_Payload):
    """A plot job ended."""

    job_id: JobId
    status: Literal["finished", "aborted", "error"]
    reason: Annotated[str, Field(max_length=2000)] = ""


#: type -> {schema_version: payload model}. Add a version by adding a model and an upcaster.
PAYLOADS: dict[str, dict[int, type[_Payload]]] = {
    "document.created": {1: DocumentCreated},
    "threshold.set": {1: ThresholdSet},
    "split.stroke": {1: SplitStroke},
    "merge.stroke": {1: MergeStroke},
    "smooth.stroke": {1: SmoothStroke},
    "freehand.stroke": {1: FreehandStroke},
    "undo": {1: Undo},
    "redo": {1: Redo},
    "paint.configured": {1: PaintConfigured},
    "paint.enhanced": {1: PaintEnhanced},
    "plot.started": {1: PlotStarted},
    "plot.progress": {1: PlotProgress},
    "plot.finished": {1: PlotFinished},
}
EVENT_TYPES: tuple[str, ...] = tuple(PAYLOADS)
CURRENT_VERSION: dict[str, int] = {t: max(v) for t, v in PAYLOADS.items()}

#: (type, from_version) -> function turning a payload of that version into version + 1.
UPCASTERS: dict[tuple[str, int], Any] = {}
