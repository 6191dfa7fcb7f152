"""The defaults a user meets first: the working size of an image and the starting level of
detail. Kept apart from the modules that use them, which load the image and hierarchy
libraries, so that the command line can show them in its help without loading anything."""

DEFAULT_MAX_SIDE = 1024  # working size: longest side in pixels
# the starting threshold: a moderate level of detail with the built-in detector
DEFAULT_LAMBDA = 0.5
