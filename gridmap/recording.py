"""Reading recordings: MCAP files, streamed record by record so that a cut file still reads."""

from __future__ import annotations

import struct
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

from mcap.exceptions import McapError
from mcap.records import Attachment, Channel, Message, Metadata, Schema
from mcap.stream_reader import StreamReader

from . import rosmsg
from .constants import METADATA_NAME, WORLD_ATTACHMENT
from .errors import InputError

MCAP_MAGIC = b"\x89MCAP0\r\n"


Decoder = Callable[[bytes, str], Any]


def _cdr(data: bytes, typename: str) -> Any:
    return rosmsg.typestore().deserialize_cdr(data, typename)


def _unsupported(encoding: str) -> Decoder:
    def decode(data: bytes, typename: str) -> Any:
        raise ValueError(f"messages encoded as {encoding!r}; gridmap reads ROS 2 (cdr) MCAP and ROS 1 .bag files")

    return decode


@dataclass
class Topic:
    """Every message of one topic, still serialised: ``(log_time_ns, bytes)`` in file order."""

    name: str
    typename: str
    raw: list[tuple[int, bytes]] = field(default_factory=list)
    decoder: Decoder = _cdr

    def __len__(self) -> int:
        return len(self.raw)

    def decode(self) -> Iterator[Any]:
        for _, data in self.raw:
            try:
                message = self.decoder(data, self.typename)
            except Exception as exc:  # a foreign file's odd type or bytes: say which topic, not a traceback
                raise InputError(f"cannot decode {self.name} ({self.typename}): {type(exc).__name__}: {exc}") from None
            yield message


@dataclass
class Recording:
    """What a recording holds: topics, metadata records and attachments.

    ``warnings`` says what could not be read (a file cut off by a crash).
    """

    path: Path
    topics: dict[str, Topic]
    metadata: dict[str, dict[str, str]]
    attachments: dict[str, bytes]
    warnings: list[str]
    complete: bool

    def by_type(self, typename: str) -> list[Topic]:
        return [t for t in self.topics.values() if t.typename == typename and len(t)]

    @cached_property
    def info(self) -> dict[str, str]:
        """The ``gridmap`` metadata record (robot parameters, seed), empty for foreign files."""
        return self.metadata.get(METADATA_NAME, {})

    @property
    def world_text(self) -> str | None:
        data = self.attachments.get(WORLD_ATTACHMENT)
        return data.decode("utf-8") if data is not None else None


def _register_schema(schema: Schema) -> None:
    """Teach the typestore a message type it does not ship, from the file's own schema."""
    store = rosmsg.typestore()
    if schema.name in store.fielddefs or schema.encoding != "ros2msg":
        return
    from rosbags.typesys import get_types_from_msg

    types: dict[str, Any] = {}
    parts = schema.data.decode().split("\n" + "=" * 80 + "\n")
    types.update(get_types_from_msg(parts[0], schema.name))
    for part in parts[1:]:
        header, _, body = part.partition("\n")
        name = header.removeprefix("MSG: ").strip()
        if "/msg/" not in name:
            name = name.replace("/", "/msg/", 1)
        types.update(get_types_from_msg(body, name))
    store.register(types)


def read_mcap(path: str | Path) -> Recording:
    """Read every complete record of an MCAP file; a cut-off tail becomes a warning."""
    path = Path(path)
    try:
        stream = open(path, "rb")
    except FileNotFoundError:
        raise InputError(f"recording not found: {path}") from None
    except OSError as exc:
        raise InputError(f"cannot read {path}: {exc.strerror or exc}") from None
    with stream:
        if stream.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
            raise InputError(f"{path} is not an MCAP recording")
        stream.seek(0)
        schemas: dict[int, Schema] = {}
        channels: dict[int, Topic] = {}
        topics: dict[str, Topic] = {}
        metadata: dict[str, dict[str, str]] = {}
        attachments: dict[str, bytes] = {}
        warnings: list[str] = []
        complete = False
        messages = 0
        try:
            for record in StreamReader(stream, validate_crcs=True).records:
                if isinstance(record, Message):
                    topic = channels.get(record.channel_id)
                    if topic is not None:
                        topic.raw.append((record.log_time, record.data))
                        messages += 1
                elif isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    if record.id not in channels:
                        schema = schemas.get(record.schema_id)
                        typename = schema.name if schema is not None else ""
                        if schema is not None and record.message_encoding == "cdr":
                            _register_schema(schema)
                        decoder = _cdr if record.message_encoding == "cdr" else _unsupported(record.message_encoding)
                        topic = topics.setdefault(record.topic, Topic(record.topic, typename, decoder=decoder))
                        channels[record.id] = topic
                elif isinstance(record, Metadata):
                    metadata[record.name] = dict(record.metadata)
                elif isinstance(record, Attachment):
                    attachments[record.name] = bytes(record.data)
            complete = True
        except (McapError, EOFError, struct.error, ValueError, OSError):
            warnings.append(
                f"{path} ends early (cut off, e.g. by a crash): read the {messages} messages before the cut"
            )
    return Recording(path, topics, metadata, attachments, warnings, complete)


def is_rosbag2(path: Path) -> bool:
    return path.is_dir() and (path / "metadata.yaml").is_file()


def read_with_rosbags(path: Path) -> Recording:
    """A ROS 1 bag or a rosbag2 folder (sqlite3 or mcap storage), through rosbags; no ROS needed."""
    from rosbags.highlevel import AnyReader, AnyReaderError
    from rosbags.rosbag1 import ReaderError as Ros1Error
    from rosbags.rosbag2 import ReaderError as Ros2Error

    topics: dict[str, Topic] = {}
    try:
        with AnyReader([path], default_typestore=rosmsg.typestore()) as reader:
            store = reader.typestore  # holds the bag's own message definitions; reset on close
            decode: Decoder = store.deserialize_cdr if reader.is2 else store.deserialize_ros1
            for connection in reader.connections:
                topics.setdefault(connection.topic, Topic(connection.topic, connection.msgtype, decoder=decode))
            for connection, timestamp, data in reader.messages():
                topics[connection.topic].raw.append((timestamp, bytes(data)))
    except (AnyReaderError, Ros1Error, Ros2Error, OSError, ValueError, KeyError) as exc:
        kind = "ROS 1 bag" if path.suffix.lower() == ".bag" else "rosbag2 folder"
        detail = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise InputError(f"cannot read {path} as a {kind}: {detail}") from None
    return Recording(path, topics, {}, {}, [], True)


def read_recording(path: str | Path) -> Recording:
    """Our MCAP recordings and foreign ones, ROS 1 bags and rosbag2 folders."""
    path = Path(path)
    if not path.exists():
        raise InputError(f"recording not found: {path}")
    if path.is_dir():
        if is_rosbag2(path):
            return read_with_rosbags(path)
        raise InputError(f"{path} is a folder but not a rosbag2 (no metadata.yaml)")
    if path.suffix.lower() == ".bag":
        return read_with_rosbags(path)
    return read_mcap(path)
