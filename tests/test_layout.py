"""The package's shape: small modules, imports that run one way, theory names only in ``models/``."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import gridmap

PACKAGE = Path(gridmap.__file__).parent
MAX_LINES = 500
THEORY_NAMES = re.compile(r"""(==|!=)\s*["'](ray|forward|cone|p1|p2|ds|rsl|fuzzy|ray-logodds)["']""")


def _modules() -> dict[str, Path]:
    found = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
        found[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return found


def _imports(name: str, path: Path, modules: dict[str, Path]) -> set[str]:
    """The package's modules that ``name`` imports when it is first imported (module level, not
    under TYPE_CHECKING)."""
    package = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
    out = set()
    for node in ast.parse(path.read_text()).body:
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.dump(node.test):
            continue
        for n in node.body if isinstance(node, ast.Try) else [node]:
            if isinstance(n, ast.ImportFrom):
                base = package[: len(package) - n.level + 1] if n.level else []
                target = ".".join(base + ([n.module] if n.module else []))
                for alias in n.names:
                    full = f"{target}.{alias.name}"
                    out.add(full if full in modules else target)
            elif isinstance(n, ast.Import):
                out.update(alias.name for alias in n.names)
    return out & modules.keys()


def test_no_module_is_over_500_lines():
    long = {name: n for name, path in _modules().items() if (n := len(path.read_text().splitlines())) > MAX_LINES}
    assert not long


def test_no_module_imports_itself_through_others():
    modules = _modules()
    graph = {name: _imports(name, path, modules) - {name} for name, path in modules.items()}
    cycles = []
    for start in graph:
        stack, seen = [(start, [start])], set()
        while stack:
            node, trail = stack.pop()
            for nxt in graph[node]:
                if nxt == start:
                    cycles.append(trail)
                elif nxt not in seen:
                    seen.add(nxt)
                    stack.append((nxt, [*trail, nxt]))
    assert not cycles, cycles[:3]


def test_theory_names_are_compared_only_in_models():
    outside = [
        f"{path.relative_to(PACKAGE)}:{k}"
        for path in _modules().values()
        if "models" not in path.relative_to(PACKAGE).parts
        for k, line in enumerate(path.read_text().splitlines(), 1)
        if THEORY_NAMES.search(line)
    ]
    assert not outside


TESTS = Path(__file__).parent
SHARED = {"helpers", "bagtools", "synthetic"}  # the builders the tests share


def test_tests_mirror_the_package_and_import_only_the_shared_builders():
    """A folder of tests per subpackage (``tests/slam`` for ``gridmap/slam``); modules of the top-level
    package are tested at the top. A test module imports the package and the shared builders, never
    another test module or the conftest."""
    folders = {p.name for p in TESTS.iterdir() if p.is_dir() and (p / "__init__.py").exists()}
    packages = {p.name for p in PACKAGE.iterdir() if p.is_dir() and any(p.glob("*.py"))}
    assert folders <= packages, folders - packages
    borrowed = []
    for path in sorted(TESTS.rglob("test_*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            names = [node.module or ""] if isinstance(node, ast.ImportFrom) and not node.level else []
            names += [a.name for a in node.names] if isinstance(node, ast.Import) else []
            if isinstance(node, ast.ImportFrom) and node.level:
                names.append("tests." + (node.module or ""))
            borrowed += [
                f"{path.relative_to(TESTS)}: {n}"
                for n in names
                if n.startswith("tests") and n.split(".")[-1] not in SHARED
            ]
    assert not borrowed
