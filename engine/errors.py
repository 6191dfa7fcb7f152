"""Errors a user can act on. Every package of brushgraph raises subclasses of these, so the CLI,
the hub and the HTTP layer can turn them into one-line messages or typed protocol errors."""


class BrushgraphError(Exception):
    """Base of all errors caused by input the user can fix (files, arguments, messages)."""


class InputError(BrushgraphError, ValueError):
    """A bad input file or argument: corrupt image, out-of-range parameter, unknown option."""
