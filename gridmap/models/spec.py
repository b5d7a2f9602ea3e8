"""A theory's registry entry: what it is, its fusions, its options and how to build it."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, fields
from typing import Any

from ..errors import ParameterError
from .base import Fusion, Options, Theory


@dataclass(frozen=True)
class TheorySpec:
    """``fusions`` lists the fusion names the theory accepts, its default first.

    ``options(fuse)`` is the options type under a fusion and ``defaults(fuse)``
    its default values; ``fusion(fuse, options)`` the fusion object;
    ``build(options, fusion)`` the theory instance the engine runs.
    """

    name: str
    summary: str
    source: str
    equation: str
    fusions: tuple[str, ...]
    options: Callable[[str], type[Options]]
    defaults: Callable[[str], Mapping[str, Any]]
    fusion: Callable[[str, Options], Fusion]
    build: Callable[[Options, Fusion], Theory]
    max_range: str = "skip"  # the max-range policy the theory runs with unless told otherwise

    def make(self, fuse: str | None = None, values: Mapping[str, Any] | None = None) -> Theory:
        """The theory under ``fuse`` (default: the first) with ``values`` over the defaults."""
        fuse = fuse or self.fusions[0]
        if fuse not in self.fusions:
            raise ParameterError(f"--model {self.name} cannot use --fuse {fuse}; it takes {', '.join(self.fusions)}")
        kind = self.options(fuse)
        known = [f.name for f in fields(kind)]
        merged = dict(self.defaults(fuse))
        for key, value in (values or {}).items():
            if key not in known:
                raise ParameterError(
                    f"--model {self.name}/{fuse} has no parameter {key!r}; its parameters are {', '.join(known)}"
                )
            if value is not None:
                merged[key] = value
        try:
            options = kind(**merged)
        except ParameterError as exc:
            raise ParameterError(f"{self.name}/{fuse}: {exc}") from None
        return self.build(options, self.fusion(fuse, options))
