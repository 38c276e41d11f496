"""Exception types.

Every error a user can cause (a bad file, a bad parameter) is an :class:`McdfError`;
the CLI prints it as one line and exits with status 2. Anything else is a bug.
"""


class McdfError(Exception):
    """Base class for errors caused by input or usage, never by a bug in mcdf."""


class McdfFormatError(McdfError, ValueError):
    """A ``.mcdf`` file is malformed, truncated, corrupt or beyond the reader's limits."""


class InputImageError(McdfError, ValueError):
    """An input image cannot be read, or is beyond the configured limits."""


class StageError(McdfError):
    """A pipeline stage (built-in or plugin) failed or returned something invalid."""
