"""Mutation testing: do the tests notice when the code that draws the maps is wrong?

Three steps, each in a scratch copy of the working tree (the tree itself is never touched):

    python scripts/mutate.py named          # the bugs listed below, one at a time, each must fail a test
    python scripts/mutate.py mutmut         # every mutant mutmut makes in models, engine, io and evaluate
    python scripts/mutate.py confirm        # what mutmut left alive, written into the source and tested again

The mutmut run takes hours on two cores; it resumes where it stopped when run again with the
same --workdir, and ``--paths`` narrows it to some files. ``mutmut results`` in the work
directory lists the survivors, ``mutmut show NAME`` shows one. ``confirm`` then applies each
survivor to a plain copy of the source (mutmut's trampolines miss code run at import and calls
made by module-scoped fixtures) and fails unless every mutant still alive is explained in
equivalent_mutants.txt.
"""

from __future__ import annotations

import ast
import concurrent.futures
import hashlib
import json
import os
import queue
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import click

sys.path.insert(0, str(Path(__file__).resolve().parent))
from mutant_changes import change_in  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
MUTATED = ["gridmap/models", "gridmap/engine", "gridmap/io", "gridmap/evaluate"]
# Tests that start clusters or long child processes: mutants live in mutmut's trampolines in
# this process, which child processes and Dask workers do not see.
NOT_FOR_MUTANTS = ["tests/app/test_cluster.py", "tests/app/test_scale.py"]


@dataclass(frozen=True)
class Named:
    """A small bug that changes what a user sees, with the tests most likely to see it."""

    what: str
    path: str
    old: str
    new: str
    tests: tuple[str, ...]


NAMED = [
    Named(
        "fuzzy occupancy score inverted",
        "gridmap/models/fuzzy.py",
        'return (1.0 + outputs["ept"] - outputs["occ"]) / 2',
        'return (1.0 + outputs["occ"] - outputs["ept"]) / 2',
        ("tests/models/test_meaning.py", "tests/models/test_models.py", "tests/models/test_theories.py"),
    ),
    Named(
        "ept = occ for the probability models",
        "gridmap/models/probability.py",
        'return {"occ": occ, "ept": 1.0 - occ}',
        'return {"occ": occ, "ept": occ}',
        ("tests/models/test_meaning.py", "tests/models/test_models.py", "tests/models/test_theories.py"),
    ),
    Named(
        "PGM rows not flipped",
        "gridmap/io/pgm.py",
        "    return levels[::-1]\n",
        "    return levels\n",
        ("tests/io/test_io.py", "tests/models/test_theories.py"),
    ),
    Named(
        "PNG without the never-observed colour",
        "gridmap/io/png.py",
        "    rgb[~observed] = UNKNOWN_RGB\n",
        "",
        ("tests/models/test_meaning.py", "tests/io/test_io.py"),
    ),
    Named(
        "--layers validated, then ignored",
        "gridmap/app/compute.py",
        "    for name in wanted:\n        path = outdir",
        "    for name in layers:\n        path = outdir",
        ("tests/cli/test_cli.py",),
    ),
    Named(
        "wander ignores its sonars",
        "gridmap/sim/motion.py",
        "        front = np.abs(bearings) <= math.radians(45)\n",
        "        front = np.abs(bearings) < 0\n",
        ("tests/sim/test_sim.py",),
    ),
]
# Mutants mutmut reported as surviving that the suite does catch when they are applied to the
# source: mutmut maps tests to functions by tracing calls, and calls made while a module-scoped
# fixture builds its maps are not traced to the tests that check those maps.
NAMED += [
    Named(what, path, old, new, tests)
    for what, path, old, new, tests in [
        (
            "PNG rows not flipped",
            "gridmap/io/png.py",
            "    return rgb[::-1]\n",
            "    return rgb[::+1]\n",
            ("tests/models/test_meaning.py",),
        ),
        (
            "grey scaled by 256",
            "gridmap/io/png.py",
            "np.rint(255 * np.asarray(values",
            "np.rint(256 * np.asarray(values",
            ("tests/models/test_meaning.py",),
        ),
        (
            "report models swapped",
            "gridmap/models/report.py",
            'if fusion.name == "bayes":',
            'if fusion.name != "bayes":',
            ("tests/models/test_models.py",),
        ),
        (
            "summary line digits",
            "gridmap/evaluate/metrics.py",
            "digits: int = 3)",
            "digits: int = 4)",
            ("tests/evaluate/test_evaluate.py",),
        ),
        (
            "panel offset",
            "gridmap/io/png.py",
            "x = k * (w + PANEL_GAP)",
            "x = k * (w - PANEL_GAP)",
            ("tests/io/test_io.py",),
        ),
        (
            "label colour",
            "gridmap/io/png.py",
            'label, fill="black", font=font)',
            "label, fill=None, font=font)",
            ("tests/io/test_io.py",),
        ),
        (
            "exact precision",
            "gridmap/evaluate/metrics.py",
            "int((called & truth.occupied).sum()) / predicted",
            "int((called | truth.occupied).sum()) / predicted",
            ("tests/evaluate/test_evaluate.py",),
        ),
        (
            "speckle area",
            "gridmap/evaluate/metrics.py",
            "(free_cells * resolution**2)",
            "(free_cells * resolution**3)",
            ("tests/evaluate/test_evaluate.py",),
        ),
        (
            "bilevel PGM refused",
            "gridmap/io/pgm.py",
            "if not (0 < maxval < 65536):",
            "if not (1 < maxval < 65536):",
            ("tests/io/test_reading_maps.py",),
        ),
        (
            "PGM bytes after the image read",
            "gridmap/io/pgm.py",
            "dtype=dtype, count=count, offset=pos)",
            "dtype=dtype, offset=pos)",
            ("tests/io/test_reading_maps.py",),
        ),
    ]
]


MUTMUT = str(Path(sys.executable).parent / "mutmut")


# What ``mutmut show NAME`` prints, for many names in one process (one ``mutmut show`` each takes
# seconds to start and load its state).
SHOW = """
import json, sys
from mutmut.__main__ import find_mutant, status_by_exit_code
from mutmut.mutation.diff_apply import get_diff_for_mutant
shown = {}
for name in json.load(sys.stdin):
    found = find_mutant(name)
    status = status_by_exit_code[found.exit_code_by_key[name]]
    shown[name] = f"# {name}: {status}\\n" + get_diff_for_mutant(name, path=found.path) + "\\n"
json.dump(shown, sys.stdout)
"""


def shown(workdir: Path, names: list[str]) -> dict[str, str]:
    """Each mutant's ``mutmut show`` output: its status and its diff."""
    python = str(Path(MUTMUT).parent / "python")
    done = subprocess.run(
        [python, "-c", SHOW], cwd=workdir, input=json.dumps(names), capture_output=True, text=True, check=True
    )
    return dict(json.loads(done.stdout))


def survived(workdir: Path) -> list[str]:
    """The mutants mutmut's last run in ``workdir`` left alive."""
    listed = subprocess.run([MUTMUT, "results"], cwd=workdir, capture_output=True, text=True).stdout
    return [line.split(":")[0].strip() for line in listed.splitlines() if line.strip().endswith("survived")]


def scratch_copy(workdir: Path) -> None:
    """The working tree (package with its built extension, tests, configuration) copied to ``workdir``."""
    workdir.mkdir(parents=True, exist_ok=True)
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", "mutants", ".hypothesis")
    for name in ("gridmap", "tests", "recordings"):
        shutil.copytree(ROOT / name, workdir / name, ignore=ignore, dirs_exist_ok=True)
    for name in ("pyproject.toml", "README.md"):
        shutil.copy2(ROOT / name, workdir / name)


def pytest_in(
    workdir: Path, tests: tuple[str, ...] | list[str], timeout: float | None = None, profile: str | None = None
) -> subprocess.CompletedProcess[str]:
    """pytest on ``tests`` in ``workdir``, under hypothesis ``profile`` (tests/conftest.py) if given."""
    env = {"PYTHONPATH": str(workdir), "PATH": "/usr/bin:/bin"}
    if profile is not None:
        env["GRIDMAP_HYPOTHESIS_PROFILE"] = profile
    command = [sys.executable, "-m", "pytest", "-q", "-x", "-p", "no:cacheprovider", *tests]
    return subprocess.run(command, cwd=workdir, env=env, capture_output=True, text=True, timeout=timeout)


def first_failure(output: str) -> str:
    failed = [line.split(" - ")[0] for line in output.splitlines() if line.startswith(("FAILED", "ERROR"))]
    return failed[0] if failed else "(none)"


@click.group()
def main() -> None:
    """Mutation testing of gridmap (see the module docstring)."""


@main.command()
@click.option("--workdir", type=click.Path(path_type=Path), default=Path("/tmp/gridmap-named-mutants"))
def named(workdir: Path) -> None:
    """Apply each listed bug to a fresh scratch copy; each must fail at least one test."""
    escaped = 0
    for bug in NAMED:
        shutil.rmtree(workdir, ignore_errors=True)
        scratch_copy(workdir)
        target = workdir / bug.path
        text = target.read_text()
        if bug.old not in text:
            raise click.ClickException(f"{bug.path}: the code to mutate for '{bug.what}' is no longer there")
        target.write_text(text.replace(bug.old, bug.new, 1))
        started = time.perf_counter()
        done = pytest_in(workdir, bug.tests)
        caught = done.returncode != 0
        escaped += not caught
        verdict = f"caught by {first_failure(done.stdout)}" if caught else "NOT CAUGHT"
        click.echo(f"{bug.what:42s} {verdict}  ({time.perf_counter() - started:.0f} s)")
    shutil.rmtree(workdir, ignore_errors=True)
    sys.exit(1 if escaped else 0)


@main.command()
@click.option("--workdir", type=click.Path(path_type=Path), default=Path("/tmp/gridmap-mutmut"))
@click.option("--paths", multiple=True, help="Files or folders to mutate (default: models, engine, io, evaluate).")
@click.option("--children", type=int, default=2, show_default=True, help="Mutants tested at once.")
@click.option(
    "--survivors", is_flag=True, help="Test again only what survived the last run, with the tests as they are now."
)
def mutmut(workdir: Path, paths: tuple[str, ...], children: int, survivors: bool) -> None:
    """Run mutmut over the map-making code in a scratch copy, then list what survived."""
    if shutil.which("mutmut") is None and not Path(MUTMUT).exists():
        raise click.ClickException("mutmut is not installed: pip install mutmut")
    scratch_copy(workdir)
    patterns = [p if p.endswith(".py") else f"{p.rstrip('/')}/*" for p in (paths or MUTATED)]
    ignored = "".join(f', "--ignore={t}"' for t in NOT_FOR_MUTANTS)
    config = (
        "\n[tool.mutmut]\n"
        'source_paths = ["gridmap"]\n'
        f"only_mutate = {patterns!r}\n"
        'also_copy = ["recordings"]\n'
        'pytest_add_cli_args_test_selection = ["tests"]\n'
        f'pytest_add_cli_args = ["-p", "no:cacheprovider"{ignored}]\n'
    ).replace("'", '"')
    pyproject = workdir / "pyproject.toml"
    pyproject.write_text(pyproject.read_text() + config)
    names: list[str] = []
    if survivors:
        names = survived(workdir)
        # The tests changed: which test calls which function is traced again.
        (workdir / "mutants" / "mutmut-stats.json").unlink(missing_ok=True)
    # A few hypothesis draws per property test: confirm tests what survives with the full set.
    quick = {**os.environ, "GRIDMAP_HYPOTHESIS_PROFILE": "mutants"}
    subprocess.run([MUTMUT, "run", "--max-children", str(children), *names], cwd=workdir, env=quick, check=False)
    subprocess.run([MUTMUT, "results"], cwd=workdir, check=False)


# What each part of the code is checked by, for mutants applied to the file (``confirm``), on top
# of the tests mutmut traced into the mutated function.
TESTS_OF = {  # the longest matching prefix counts
    "gridmap/models/forward.py": ("tests/models/test_forward.py", "tests/models/test_meaning.py"),
    "gridmap/models": (
        "tests/models/test_models.py",
        "tests/models/test_theories.py",
        "tests/models/test_meaning.py",
        "tests/engine/test_engine.py",
    ),
    "gridmap/engine": (
        "tests/app/test_batch.py::test_time_slices_merged_are_the_one_pass_map",
        "tests/engine/test_engine.py",
        "tests/models/test_models.py",  # the reading policy's checks and cases
        "tests/models/test_meaning.py",
        "tests/models/test_theories.py",
    ),
    "gridmap/io": (
        "tests/io/test_io.py",
        "tests/io/test_reading_maps.py",
        "tests/test_toolchain.py",
        "tests/models/test_meaning.py",
    ),
    "gridmap/evaluate": (
        "tests/evaluate/test_evaluate.py",
        "tests/models/test_meaning.py",
        "tests/models/test_theories.py",
    ),
}
EXPLAINED = Path(__file__).with_name("equivalent_mutants.txt")
TIMEOUT = 900  # seconds for one mutant's tests; the slowest set takes about three minutes


def explanations() -> list[tuple[str, str, str]]:
    """(function, change, why the mutant cannot change what a user sees) from EXPLAINED."""
    rows = []
    for line in EXPLAINED.read_text().splitlines():
        if line.strip() and not line.startswith("#"):
            function, rest = line.split(" | ", 1)
            change, why = rest.rsplit(" | ", 1)  # a change may hold " | " (the operator, between spaces)
            rows.append((function.strip(), change.strip(), why.strip()))
    return rows


# In the work directory: the digest of each mutant (its change, shown with the whole function it
# is in) that a confirm run killed. A mutant whose function changed since has a new digest.
KILLED_ONCE_APPLIED = "killed-once-applied.txt"


def digest(diff: str, source: Path, function: str) -> str:
    """What identifies a mutant: its change and the whole function it is in, as it is now."""
    tree = ast.parse(text := source.read_text())
    owner, _, name = function.rpartition(".")
    scopes = (
        [node for node in ast.walk(tree) if isinstance(node, ast.ClassDef) and node.name == owner] if owner else [tree]
    )
    bodies = [
        ast.get_source_segment(text, node) or ""
        for scope in scopes
        for node in ast.iter_child_nodes(scope)
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef) and node.name == name
    ]
    return hashlib.sha256("\n".join([diff, *bodies]).encode()).hexdigest()


def function_of(mutant: str) -> str:
    """``gridmap.io.png.x_encode_png__mutmut_3`` -> ``gridmap.io.png.encode_png`` (methods: ``Class.method``)."""
    module, _, mangled = mutant.partition("__mutmut_")[0].rpartition(".")
    name = mangled[2:].replace("ǁ", ".") if mangled.startswith("xǁ") else mangled.removeprefix("x_")
    return f"{module}.{name}"


def why_equivalent(mutant: str, diff: str, rows: list[tuple[str, str, str]]) -> str | None:
    function, changed = function_of(mutant), change_in(diff)
    for explained_function, change, why in rows:
        if explained_function == function and change == changed:
            return why
    return None


@dataclass(frozen=True)
class Applied:
    """One mutant mutmut left alive, written into the source: what to test it with."""

    name: str
    diff: str
    path: str
    mutated: str  # the whole file with the mutant's change made
    tests: list[str]
    why: str | None  # its line in equivalent_mutants.txt, if any
    key: str  # its digest, recorded once it is killed


def applied(source: Path, diff: str, function: str) -> str | None:
    """The source of ``source`` as it is now with mutmut's change in ``diff`` made to it, or None
    where the code it changed is no longer there (changed since mutmut ran: run mutmut again)."""
    lines = diff.splitlines()
    hunk = [line or " " for line in lines[next(k for k, line in enumerate(lines) if line.startswith("@@")) + 1 :]]
    text = source.read_text()
    start = text.find(f"def {function}(")
    if start < 0:
        return None
    start = text.rfind("\n", 0, start) + 1  # the hunk may begin with the def line, indented
    for indent in ("", "    ", "        "):  # mutmut shows a method's body as if it were a function's
        old = "\n".join(indent + line[1:] if line[1:] else "" for line in hunk if line[0] in " -")
        new = "\n".join(indent + line[1:] if line[1:] else "" for line in hunk if line[0] in " +")
        at = text.find(old, start)
        if at >= 0:
            return text[:at] + new + text[at + len(old) :]
    return _applied_by_lines(text, hunk, start, source)


def _indent(line: str) -> int:
    return len(line) - len(line.lstrip())


def _applied_by_lines(text: str, hunk: list[str], start: int, source: Path) -> str | None:
    """The same, line by line where the hunk does not match as text: a docstring's continued lines
    keep their indentation while mutmut dedents the method, and the hunk may begin with a blank
    line before the def. Lines are compared stripped; the changed lines get the source's indent."""
    while hunk and hunk[0][0] == " " and not hunk[0][1:].strip():
        hunk = hunk[1:]
    while hunk and hunk[-1][0] == " " and not hunk[-1][1:].strip():
        hunk = hunk[:-1]
    before = [line for line in hunk if line[0] in " -"]
    old = [line[1:] for line in before]
    src = text.split("\n")
    first = text.count("\n", 0, start)
    # The indent to give the new lines is the removed line's: a context line may be a docstring's.
    anchor = next((k for k, line in enumerate(before) if line[0] == "-" and line[1:].strip()), None)
    if anchor is None:
        return None
    for at in range(first, len(src) - len(old) + 1):
        if all(src[at + k].strip() == line.strip() for k, line in enumerate(old)):
            shift = " " * (_indent(src[at + anchor]) - _indent(old[anchor]))
            out, k = [], at
            for line in hunk:
                if line[0] == " ":
                    out.append(src[k])
                    k += 1
                elif line[0] == "-":
                    k += 1
                else:
                    out.append(shift + line[1:] if line[1:].strip() else "")
            mutated = "\n".join(src[:at] + out + src[k:])
            try:  # a mutant that would not even compile is not what mutmut made
                compile(mutated, str(source), "exec")
            except SyntaxError:
                return None
            return mutated
    return None


@main.command()
@click.option("--workdir", type=click.Path(path_type=Path), default=Path("/tmp/gridmap-mutmut"))
@click.option("--children", type=int, default=2, show_default=True, help="Mutants tested at once.")
@click.option("--every", is_flag=True, help="Test the mutants explained as equivalent again too.")
@click.option(
    "--again",
    type=click.Path(exists=True, path_type=Path),
    help="Only the mutants an earlier confirm's output (this file) left not explained.",
)
def confirm(workdir: Path, children: int, every: bool, again: Path | None) -> None:
    """Apply each mutant mutmut left alive to a plain copy of the source and run its tests there.

    mutmut switches mutants inside functions at call time, so it cannot switch code that runs at
    import (the registry's entries), and it credits a test only with the calls the test makes
    itself, not those of the module-scoped fixtures it uses. Written into the file, a mutant meets
    every test that could see it. What still survives must be in equivalent_mutants.txt.
    """
    names = survived(workdir)
    killed_before = workdir / KILLED_ONCE_APPLIED
    known = set(killed_before.read_text().split()) if killed_before.exists() else set()
    if again is not None:
        left = {line.split(":")[0] for line in again.read_text().splitlines() if line.endswith("NOT EXPLAINED")}
        names = [name for name in names if name in left]
    traced = json.loads((workdir / "mutants" / "mutmut-stats.json").read_text())["tests_by_mangled_function_name"]
    rows = explanations()
    jobs: list[Applied] = []
    earlier = 0  # killed by an earlier confirm, with the function as it is now
    stale: list[str] = []
    explained: list[tuple[str, str]] = []  # listed in equivalent_mutants.txt: not run again unless --every
    diffs = shown(workdir, names)
    for name in names:
        diff = diffs[name]
        path = next(line[4:].strip() for line in diff.splitlines() if line.startswith("+++ ")).removeprefix("b/")
        mutated = applied(ROOT / path, diff, function_of(name).rpartition(".")[2])
        if mutated is None:
            stale.append(name)
            continue
        module = name.partition("__mutmut_")[0].rpartition(".")[0]
        key = digest(diff, ROOT / path, function_of(name).removeprefix(f"{module}."))
        if key in known:
            earlier += 1
            continue
        why = why_equivalent(name, diff, rows)
        if why is not None and not every:
            explained.append((name, why))
            continue
        files = TESTS_OF[max((part for part in TESTS_OF if path.startswith(part)), key=len)]
        ids = sorted(traced.get(name.partition("__mutmut_")[0], ()))
        tests = [*files, *(t for t in ids if t.split("::")[0] not in files and t.split("::")[0] not in NOT_FOR_MUTANTS)]
        jobs.append(Applied(name, diff, path, mutated, tests, why, key))
    trees = [workdir.with_name(f"{workdir.name}-confirm-{k}") for k in range(children)]
    for tree in trees:
        shutil.rmtree(tree, ignore_errors=True)
        scratch_copy(tree)
    survivors: list[tuple[str, str]] = []
    unexplained = killed = 0

    def check(job: Applied, tree: Path) -> bool:
        target = tree / job.path
        original = target.read_text()
        target.write_text(job.mutated)
        try:
            # Most mutants fail on a few draws; only what passes them meets the full set.
            return any(pytest_in(tree, job.tests, TIMEOUT, profile).returncode != 0 for profile in ("mutants", None))
        except subprocess.TimeoutExpired:  # the mutant hangs a test: caught
            return True
        finally:
            target.write_text(original)

    with concurrent.futures.ThreadPoolExecutor(children) as pool:
        free: queue.Queue[Path] = queue.Queue()
        for tree in trees:
            free.put(tree)

        def run(job: Applied) -> bool | str:
            """Killed or not; or why it is equivalent, for a mutant explained in the file since the
            run began (a long run need not be started again for that)."""
            since = None if every or job.why is not None else why_equivalent(job.name, job.diff, explanations())
            if since is not None:
                return since
            tree = free.get()
            try:
                return check(job, tree)
            finally:
                free.put(tree)

        for job, verdict in zip(jobs, pool.map(run, jobs), strict=True):
            if isinstance(verdict, str):
                explained.append((job.name, verdict))
                continue
            if verdict:
                killed += 1
                click.echo(f"{job.name}: killed once applied")
                with killed_before.open("a") as record:
                    record.write(f"{job.key}\n")
                continue
            unexplained += job.why is None
            survivors.append((job.name, job.why or "NOT EXPLAINED"))
            click.echo(f"{job.name}: survives; {job.why or 'NOT EXPLAINED'}")
            if job.why is None:
                click.echo("\n".join(f"    {line}" for line in job.diff.splitlines() if line[:1] in "+-"))
    for tree in trees:
        shutil.rmtree(tree, ignore_errors=True)
    for name, why in explained:
        click.echo(f"{name}: equivalent, not run again; {why}")
    for name in stale:
        click.echo(f"{name}: the code it changed is no longer there; run mutmut again on it")
    click.echo(
        f"{len(names)} left alive by mutmut: {killed} killed once applied to the source "
        f"(and {earlier} killed so by an earlier run), "
        f"{len(survivors) - unexplained + len(explained)} equivalent (explained), {unexplained} not explained, "
        f"{len(stale)} of code changed since"
    )
    sys.exit(1 if unexplained else 0)


if __name__ == "__main__":
    main()
