"""The engine: pure computation from an image and events to a drawing and a painting, no I/O.

The public API is :mod:`engine.core`: ``prepare`` (image → Base), ``apply_event`` (the fold
step), ``state_hash`` and the views of a State (``render_svg``, ``stroke_list``, regions), the
snapshot and Base codecs; :mod:`engine.painting` and :mod:`engine.hardcopy` make stroke lists;
:mod:`engine.cache` is the bounded cache an owner passes in; :mod:`engine.errors` the errors
(``InputError`` for bad input). The rest are the stages, in data-flow order:

- image → edge map: ``image``, ``edges`` (its cues: ``cue_forms``, ``textons``,
  ``cooccurrence``, their compiled kernels in ``cue_kernels``; its crests: ``crests``), or
  ``learned_edges`` (the network in ``models``); both return ``oriented``'s edge map;
- edge map → hierarchy: ``watershed``, ``grid``, ``spectral``, ``owt``, ``hierarchy``
  (with ``mean_pb`` and ``region_tree``), ``colour_levels`` (with ``pieces``, ``ward``),
  ``ucm``;
- hierarchy → contour graph and regions: ``contour_graph``, ``chains``, ``regions``;
- events → State: ``core`` and the brushes (``brushes``); ``versions`` says which brush
  rules a Base's version selects;
- State → drawing: ``svg``, ``svg_text``, ``bezier``, ``gradients`` (with
  ``gradient_curves``), ``texture``, ``centre_lines``, ``fit_merge``, ``presets``.

Around them: ``defaults`` and ``limits`` (what a user may ask, shown in the help),
``deadline`` (cooperative cancellation of long work) and ``jit_cache`` (whether numba's disk
cache holds a module's kernels).

Nothing is imported here, so that ``engine.defaults`` / ``engine.limits`` (what the command
line shows in its help) load without the image libraries.
"""
