"""The engine's version, and which brush rules a Base's version selects.

``ENGINE_VERSION`` names everything the engine computes: a Base records the version it was
prepared by (``Base.engine_version``, kept with its document), and the brushes apply the rules
of that version, so a stored log replays to the same hashes after the brushes change. A change
of what a brush does for some payload is a new version here plus a rule below.
"""

from __future__ import annotations

#: What each engine version changed (the rules a Base of that version is prepared and edited
#: by). A new version appends its line.
CHANGELOG: dict[str, str] = {
    "1": "the first engine: Pb-style edge map, watershed hierarchy, contour graph, brushes",
    "2": "prepare's quality option (fast | best, the multiscale hierarchy): new edge maps",
    "3": "the spectral term in the merge order of the hierarchy",
    "4": "crest-weighted frontier means; Ward colour levels below λ 0.5",
    "5": "version 4's constants settled, so Bases cached by intermediate builds are not reused",
    "6": "the colour levels' Ward heights compiled (equal to higra's to ≤ 1.1e-16, not to the "
    "bit), so a Base cached by 5 is not taken for a 6 one",
    "7": "the colour co-occurrence (PMI) cue in the edge map",
    "8": "the oriented watershed: frontiers ranked by the detector's response across them",
    "9": "bounded brushes (strokes resampled and capped, the live wire kept near the stroke, "
    "Smooth linear); Freehand refuses a line separating nothing, leaves no sliver regions and "
    "keeps the smoothing of the edges it cuts",
    "10": "below λ 0.02 the leaves are split along thin structures (lines 1-4 px wide) and "
    "texture (new Bases only: a stored Base keeps its leaves, so no brush rule selects it; "
    "every cut above 0.02 is unchanged)",
    "11": "finer leaves: the fine end cut at λ 0.0005 instead of 0.002 (about 1.5x the leaves, "
    "for the compact drawing to merge by fit; every cut at λ ≥ 0.002 is unchanged); Split "
    "paints only edges lying along the stroke and, when neither Paint nor Cut closes a region, "
    "draws a Freehand edge along it (engine.brushes.split.ALONG_STROKE)",
    "12": "an edit that changes nothing (threshold.set to the λ already set, paint.configured "
    "with the settings already in force) leaves the undo and redo stacks as they were, as a "
    "brush that changes nothing does",
}

ENGINE_VERSION = "12"

#: The first version whose brushes bound their work (engine.brushes.bounds).
BOUNDED_BRUSHES = 9


#: The first version whose settings edits that change nothing keep the undo history.
QUIET_NO_OPS = 12


def version_number(version: str) -> int:
    """The integer of an engine version string ("8" -> 8); unknown forms count as current."""
    try:
        return int(version)
    except (TypeError, ValueError):
        return int(ENGINE_VERSION)


def bounded_brushes(base) -> bool:
    """Whether ``base`` (anything with ``engine_version``) takes the bounded brush rules."""
    return version_number(getattr(base, "engine_version", ENGINE_VERSION)) >= BOUNDED_BRUSHES


def quiet_no_ops(base) -> bool:
    """Whether, on ``base``, a settings edit that changes nothing leaves the history alone."""
    return version_number(getattr(base, "engine_version", ENGINE_VERSION)) >= QUIET_NO_OPS
