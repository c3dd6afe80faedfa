"""User-facing errors: each names the problem and the fix, and the CLI prints it as one line."""


class DrRenderError(Exception):
    """Base class for errors caused by input or environment rather than by a bug."""
