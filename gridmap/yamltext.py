"""YAML read with libyaml's parser when PyYAML has it (several times faster than the pure-Python one)."""

from __future__ import annotations

from typing import Any

import yaml

SafeLoader: Any = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


class AliasError(yaml.YAMLError):
    """A document that repeats a list or mapping by alias (``&a`` ... ``*a``)."""


def safe_load(text: str) -> Any:
    """Like :func:`yaml.safe_load`; raises :class:`yaml.YAMLError` on bad YAML, and
    :class:`AliasError` when a list or mapping is used twice by alias: gridmap's files never need
    that, and a few lines of nested aliases stand for billions of items to anything that walks them."""
    doc = yaml.load(text, Loader=SafeLoader)  # noqa: S506 - a safe loader
    seen: set[int] = set()
    stack = [doc]
    while stack:
        node = stack.pop()
        if not isinstance(node, (list, dict)):
            continue
        if id(node) in seen:
            raise AliasError("repeats a list or mapping by YAML alias (& and *), which gridmap's files do not take")
        seen.add(id(node))
        stack.extend(node.values() if isinstance(node, dict) else node)
    return doc
