"""Exceptions raised on bad user input. Each message names the problem and what would be valid."""


class UniBYDError(Exception):
    """Base class of every error UniBYD raises on purpose."""


class HandError(UniBYDError, ValueError):
    """A robot hand could not be loaded or analysed (missing file, malformed model, no fingertips...)."""


class RenderError(UniBYDError, RuntimeError):
    """Offscreen rendering is not available (no OpenGL backend)."""


class DemoError(UniBYDError, ValueError):
    """A human demonstration is malformed, inconsistent or physically impossible."""


class BenchError(UniBYDError, ValueError):
    """A benchmark sweep or report cannot run as asked (unknown method, missing data or results)."""
