"""MCAP files read record by record, chunk by chunk, surviving cuts and damage.

The file is memory-mapped and walked with the compiled record indexer; each
chunk is decompressed on its own, its records indexed, and the messages of
the selected channels handed out as one :class:`Batch` per channel, so memory
is bounded by a chunk, not by the file. Every length is checked against the
bytes that are there before anything is allocated. A damaged chunk (bad
compressed data, a checksum that does not match, records that do not add up)
is skipped with a warning naming its offset and how many messages it held,
and reading goes on with the next chunk, found through the summary's chunk
index or by searching for the next plausible chunk record; a run of zeros
ends the walk the same way. A file cut short yields every complete chunk.
"""

from .source import McapSource

__all__ = ["McapSource"]
