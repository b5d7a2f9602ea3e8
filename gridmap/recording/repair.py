"""`gridmap repair`: a cut or damaged MCAP file rewritten as a proper one.

Every complete chunk and message the tolerant reader finds is written to a
new file with mcap's own writer, which adds the summary and footer, so that
mcap's reader, rosbags and Foxglove open the result. Schemas, channels,
metadata and attachments are kept as they were.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from mcap.writer import CompressionType, Writer

from .. import __version__
from ..errors import InputError
from .mcap import McapSource
from .writer import part_path


@dataclass
class RepairReport:
    messages: int
    channels: int
    warnings: list[str] = field(default_factory=list)


def repair(src: Path, out: Path, *, force: bool = False) -> RepairReport:
    source = McapSource(src, keep_attachments=True)
    part = part_path(out)
    messages = 0
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        with open(part, "wb") as stream:
            writer = Writer(stream, compression=CompressionType.ZSTD)
            writer.start(profile="ros2", library=f"gridmap {__version__} repair")
            schema_ids: dict[int, int] = {}
            channel_ids: dict[int, int] = {}
            for batch in source.batches(lambda _c: True):
                channel = batch.channel
                if channel.id not in channel_ids:
                    sid = channel.schema_id
                    if sid and sid not in schema_ids and sid in source.raw_schemas:
                        name, encoding, data = source.raw_schemas[sid]
                        schema_ids[sid] = writer.register_schema(name, encoding, data)
                    channel_ids[channel.id] = writer.register_channel(
                        channel.topic, channel.message_encoding, schema_ids.get(sid, 0), channel.metadata
                    )
                payload = batch.data
                for k in range(len(batch)):
                    t = int(batch.log_ns[k])
                    writer.add_message(channel_ids[channel.id], t, bytes(payload[batch.start[k] : batch.end[k]]), t)
                    messages += 1
            for name, values in source.metadata.items():
                writer.add_metadata(name, values)
            for log_time, create_time, name, media, data in source.all_attachments:
                writer.add_attachment(create_time, log_time, name, media, data)
            writer.finish()
        if out.exists() and not force:
            raise InputError(f"{out} appeared while repairing; the result is kept as {part}")
        part.replace(out)
    except OSError as exc:
        part.unlink(missing_ok=True)
        raise InputError(f"cannot write {out}: {exc.strerror or exc}") from None
    finally:
        source.close()
    return RepairReport(messages, len(channel_ids), list(source.warnings))
