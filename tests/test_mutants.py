"""The mutation audit's explanations: keyed by function and change, and every one about code that
is still there (scripts/mutant_changes.py, scripts/equivalent_mutants.txt)."""

import ast
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))
from mutant_changes import change, change_in, tokens  # noqa: E402

EXPLAINED = ROOT / "scripts" / "equivalent_mutants.txt"


@pytest.mark.parametrize(
    ("old", "new", "key"),
    [
        ('order = np.argsort(score, kind="stable")', "order = np.argsort(score, kind=None)", '"stable" -> None'),
        ('order = np.argsort(score, kind="stable")', "order = np.argsort(score, )", 'kind = "stable" -> (nothing)'),
        ("if a < b and c:", "if a <= b and c:", "< -> <="),
        ("x = y ** 2", "x = y * 2", "** -> *"),
        ("return p if p > 0 else q", "return p if (p > 0) or True else q", "... -> ( ... ) or True"),
        ('raise ValueError("no cells")', 'raise ValueError("XXno cellsXX")', '"..." -> "XX...XX"'),
        ('raise ValueError("no cells")', 'raise ValueError("NO CELLS")', '"..." -> "..." in upper case'),
    ],
)
def test_a_change_is_the_tokens_it_replaced_and_put_in_their_place(old, new, key):
    assert change(old, new) == key
    assert change("    " + old + "  # a comment moves nothing", new + "  # a comment moves nothing") == key


def test_a_diff_is_keyed_by_its_removed_and_added_lines():
    diff = "--- a/m.py\n+++ b/m.py\n@@ -1,3 +1,3 @@\n def f(a, b):\n-    return a + b\n+    return a - b\n"
    assert change_in(diff) == "+ -> -"


def _function(qualified: str) -> str | None:
    parts = qualified.split(".")
    for k in range(len(parts) - 1, 0, -1):
        path = ROOT.joinpath(*parts[:k]).with_suffix(".py")
        if path.exists():
            text, scope = path.read_text(), ast.parse(path.read_text())
            for name in parts[k:-1]:
                scope = next(
                    (n for n in ast.iter_child_nodes(scope) if isinstance(n, ast.ClassDef) and n.name == name), None
                )
                if scope is None:
                    return None
            node = next(
                (n for n in ast.iter_child_nodes(scope) if isinstance(n, ast.FunctionDef) and n.name == parts[-1]), None
            )
            return ast.get_source_segment(text, node) if node is not None else None
    return None


def test_every_explanation_is_about_code_its_function_still_holds():
    stale = []
    for line in EXPLAINED.read_text().splitlines():
        if not line.strip() or line.startswith("#"):
            continue
        function, rest = line.split(" | ", 1)
        key, why = rest.rsplit(" | ", 1)
        source = _function(function)
        removed = key.split(" -> ")[0]
        wanted = [t for t in tokens(removed) if t != "."] if removed not in ("(nothing)", "...", '"..."') else []
        held = set(tokens(source)) if source is not None else set()
        if source is None or not why.strip() or any(t not in held for t in wanted):
            stale.append(line[:120])
    assert not stale
