"""The one error family of gridmap: the CLI turns each into a single line."""


class GridmapError(Exception):
    """Base of every error a user can cause with bad input."""


class InputError(GridmapError):
    """A file that is missing, unreadable or malformed."""


class RecordingError(GridmapError):
    """A recording that lacks what the requested work needs."""


class ParameterError(GridmapError):
    """An option value outside what the model or grid can accept."""


def shown(value: object) -> str:
    """A value as an error message may show it: scalars short, containers only by their kind and size.

    Never the whole of a YAML node: a 400-byte file of aliases can stand for
    gigabytes once printed.
    """
    if isinstance(value, (list, tuple)):
        return f"a list of {len(value)} items"
    if isinstance(value, dict):
        return f"a mapping of {len(value)} keys"
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."
