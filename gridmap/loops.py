"""Loops that numba compiles once they are given enough work, and that run as plain Python before.

Importing numba and loading its cached machine code costs about a second, more than a small job's
whole run: ``gridmap info`` reads a file's summary and the first seconds of its messages. So a loop
is written once, in the Python numba compiles, and marked with :func:`loop`; the wrapper that calls
it asks :func:`chosen` for the loop to run, which is the Python one until the work given to it in
this process passes a budget (what numba's start-up would cost), and the compiled one from then on.
Compiling one loop of a module compiles them all, so that the loops it calls are machine code too.
"""

from __future__ import annotations

import sys
import threading
from collections.abc import Callable
from typing import Any

_lock = threading.Lock()
_spent: dict[Callable[..., Any], int] = {}  # work each loop ran as Python so far


class Loop:
    """A loop not compiled yet: calling it runs it as Python (as a loop run as Python calls it)."""

    def __init__(self, func: Callable[..., Any], options: dict[str, Any]) -> None:
        self.py_func, self.options = func, options
        self.__name__, self.__doc__ = func.__name__, func.__doc__

    def __call__(self, *args: Any) -> Any:
        return self.py_func(*args)


def loop(**options: Any) -> Callable[[Callable[..., Any]], Loop]:
    """Mark a function as a loop numba compiles with ``options`` (``numba.njit``'s) on demand."""
    return lambda func: Loop(func, options)


def compiled(f: Any) -> Any:
    """``f`` compiled: on the first call for its module, every loop of the module is compiled (or
    loaded from numba's cache) and put in the module in place of its :class:`Loop`."""
    if not isinstance(f, Loop):
        return f
    module = sys.modules[f.py_func.__module__]
    with _lock:
        current = getattr(module, f.__name__)
        if not isinstance(current, Loop):
            return current
        import numba

        for name, value in list(vars(module).items()):
            if isinstance(value, Loop):
                setattr(module, name, numba.njit(**value.options)(value.py_func))
    return getattr(module, f.__name__)


def chosen(f: Any, work: int, budget: int, python: Callable[..., Any] | None = None) -> Any:
    """The loop to give ``work`` more units of work: as Python (``python``, else the loop's own code)
    while all the work run so far in this process stays within ``budget``, compiled from then on."""
    spent = _spent[f.py_func] = _spent.get(f.py_func, 0) + work  # only grows: once past, compiled for good
    return (python or f.py_func) if spent <= budget else compiled(f)
