"""YAML read with libyaml's parser when PyYAML has it (several times faster than the pure-Python one)."""

from __future__ import annotations

from typing import Any

import yaml

SafeLoader: Any = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


def safe_load(text: str) -> Any:
    """Like :func:`yaml.safe_load`; raises :class:`yaml.YAMLError` on bad YAML."""
    return yaml.load(text, Loader=SafeLoader)  # noqa: S506 - a safe loader
