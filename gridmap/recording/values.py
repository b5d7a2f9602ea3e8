"""What the decoders hand out for a field of many messages: strings by code, sequences, elements of
sequences of messages."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class Strings:
    """A string field of many messages: the distinct values and each message's code into them."""

    values: list[str]
    codes: np.ndarray  # (n,) int64

    def __getitem__(self, i: int) -> str:
        return self.values[int(self.codes[i])]


@dataclass
class Sequence:
    """A sequence of primitives per message: ``values`` concatenated, message ``i`` has
    ``values[starts[i] : starts[i] + counts[i]]``."""

    values: np.ndarray
    starts: np.ndarray
    counts: np.ndarray

    def of(self, i: int) -> np.ndarray:
        return self.values[self.starts[i] : self.starts[i] + self.counts[i]]


@dataclass
class Elements:
    """A field of every element of a sequence of messages, in message order then element order."""

    owner: np.ndarray  # (m,) int64 message index
    values: np.ndarray | Strings


def elements(value: object) -> Elements:
    """The per-element results of a path inside a sequence, joined and put in message, then element, order."""
    parts = value if isinstance(value, list) else []
    if not parts:
        return Elements(np.zeros(0, dtype=np.int64), np.zeros(0))
    owner = np.concatenate([o for o, _, _ in parts])
    element = np.concatenate([np.full(len(o), k) for o, k, _ in parts])
    order = np.lexsort((element, owner))
    first = parts[0][2]
    if isinstance(first, Strings):
        index: dict[str, int] = {}
        codes = []
        for _, _, strings in parts:
            assert isinstance(strings, Strings)
            lookup = np.array([index.setdefault(v, len(index)) for v in strings.values], dtype=np.int64)
            codes.append(lookup[strings.codes])
        return Elements(owner[order], Strings(list(index), np.concatenate(codes)[order]))
    return Elements(owner[order], np.concatenate([v for _, _, v in parts])[order])
