"""Message definitions (``ros2msg`` and ``ros1msg`` text) parsed into field lists.

A recording carries the definition of every type it uses (an MCAP schema,
a ROS 1 bag's connection header); decoders are built from that text, per
file, so that a file whose ``std_msgs/Header`` differs from another's never
clashes with it (there is no process-wide type store).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from ..errors import InputError

PRIMITIVES = {
    "bool": 1,
    "byte": 1,
    "char": 1,
    "octet": 1,
    "int8": 1,
    "uint8": 1,
    "int16": 2,
    "uint16": 2,
    "int32": 4,
    "uint32": 4,
    "int64": 8,
    "uint64": 8,
    "float32": 4,
    "float64": 8,
}
STRINGS = ("string", "wstring")
ROS1_TIME = {"time": ("uint32", "uint32"), "duration": ("int32", "int32")}
SEPARATOR = re.compile(r"^={3,}\s*$", re.MULTILINE)
_TYPE = re.compile(r"^([A-Za-z][\w/]*?)(?:<=\d+)?(\[(?:<=)?(\d*)\])?$")
MAX_DEPTH = 16


def normalise(name: str) -> str:
    """``pkg/Type`` or ``pkg/msg/Type`` -> ``pkg/msg/Type``."""
    parts = name.strip().lstrip("/").split("/")
    if len(parts) == 2:
        return f"{parts[0]}/msg/{parts[1]}"
    return "/".join(parts)


@dataclass(frozen=True)
class Field:
    name: str
    type: str  # a primitive, string, or a normalised message name
    array: int | None = None  # None: one value; -1: a sequence; N: a fixed array of N

    @property
    def is_primitive(self) -> bool:
        return self.type in PRIMITIVES

    @property
    def is_string(self) -> bool:
        return self.type in STRINGS


@dataclass(frozen=True)
class MsgType:
    name: str
    fields: tuple[Field, ...]


def _resolve(token: str, package: str, ros1: bool) -> str:
    if token in PRIMITIVES or token in STRINGS:
        return token
    if ros1 and token in ROS1_TIME:
        return f"ros1/{token}"
    if token == "Header":
        return "std_msgs/msg/Header"
    if "/" not in token:
        return f"{package}/msg/{token}"
    return normalise(token)


def _parse_body(name: str, body: str, ros1: bool) -> MsgType:
    package = name.split("/")[0]
    fields = []
    for raw in body.splitlines():
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        parts = line.split(None, 1)
        if len(parts) < 2:
            raise InputError(f"schema of {name}: cannot read line {raw.strip()[:60]!r}")
        type_token, rest = parts
        rest = rest.strip()
        if "=" in rest.split(None, 1)[0] or re.match(r"^[A-Za-z_]\w*\s*=", rest):
            continue  # a constant
        field_name = rest.split(None, 1)[0]
        match = _TYPE.match(type_token)
        if match is None or not re.match(r"^[A-Za-z_]\w*$", field_name):
            raise InputError(f"schema of {name}: cannot read field {line[:60]!r}")
        base, bracket, size = match.group(1), match.group(2), match.group(3)
        array = None
        if bracket is not None:
            array = -1 if (not size or "<=" in bracket) else int(size)
            if array > 1_000_000:
                raise InputError(f"schema of {name}: fixed array of {array} elements in {field_name}")
        fields.append(Field(field_name, _resolve(base, package, ros1), array))
    return MsgType(name, tuple(fields))


def parse_schema(name: str, text: str, *, ros1: bool = False) -> dict[str, MsgType]:
    """Every type a concatenated definition holds (the root first), by normalised name."""
    if len(text) > 4_000_000:
        raise InputError(f"schema of {name[:80]} is over 4 MB")
    root = normalise(name)
    if not re.match(r"^[A-Za-z][\w]*/msg/[A-Za-z]\w*$", root):
        raise InputError(f"schema name {name[:80]!r} is not a message type name (pkg/msg/Type)")
    sections = SEPARATOR.split(text)
    types = {root: _parse_body(root, sections[0], ros1)}
    for section in sections[1:]:
        section = section.strip("\n")
        header, _, body = section.partition("\n")
        if not header.startswith("MSG:"):
            continue
        sub = normalise(header.removeprefix("MSG:").strip())
        types.setdefault(sub, _parse_body(sub, body, ros1))
    for kind, (a, b) in ROS1_TIME.items():
        types[f"ros1/{kind}"] = MsgType(f"ros1/{kind}", (Field("sec", a), Field("nanosec", b)))
    _check(types, root, 0, set())
    return types


def _check(types: dict[str, MsgType], name: str, depth: int, stack: set[str]) -> None:
    if depth > MAX_DEPTH or name in stack:
        raise InputError(f"schema of {name}: types nest too deeply or refer to themselves")
    if name not in types:
        raise InputError(f"schema lacks the definition of {name}")
    for field in types[name].fields:
        if not (field.is_primitive or field.is_string):
            _check(types, field.type, depth + 1, stack | {name})
