"""The one error family of gridmap: the CLI turns each into a single line."""


class GridmapError(Exception):
    """Base of every error a user can cause with bad input."""


class InputError(GridmapError):
    """A file that is missing, unreadable or malformed."""


class RecordingError(GridmapError):
    """A recording that lacks what the requested work needs."""


class ParameterError(GridmapError):
    """An option value outside what the model or grid can accept."""
