"""What a mutant changes, as a key that outlives edits elsewhere in its function: the tokens it
replaced and the tokens it put in their place, after the tokens both lines share at either end.

``np.argsort(score, kind="stable")`` mutated to ``np.argsort(score, kind=None)`` is the change
``"stable" -> None``; to ``np.argsort(score, )``, ``kind = "stable" -> (nothing)``. An explanation in
equivalent_mutants.txt names a function and such a change (the operator mutmut applied, with its
operands), so rewording a line, moving it or changing another argument on it leaves it standing.
"""

from __future__ import annotations

import re

NOTHING = "(nothing)"
ANY = "..."
STRING = re.compile(r"""[rRbBuUfF]{0,2}(["\']).*\1""", re.S)
# Comments, strings (with their prefixes), numbers, names, then operators longest first; spaces only separate.
TOKEN = re.compile(
    r"#[^\n]*"  # a comment, left out: its words are not code (and an apostrophe in one is no string)
    r"""|[rRbBuUfF]{0,2}(?:\"\"\"[\s\S]*?\"\"\"|'''[\s\S]*?'''|"(?:\\.|[^"\\])*"|'(?:\\.|[^'\\])*')"""
    r"|\d[\w.]*(?:[eE][+-]?\d+)?"
    r"|\w+"
    r"|\*\*=|//=|>>=|<<=|->|:=|\*\*|//|<<|>>|<=|>=|==|!=|[-+*/%&|^@]=|[^\s\w]"
)


def tokens(code: str) -> list[str]:
    return [token for token in TOKEN.findall(code) if not token.startswith("#")]


def changed(old: str, new: str) -> tuple[list[str], list[str]]:
    """The tokens of ``old`` that ``new`` replaces, and those it puts in their place."""
    a, b = tokens(old), tokens(new)
    head = 0
    while head < min(len(a), len(b)) and a[head] == b[head]:
        head += 1
    tail = 0
    while tail < min(len(a), len(b)) - head and a[len(a) - 1 - tail] == b[len(b) - 1 - tail]:
        tail += 1
    return a[head : len(a) - tail], b[head : len(b) - tail]


def change(old: str, new: str) -> str:
    """The key of the change from code ``old`` to code ``new`` (one line or several). Where the new
    code holds the old whole (a condition wrapped as ``(...) or True``), the old is written ``...``
    in both; a string mutmut marked (``"XX...XX"``) or put in capitals is named for that, not for
    its text."""
    removed, added = changed(old, new)
    n = len(removed)
    within = next((k for k in range(len(added) - n + 1) if n and added[k : k + n] == removed), None)
    if within is not None:
        removed, added = [ANY], [*added[:within], ANY, *added[within + n :]]
    elif len(removed) == len(added) == 1 and STRING.fullmatch(removed[0]) and STRING.fullmatch(added[0]):
        quote = len(removed[0]) - len(removed[0].lstrip("rRbBuUfF")) + 1
        head, body, foot = removed[0][:quote], removed[0][quote:-1], removed[0][-1]
        if added[0] == f"{head}XX{body}XX{foot}":
            removed, added = ['"..."'], ['"XX...XX"']
        elif added[0] == removed[0].upper() or added[0] == removed[0].lower():
            case = "upper" if added[0] == removed[0].upper() else "lower"
            removed, added = ['"..."'], [f'"..." in {case} case']
    return f"{' '.join(removed) or NOTHING} -> {' '.join(added) or NOTHING}"


def change_in(diff: str) -> str:
    """The key of a unified diff's change (its removed lines against its added lines)."""
    lines = diff.splitlines()
    removed = [line[1:] for line in lines if line.startswith("-") and not line.startswith("---")]
    added = [line[1:] for line in lines if line.startswith("+") and not line.startswith("+++")]
    return change("\n".join(removed), "\n".join(added))
