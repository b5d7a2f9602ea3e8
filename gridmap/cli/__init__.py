"""The command line: parses options, calls the library, turns errors into one line.

One module per group of commands (``simulate``, ``maps``, ``data``), each adding its commands to the
group in ``group``, which also holds the error handling and what the commands share.
"""

from . import data, maps, simulate  # noqa: F401 - each module adds its commands to the group
from .group import main, run

__all__ = ["main", "run"]
