"""Decoding many messages of one type at once, from the file's own schema.

A :class:`BatchDecoder` walks the type's fields for every message of a batch
together: one cursor per message, advanced by numpy operations (aligned, as
ROS 2's CDR does, or packed, as ROS 1 does), and the values of the fields
asked for are gathered straight out of the payload bytes. Strings and
sequences of variable length are walked element by element across all the
messages that have that element, so no layout needs to be fixed in advance.
Every read is checked against the message's own end: a message that would
read past it, or that declares an impossible count, is marked bad and left
out, never a crash.

Paths name fields: ``header.stamp.sec``, ``ranges`` (a sequence, read whole),
``transforms[].child_frame_id`` (a field of every element of a sequence).
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from .gather import gather_bytes
from .schema import PRIMITIVES, Field, MsgType
from .values import Sequence, Strings

DTYPES = {
    "bool": "u1",
    "byte": "u1",
    "char": "u1",
    "octet": "u1",
    "int8": "i1",
    "uint8": "u1",
    "int16": "i2",
    "uint16": "u2",
    "int32": "i4",
    "uint32": "u4",
    "int64": "i8",
    "uint64": "u8",
    "float32": "f4",
    "float64": "f8",
}
MAX_STRING = 1 << 16  # bytes: longer "strings" are damage, not names
FIXED_LAYOUT_MIN = 8  # messages: below this the general walk is as quick as checking a layout
MAX_TRACES = 8  # layouts a decoder remembers


class _Walk:
    """One batch being decoded: the bytes, each message's start, end and cursor, and the results."""

    def __init__(self, data: np.ndarray, start: np.ndarray, end: np.ndarray, cdr: bool, little: np.ndarray) -> None:
        self.data, self.start, self.end, self.cdr, self.little = data, start, end, cdr, little
        self.bad = np.zeros(len(start), dtype=bool)
        # Walking one message, the walk can note its layout (see BatchDecoder._fixed): every
        # length read and every wanted value, at offsets from the message's start.
        self.trace: list[tuple] | None = None

    def note(self, entry: tuple) -> None:
        if self.trace is not None:
            self.trace.append(entry)

    def align(self, idx: np.ndarray, pos: np.ndarray, size: int) -> np.ndarray:
        if not self.cdr or size == 1:
            return pos
        size = min(size, 8)
        base = self.start[idx] + 4  # CDR aligns from the end of the 4-byte encapsulation header
        return base + ((pos - base + size - 1) // size) * size

    def take(self, idx: np.ndarray, pos: np.ndarray, nbytes: np.ndarray | int) -> None:
        over = pos + nbytes > self.end[idx]
        if over.any():
            self.bad[idx[over]] = True

    def gather(self, idx: np.ndarray, pos: np.ndarray, typ: str, count: int = 1) -> np.ndarray:
        """Values of primitive ``typ`` at ``pos`` (``count`` in a row), in each message's byte order."""
        return self.values(self.raw(idx, pos, PRIMITIVES[typ] * count), idx, typ, count)

    def raw(self, idx: np.ndarray, pos: np.ndarray, nbytes: int) -> np.ndarray:
        """The ``nbytes`` at ``pos`` of each message, as rows; zeros for messages too short."""
        self.take(idx, pos, nbytes)
        safe = np.where(self.bad[idx], 0, pos)
        return rows(self.data, safe, np.full(len(idx), nbytes, dtype=np.int64), nbytes)

    def values(self, raw: np.ndarray, idx: np.ndarray, typ: str, count: int = 1) -> np.ndarray:
        """Rows of raw bytes as ``count`` values of ``typ`` per message."""
        size = PRIMITIVES[typ]
        little = self.little[idx]
        if size > 1 and not little.all():
            raw = raw.reshape(len(idx), count, size).copy()
            raw[~little] = raw[~little, :, ::-1]
            raw = raw.reshape(len(idx), count * size)
        values = np.ascontiguousarray(raw).view("<" + DTYPES[typ])
        return values.reshape(len(idx), count) if count > 1 else values.reshape(len(idx))


class BatchDecoder:
    """Decodes the ``paths`` of messages of type ``root`` (a schema from :func:`parse_schema`).

    Runs of fields of fixed size (numbers, fixed arrays, messages made only of
    those) are laid out once per alignment phase, so a pose with its 36-entry
    covariances costs a few numpy operations per batch, not one per field.
    """

    def __init__(self, types: dict[str, MsgType], root: str, paths: list[str], *, cdr: bool) -> None:
        self.types, self.root, self.cdr = types, root, cdr
        self.paths = set(paths)
        self.fixed_layouts = True  # the fast path of _fixed; tests turn it off to compare
        self._traces: list[tuple] = []  # layouts seen, newest first
        self.prefixes = {p[:i] for p in paths for i in range(1, len(p) + 1)}
        self._static: dict[str, bool] = {}
        self._layouts: dict[tuple[str, str, int, int], tuple[list[tuple[str, str, int, int]], int]] = {}
        missing = [p for p in paths if not self._exists(root, p)]
        if missing:
            raise InputError(f"{root} has no field {missing[0]}")

    def _exists(self, typename: str, path: str) -> bool:
        head, _, rest = path.partition(".")
        name = head.removesuffix("[]")
        for field in self.types[typename].fields:
            if field.name == name:
                if not rest:
                    return True
                return not (field.is_primitive or field.is_string) and self._exists(field.type, rest)
        return False

    def decode(
        self, data: bytes | np.ndarray, start: np.ndarray, end: np.ndarray
    ) -> tuple[dict[str, object], np.ndarray]:
        """Decode messages ``data[start[i]:end[i]]``; returns the values by path and a mask of good messages."""
        buf = np.frombuffer(data, dtype=np.uint8) if not isinstance(data, np.ndarray) else data
        start = np.asarray(start, dtype=np.int64)
        end = np.asarray(end, dtype=np.int64)
        n = len(start)
        if self.cdr:
            ok = end - start >= 4
            head = buf[np.minimum(start + 1, len(buf) - 1)] if n else np.zeros(0, np.uint8)
            little = head == 1
            pos = start + 4
        else:
            ok = np.ones(n, dtype=bool)
            little = np.ones(n, dtype=bool)
            pos = start.copy()
        if n >= FIXED_LAYOUT_MIN and self.fixed_layouts:
            fixed = self._fixed(buf, start, end, little, pos)
            if fixed is not None:
                return fixed, np.ones(n, dtype=bool)
        walk = _Walk(buf, start, end, self.cdr, little)
        walk.bad |= ~ok
        out: dict[str, object] = {}
        self._fields(walk, self.root, "", np.arange(n), pos, out, None)
        good = ~walk.bad
        return out, good

    def _fixed(
        self, buf: np.ndarray, start: np.ndarray, end: np.ndarray, little: np.ndarray, pos: np.ndarray
    ) -> dict[str, object] | None:
        """The batch decoded with the first message's layout, when every message has it: the same
        size, byte order and string and sequence lengths (a sensor's messages nearly always do).
        None when any differs; the general walk then decodes the batch."""
        size = int(end[0] - start[0])
        if not ((end - start == size).all() and (little == little[0]).all()):
            return None
        trace = next((t for t in self._traces if self._fits(t, buf, start, size, bool(little[0]))), None)
        if trace is None:
            probe = _Walk(buf, start[:1], end[:1], self.cdr, little[:1])
            probe.trace = []
            self._fields(probe, self.root, "", np.arange(1), pos[:1], {}, None)
            if probe.bad[0] or any(e[0] == "elements" for e in probe.trace):
                return None
            trace = (size, bool(little[0]), probe.trace)
            if not self._fits(trace, buf, start, size, bool(little[0])):
                return None
            self._traces = [trace, *self._traces[: MAX_TRACES - 1]]
        return self._laid_out(trace, buf, start)

    def _laid_out(self, trace: tuple, buf: np.ndarray, start: np.ndarray) -> dict[str, object]:
        """The values ``trace`` places, cut out of one copy of the bytes they span in every message."""
        _, little, entries = trace
        order = "<" if little or not self.cdr else ">"
        spans = [_span(e) for e in entries if e[0] != "length"]
        lo = min((a for a, _ in spans), default=0)
        hi = max((b for _, b in spans), default=0)
        n = len(start)
        raw = rows(buf, start + lo, np.full(n, hi - lo, dtype=np.int64), hi - lo)
        out: dict[str, object] = {}
        for entry in entries:
            kind = entry[0]
            if kind == "value":
                _, path, typ, offset, count = entry
                size = PRIMITIVES[typ]
                part = np.ascontiguousarray(raw[:, offset - lo : offset - lo + size * count])
                values = part.view(order + DTYPES[typ]).astype(DTYPES[typ], copy=False)
                out[path] = values.reshape(n, count) if count > 1 else values.reshape(n)
            elif kind == "string":
                _, path, offset, length = entry
                width = max(length - 1, 0) if self.cdr else length  # CDR counts the closing NUL
                if width == 0:
                    out[path] = Strings([""], np.zeros(n, dtype=np.int64))
                    continue
                text = np.ascontiguousarray(raw[:, offset - lo : offset - lo + width]).view(f"S{width}").reshape(-1)
                keys, codes = np.unique(text, return_inverse=True)
                out[path] = Strings(
                    [bytes(k).decode("utf-8", "replace") for k in keys], codes.reshape(-1).astype(np.int64)
                )
            elif kind == "sequence":
                _, path, typ, offset, count = entry
                size = PRIMITIVES[typ]
                part = np.ascontiguousarray(raw[:, offset - lo : offset - lo + size * count])
                values = part.view(order + DTYPES[typ]).astype(DTYPES[typ], copy=False).reshape(-1)
                counts = np.full(n, count, dtype=np.int64)
                out[path] = Sequence(values, np.arange(n, dtype=np.int64) * count, counts)
        return out

    def _fits(self, trace: tuple, buf: np.ndarray, start: np.ndarray, size: int, little: bool) -> bool:
        """Every message has the size, byte order and lengths ``trace`` was laid out with."""
        if trace[0] != size or trace[1] != little:
            return False
        order = "<" if little or not self.cdr else ">"
        four = np.full(len(start), 4, dtype=np.int64)
        for entry in trace[2]:
            if entry[0] == "length":
                lengths = rows(buf, start + entry[1], four, 4).view(order + "u4").reshape(-1)
                if (lengths != entry[2]).any():
                    return False
        return True

    # ---- the walk -----------------------------------------------------------------

    def _is_static(self, field: Field) -> bool:
        """A field of the same size in every message (no strings, no sequences)."""
        if field.is_string or (field.array is not None and field.array < 0):
            return False
        if field.is_primitive:
            return True
        if field.type not in self._static:
            self._static[field.type] = all(self._is_static(f) for f in self.types[field.type].fields)
        return self._static[field.type]

    def _layout(
        self, fields: tuple[Field, ...], prefix: str, phase: int
    ) -> tuple[list[tuple[str, str, int, int]], int]:
        """Wanted leaves (path, type, offset, count) of a run of static fields starting ``phase``
        bytes past an 8-byte boundary (CDR alignment), and the run's size."""
        leaves: list[tuple[str, str, int, int]] = []

        def place(fs: tuple[Field, ...], pre: str, at: int) -> int:
            for f in fs:
                path = pre + f.name
                if f.is_primitive:
                    size = PRIMITIVES[f.type]
                    if self.cdr and size > 1:
                        at = at + (-(at + phase)) % min(size, 8)
                    count = f.array if f.array is not None else 1
                    if path in self.paths:
                        leaves.append((path, f.type, at, count))
                    at += size * count
                else:
                    for _ in range(f.array if f.array is not None else 1):
                        at = place(self.types[f.type].fields, path + ("[]" if f.array is not None else "") + ".", at)
            return at

        size = place(fields, prefix, 0)
        return leaves, size

    def _fields(
        self,
        walk: _Walk,
        typename: str,
        prefix: str,
        idx: np.ndarray,
        pos: np.ndarray,
        out: dict[str, object],
        owner: np.ndarray | None,
    ) -> np.ndarray:
        fields = self.types[typename].fields
        k = 0
        while k < len(fields):
            run = k
            while run < len(fields) and self._is_static(fields[run]):
                run += 1
            if run - k >= 2 or (run > k and not fields[k].is_primitive):
                pos = self._static_run(walk, typename, fields, k, run, prefix, idx, pos, out, owner)
                k = run
                continue
            field = fields[k]
            pos = self._field(walk, field, prefix + field.name, idx, pos, out, owner)
            k += 1
        return pos

    def _static_run(
        self,
        walk: _Walk,
        typename: str,
        fields: tuple[Field, ...],
        k0: int,
        k1: int,
        prefix: str,
        idx: np.ndarray,
        pos: np.ndarray,
        out: dict[str, object],
        owner: np.ndarray | None,
    ) -> np.ndarray:
        if not len(idx):
            return pos
        phases = ((pos - walk.start[idx] - 4) % 8) if self.cdr else np.zeros(len(idx), dtype=np.int64)
        new_pos = pos.copy()
        results: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {}
        single = bool((phases == phases[0]).all())
        for phase in [int(phases[0])] if single else sorted(set(phases.tolist())):
            sel = np.arange(len(idx)) if single else np.flatnonzero(phases == phase)
            key = (typename, prefix, k0, phase)
            if key not in self._layouts:
                self._layouts[key] = self._layout(fields[k0:k1], prefix, phase)
            leaves, size = self._layouts[key]
            sub_idx, sub_pos = idx[sel], pos[sel]
            walk.take(sub_idx, sub_pos, size)
            if leaves:  # one copy of the bytes the wanted leaves span; each leaf is a slice of it
                lo = min(offset for _, _, offset, _ in leaves)
                hi = max(offset + PRIMITIVES[typ] * count for _, typ, offset, count in leaves)
                raw = walk.raw(sub_idx, sub_pos + lo, hi - lo)
                for path, typ, offset, count in leaves:
                    part = raw[:, offset - lo : offset - lo + PRIMITIVES[typ] * count]
                    results.setdefault(path, []).append((sel, walk.values(part, sub_idx, typ, count)))
                    walk.note(("value", path, typ, int(sub_pos[0] - walk.start[sub_idx[0]]) + offset, count))
            new_pos[sel] = sub_pos + size
        for path, parts in results.items():
            if len(parts) == 1:
                values = parts[0][1]
            else:
                first = parts[0][1]
                values = np.empty((len(idx),) + first.shape[1:], dtype=first.dtype)
                for sel, v in parts:
                    values[sel] = v
            self._store(out, path, values, owner)
        return new_pos

    def _store(self, out: dict[str, object], path: str, values: object, owner: np.ndarray | None) -> None:
        if owner is None:
            out[path] = values
            return
        held = out.setdefault(path, [])
        assert isinstance(held, list)
        held.append((owner, len(held), values))

    def _field(
        self,
        walk: _Walk,
        field: Field,
        path: str,
        idx: np.ndarray,
        pos: np.ndarray,
        out: dict[str, object],
        owner: np.ndarray | None,
    ) -> np.ndarray:
        wanted = path in self.paths
        if field.array is None:
            return self._one(walk, field, path, idx, pos, out, owner)
        if field.array >= 0:
            count = np.full(len(idx), field.array, dtype=np.int64)
        else:
            pos = walk.align(idx, pos, 4)
            count = walk.gather(idx, pos, "uint32").astype(np.int64)
            walk.note(("length", int(pos[0] - walk.start[idx[0]]) if len(idx) else 0, int(count[0]) if len(idx) else 0))
            pos = pos + 4
            room = np.maximum(walk.end[idx] - pos, 0)
            impossible = count > room  # every element takes at least a byte
            if impossible.any():
                walk.bad[idx[impossible]] = True
                count = np.where(impossible, 0, count)
        if field.is_primitive:
            size = PRIMITIVES[field.type]
            nonempty = count > 0
            pos = np.where(nonempty, walk.align(idx, pos, size), pos)
            walk.take(idx, pos, count * size)
            count = np.where(walk.bad[idx], 0, count)
            if wanted:
                values = self._flat(walk, idx, pos, count, field.type)
                starts = np.concatenate([[0], np.cumsum(count)[:-1]]).astype(np.int64)
                self._store(out, path, Sequence(values, starts, count), owner)
                if len(idx):
                    walk.note(("sequence", path, field.type, int(pos[0] - walk.start[idx[0]]), int(count[0])))
            return pos + count * size
        # strings and messages: element by element, across every message that has element k
        element_path = path + "[]"
        top = int(count.max()) if len(count) else 0
        if top and element_path in self.prefixes:
            walk.note(("elements",))  # values per element: not a fixed layout
        for k in range(top):
            has = count > k
            sub_idx, sub_pos = idx[has], pos[has]
            sub_owner = (owner[has] if owner is not None else idx[has]) if element_path in self.prefixes else None
            element = Field(field.name, field.type)
            if field.is_string:
                sub_pos = self._one(walk, element, element_path, sub_idx, sub_pos, out, sub_owner)
            else:
                sub_pos = self._fields(walk, field.type, element_path + ".", sub_idx, sub_pos, out, sub_owner)
            pos = pos.copy()
            pos[has] = sub_pos
        return pos

    def _one(
        self,
        walk: _Walk,
        field: Field,
        path: str,
        idx: np.ndarray,
        pos: np.ndarray,
        out: dict[str, object],
        owner: np.ndarray | None,
    ) -> np.ndarray:
        if field.is_primitive:
            size = PRIMITIVES[field.type]
            pos = walk.align(idx, pos, size)
            if path in self.paths:
                self._store(out, path, walk.gather(idx, pos, field.type), owner)
                if len(idx):
                    walk.note(("value", path, field.type, int(pos[0] - walk.start[idx[0]]), 1))
            else:
                walk.take(idx, pos, size)
            return pos + size
        if field.is_string:
            pos = walk.align(idx, pos, 4)
            length = walk.gather(idx, pos, "uint32").astype(np.int64)
            if len(idx):
                walk.note(("length", int(pos[0] - walk.start[idx[0]]), int(length[0])))
            pos = pos + 4
            too_long = length > np.minimum(MAX_STRING, np.maximum(walk.end[idx] - pos, 0))
            if too_long.any():
                walk.bad[idx[too_long]] = True
                length = np.where(too_long, 0, length)
            if path in self.paths:
                self._store(out, path, self._strings(walk, pos, length), owner)
                if len(idx):
                    walk.note(("string", path, int(pos[0] - walk.start[idx[0]]), int(length[0])))
            return pos + length
        # A message field is walked even when nothing in it is wanted: later fields sit after it.
        return self._fields(walk, field.type, path + ".", idx, pos, out, owner)

    def _flat(self, walk: _Walk, idx: np.ndarray, pos: np.ndarray, count: np.ndarray, typ: str) -> np.ndarray:
        size = PRIMITIVES[typ]
        total = int(count.sum())
        if total == 0:
            return np.zeros(0, dtype=DTYPES[typ])
        raw = np.empty(total * size, dtype=np.uint8)
        gather_bytes(walk.data, pos, count * size, width=0, out=raw)
        little = walk.little[np.repeat(idx, count)]
        if size > 1 and not little.all():
            swapped = raw.reshape(total, size)
            swapped[~little] = swapped[~little, ::-1]
        return raw.view("<" + DTYPES[typ]).reshape(total)

    def _strings(self, walk: _Walk, pos: np.ndarray, length: np.ndarray) -> Strings:
        # CDR strings end in a NUL that is part of the length; ROS 1 strings do not.
        text_len = np.maximum(length - 1, 0) if walk.cdr else length
        width = int(text_len.max()) if len(text_len) else 0
        if width == 0:
            return Strings([""], np.zeros(len(pos), dtype=np.int64))
        raw = rows(walk.data, pos, text_len, width)
        keys, codes = np.unique(np.ascontiguousarray(raw).view(f"S{width}").reshape(-1), return_inverse=True)
        values = [bytes(key).decode("utf-8", "replace") for key in keys]
        return Strings(values, codes.reshape(-1).astype(np.int64))


def _span(entry: tuple) -> tuple[int, int]:
    """The bytes (from the message's start) a traced value occupies."""
    kind = entry[0]
    if kind == "string":
        return entry[2], entry[2] + entry[3]
    _, _, typ, offset, count = entry
    return offset, offset + PRIMITIVES[typ] * count


def rows(data: np.ndarray, pos: np.ndarray, lengths: np.ndarray, width: int) -> np.ndarray:
    """``data[pos[i] : pos[i] + lengths[i]]`` as rows of ``width`` bytes, zero-padded."""
    out = np.empty((len(pos), width), dtype=np.uint8)
    gather_bytes(data, pos, lengths, width=width, out=out)
    return out
