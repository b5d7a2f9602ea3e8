"""The registry of theories: the one source of the CLI's choices, defaults, manifests and tests.

A theory is one module of this package plus one entry here.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from ..errors import ParameterError
from . import ds, forward, logodds, ray, report, rsl
from .base import Theory
from .spec import TheorySpec

THEORIES: dict[str, TheorySpec] = {
    spec.name: spec for spec in (*report.SPECS, ds.SPEC, rsl.SPEC, logodds.SPEC, ray.SPEC, forward.SPEC)
}

MODELS: tuple[str, ...] = tuple(THEORIES)
FUSIONS: tuple[str, ...] = tuple(dict.fromkeys(f for spec in THEORIES.values() for f in spec.fusions))


def default_fusion(model: str) -> str:
    return spec_of(model).fusions[0]


def spec_of(model: str) -> TheorySpec:
    if model not in THEORIES:
        raise ParameterError(f"unknown model {model!r}; choose one of {', '.join(MODELS)}")
    return THEORIES[model]


def build_model(
    model: str,
    fuse: str | None = None,
    *,
    eps: float | None = None,
    delta: float | None = None,
    values: Mapping[str, Any] | None = None,
) -> Theory:
    """A theory by name under a fusion, with its defaults for whatever is not given.

    ``eps`` and ``delta`` are the report's two parameters (``--eps``, ``--delta``);
    ``values`` any parameter by name (``--set NAME=VALUE``).
    """
    spec = spec_of(model)
    if fuse is not None and fuse not in FUSIONS:
        raise ParameterError(f"unknown fusion {fuse!r}; choose one of {', '.join(FUSIONS)}")
    merged = dict(values or {})
    for name, value in (("eps", eps), ("delta", delta)):
        if value is not None:
            if name in merged and merged[name] != value:
                raise ParameterError(f"--{name} and --set {name}= disagree")
            merged[name] = value
    return spec.make(fuse, merged)
