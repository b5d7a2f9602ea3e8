"""Keyboard teleoperation in the terminal: arrows drive, space stops, q quits; real time."""

from __future__ import annotations

import os
import select
import sys
import time
from dataclasses import dataclass, field
from typing import Any

from ..errors import InputError
from .motion import Situation

KEYS = {"\x1b[A": "up", "\x1b[B": "down", "\x1b[C": "right", "\x1b[D": "left", " ": "stop", "q": "quit", "Q": "quit"}
SPEED_STEP = 0.05  # m/s per key press
TURN_STEP = 0.2  # rad/s per key press
MAX_SPEED = 0.6
MAX_TURN = 1.5


def parse_keys(data: str) -> list[str]:
    """Key names in ``data`` (arrow escape sequences, space, q); anything else is ignored."""
    keys = []
    i = 0
    while i < len(data):
        for seq, name in KEYS.items():
            if data.startswith(seq, i):
                keys.append(name)
                i += len(seq)
                break
        else:
            i += 1
    return keys


@dataclass
class Teleop:
    """Use as a context manager: it puts the terminal in cbreak mode and restores it."""

    v: float = 0.0
    w: float = 0.0
    finished: bool = False
    _saved: Any = None
    _clock: float | None = None
    _fd: int = field(default=-1)

    def __enter__(self) -> Teleop:
        if not sys.stdin.isatty():
            raise InputError("--motion teleop needs an interactive terminal (standard input is not a TTY)")
        import termios
        import tty

        self._fd = sys.stdin.fileno()
        self._saved = termios.tcgetattr(self._fd)
        tty.setcbreak(self._fd)
        print("teleop: arrow keys drive, space stops, q quits", file=sys.stderr)
        return self

    def __exit__(self, *exc: object) -> None:
        if self._saved is not None:
            import termios

            termios.tcsetattr(self._fd, termios.TCSADRAIN, self._saved)
            self._saved = None

    def apply(self, key: str) -> None:
        if key == "up":
            self.v = min(MAX_SPEED, self.v + SPEED_STEP)
        elif key == "down":
            self.v = max(-MAX_SPEED, self.v - SPEED_STEP)
        elif key == "left":
            self.w = min(MAX_TURN, self.w + TURN_STEP)
        elif key == "right":
            self.w = max(-MAX_TURN, self.w - TURN_STEP)
        elif key == "stop":
            self.v = self.w = 0.0
        elif key == "quit":
            self.finished = True

    def command(self, s: Situation) -> tuple[float, float]:
        now = time.monotonic()
        if self._clock is None:
            self._clock = now - s.t
        # Teleop runs in real time: wait until the wall clock reaches simulated time.
        delay = self._clock + s.t - now
        ready, _, _ = select.select([self._fd], [], [], max(0.0, delay))
        if ready:
            for key in parse_keys(os.read(self._fd, 64).decode(errors="ignore")):
                self.apply(key)
            remaining = self._clock + s.t - time.monotonic()
            if remaining > 0:
                time.sleep(remaining)
        return self.v, self.w
