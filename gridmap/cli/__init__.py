"""The command line: parses options, calls the library, turns errors into one line.

One module per group of commands (``simulate``, ``maps``, ``data``); this one
holds the group, its error handling and what the commands share.
"""

from __future__ import annotations

import copy
import sys
from typing import Any

import click

from .. import __version__
from ..errors import GridmapError


def _error(message: str) -> None:
    click.echo(f"gridmap: error: {message}", err=True)


def warn(message: str) -> None:
    click.echo(f"gridmap: warning: {message}", err=True)


class GridmapGroup(click.Group):
    """Turns the library's errors and bad usage into one clear line and a non-zero exit."""

    def main(
        self,
        args: Any = None,
        prog_name: str | None = None,
        complete_var: str | None = None,
        standalone_mode: bool = True,
        **extra: Any,
    ) -> Any:
        if not standalone_mode:
            return super().main(args, prog_name, complete_var, standalone_mode, **extra)
        try:
            status = super().main(args, prog_name, complete_var, False, **extra)
        except click.UsageError as exc:
            _error(f"{exc.format_message()} (see --help)")
            sys.exit(2)
        except click.ClickException as exc:
            _error(exc.format_message())
            sys.exit(exc.exit_code)
        except click.Abort:
            _error("interrupted")
            sys.exit(130)
        sys.exit(status if isinstance(status, int) else 0)

    def invoke(self, ctx: click.Context) -> Any:
        try:
            return super().invoke(ctx)
        except GridmapError as exc:
            _error(str(exc))
            ctx.exit(1)


@click.group(cls=GridmapGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="gridmap")
def main() -> None:
    """Occupancy grid maps from sonar recordings of a mobile robot."""


def add_alias(command: click.Command, name: str) -> None:
    """The report's name for a command, listed as such in --help."""
    alias = copy.copy(command)
    alias.name = name
    alias.short_help = f"Alias of '{command.name}'."
    main.add_command(alias, name=name)


def _progress(length: int, label: str) -> Any:
    """click's progress bar on a terminal; a silent stand-in elsewhere."""
    return click.progressbar(length=length, label=label, file=sys.stderr, hidden=not sys.stderr.isatty())


# The commands register themselves on `main` when imported.
from . import data, maps, simulate  # noqa: E402, F401

__all__ = ["main"]
