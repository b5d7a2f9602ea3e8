"""The command group, its error handling and what the commands share (warnings, progress, aliases)."""

from __future__ import annotations

import copy
import os
import signal
import sys
from pathlib import Path
from types import FrameType
from typing import Any

import click

from .. import __version__
from ..errors import GridmapError


def _error(message: str) -> None:
    click.echo(f"gridmap: error: {message}", err=True)


def warn(message: str) -> None:
    click.echo(f"gridmap: warning: {message}", err=True)


def note(message: str) -> None:
    click.echo(f"gridmap: note: {message}", err=True)


def _terminate(signum: int, frame: FrameType | None) -> None:
    # SIGTERM stops a command the way Ctrl-C does, so that nothing is left half-written.
    raise KeyboardInterrupt


def run() -> None:
    """The program's entry point: the command, then a shutdown no late signal can turn into a traceback."""
    try:
        main()
    except KeyboardInterrupt:  # Ctrl-C or SIGTERM just as the command ended, past its own handling
        _error("interrupted")
        sys.exit(130)
    finally:
        try:
            signal.signal(signal.SIGINT, _exit_now)
            signal.signal(signal.SIGTERM, _exit_now)
        except KeyboardInterrupt:  # the signal came while the handlers were being set
            _exit_now(signal.SIGINT, None)


def _exit_now(signum: int, frame: FrameType | None) -> None:
    # The command is over and its files are whole; a signal during interpreter shutdown
    # would otherwise surface as a KeyboardInterrupt traceback from an atexit callback.
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(128 + signum)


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
            previous = signal.signal(signal.SIGTERM, _terminate)
        except ValueError:  # not the main thread
            previous = None
        try:
            status = super().main(args, prog_name, complete_var, False, **extra)
        except click.UsageError as exc:
            _error(f"{exc.format_message()} (see --help)")
            sys.exit(2)
        except click.ClickException as exc:
            _error(exc.format_message())
            sys.exit(exc.exit_code)
        except (click.Abort, KeyboardInterrupt):
            _error("interrupted")
            sys.exit(130)
        except RecursionError:
            _error("the input nests too deeply to read")
            sys.exit(1)
        except MemoryError:
            _error("out of memory; try a coarser --resolution or a smaller input")
            sys.exit(1)
        finally:
            if previous is not None:
                signal.signal(signal.SIGTERM, previous)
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


class Progress:
    """click's progress bar on a terminal (silent elsewhere), with lines printed above it, not into it."""

    def __init__(self, length: int, label: str) -> None:
        self.visible = sys.stderr.isatty() and length > 0
        self.bar: Any = click.progressbar(length=max(length, 1), label=label, file=sys.stderr, hidden=not self.visible)

    def __enter__(self) -> Progress:
        self.bar.__enter__()
        return self

    def __exit__(self, *exc: Any) -> None:
        self.bar.__exit__(*exc)

    def update(self, steps: int = 1) -> None:
        self.bar.update(steps)

    def to(self, done: int) -> None:
        self.bar.update(done - self.bar.pos)

    def echo(self, line: str, *, err: bool = False) -> None:
        if self.visible:
            sys.stderr.write("\r\033[K")
            sys.stderr.flush()
        click.echo(line, err=err)
        if self.visible:
            self.bar.render_progress()


def sensor_messages(path: Path) -> int:
    """Sensor messages in a recording, when its index says (for the progress bar); 0 if unknown."""
    try:
        from ..recording import open_recording

        source = open_recording(path)
    except Exception:  # the real error comes when mapping starts
        return 0
    try:
        kinds = ("sensor_msgs/msg/Range", "sensor_msgs/msg/LaserScan")
        return sum(max(c.count, 0) for c in source.channels.values() if c.typename in kinds)
    finally:
        source.close()


# The commands register themselves on `main` when imported.
