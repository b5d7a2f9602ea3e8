"""Wall time and peak memory of one gridmap command, in a fresh interpreter (benchmarks, tests).

Peak memory is the process's own high-water mark of resident memory (``VmHWM``,
Linux), read as it exits. The operating system's figure for a child
(``ru_maxrss``) is not used: it keeps the high-water mark of the parent that
forked it, so a child of a big test run would look as big as its parent.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

# Runs the command line in the child and writes VmHWM (kB) to the file named by argv[1] at exit.
PROBE = """
import atexit, sys
out = sys.argv.pop(1)
def hwm():
    with open("/proc/self/status") as status:
        kb = next(line.split()[1] for line in status if line.startswith("VmHWM"))
    with open(out, "w") as f:
        f.write(kb)
atexit.register(hwm)
sys.argv[0] = "gridmap"
from gridmap.cli import main
main()
"""


class CommandFailed(RuntimeError):
    pass


def measured(args: list[str]) -> tuple[float, float]:
    """Seconds from start to exit and peak resident memory (MB) of ``gridmap ARGS``."""
    with tempfile.TemporaryDirectory() as folder:
        report = Path(folder) / "hwm"
        start = time.perf_counter()
        done = subprocess.run(
            [sys.executable, "-c", PROBE, str(report), *args],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            env={**os.environ},
        )
        wall = time.perf_counter() - start
        if done.returncode != 0:
            raise CommandFailed(f"gridmap {' '.join(args)}: {done.stderr.decode(errors='replace').strip()}")
        return wall, int(report.read_text()) / 1024
