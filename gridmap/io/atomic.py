"""Atomic writes: single files, and map sets that are replaced as a whole.

A set's files are first written under hidden temporary names
(``.NAME.PID.XXXX.tmp``), then renamed into place one after another, the manifest
last, and files of the old set that the new one does not have are removed;
Ctrl-C, SIGTERM and SIGHUP wait until the set is written (a moment), so they
find the new set whole. A full disk leaves the old set as it was and no
temporary file. Only a kill that
cannot be caught (SIGKILL) can leave a temporary file; the next write of the
same file removes it.
"""

from __future__ import annotations

import contextlib
import os
import signal
import tempfile
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

_UMASK = os.umask(0o022)
os.umask(_UMASK)
_HELD_SIGNALS = {signal.SIGINT, signal.SIGTERM, signal.SIGHUP}


@contextlib.contextmanager
def signals_held() -> Iterator[None]:
    """Ctrl-C, SIGTERM and SIGHUP wait until the block ends, then act as they would have.

    A Python-level handler that only takes note replaces the usual ones for the
    block (a signal whose handler is already queued runs that one, not the
    old), so no exception can land between two renames.
    """
    deferred: list[int] = []
    previous: dict[Any, Any] = {}

    def note(signum: int, frame: object) -> None:
        deferred.append(signum)

    try:
        for sig in _HELD_SIGNALS:
            previous[sig] = signal.signal(sig, note)
    except ValueError:  # not the main thread: signals are the main thread's business
        previous.clear()
    try:
        yield
    finally:
        for held, restored in previous.items():
            signal.signal(held, restored)
        if deferred:
            first = deferred[0]
            handler = previous.get(first)
            if callable(handler):
                handler(first, None)
            elif handler == signal.SIG_DFL:
                signal.raise_signal(first)


def _clean_stale(path: Path) -> None:
    """Remove temporaries of ``path`` left by processes that no longer run (a SIGKILL)."""
    for stale in path.parent.glob(f".{glob_escape(path.name)}.*.tmp"):
        parts = stale.name[len(path.name) + 2 :].split(".")
        try:
            pid = int(parts[0])
            os.kill(pid, 0)
        except (ValueError, IndexError):
            continue
        except ProcessLookupError:
            stale.unlink(missing_ok=True)
        except PermissionError:
            continue


def glob_escape(name: str) -> str:
    return "".join(f"[{c}]" if c in "*?[" else c for c in name)


class _Staged:
    """One file's bytes on disk under a hidden temporary name."""

    def __init__(self, path: Path, data: bytes) -> None:
        self.path = path
        _clean_stale(path)
        fd, name = tempfile.mkstemp(prefix=f".{path.name}.{os.getpid()}.", suffix=".tmp", dir=path.parent)
        self.tmp: Path | None = Path(name)
        try:
            os.fchmod(fd, 0o666 & ~_UMASK)  # mkstemp makes owner-only files; maps follow the umask
            with os.fdopen(fd, "wb") as f:
                f.write(data)
        except BaseException:
            self.discard()
            raise

    def commit(self) -> None:
        assert self.tmp is not None
        os.replace(self.tmp, self.path)
        self.tmp = None

    def discard(self) -> None:
        if self.tmp is not None:
            self.tmp.unlink(missing_ok=True)
            self.tmp = None


def write_atomic(path: Path, data: bytes) -> None:
    write_set({path: data})


def write_set(files: dict[Path, bytes], *, remove: Iterable[Path] = ()) -> None:
    """Write every file of ``files`` (in order; put the manifest last), then remove ``remove``;
    on failure before the renames nothing has changed."""
    staged: list[_Staged] = []
    with signals_held():
        try:
            for path, data in files.items():
                path.parent.mkdir(parents=True, exist_ok=True)
                staged.append(_Staged(path, data))
            for item in staged:
                item.commit()
            for path in remove:
                if path not in files:
                    path.unlink(missing_ok=True)
        finally:
            for item in staged:
                item.discard()
