#!/usr/bin/env python3
"""Lists the chunks of a complete MCAP file with the independent Python `mcap` package, from its
summary's chunk index: each chunk's offset, length and messages per topic, as one JSON object."""
import io
import json
import sys

from mcap.data_stream import ReadDataStream
from mcap.reader import make_reader
from mcap.records import Chunk, Message
from mcap.stream_reader import breakup_chunk


def main(path):
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
        topics = {c.id: c.topic for c in summary.channels.values()}
        chunks = []
        for index in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
            # A chunk record: opcode, u64 length, then the chunk.
            f.seek(index.chunk_start_offset + 1 + 8, io.SEEK_SET)
            chunk = Chunk.read(ReadDataStream(f))
            counts = {}
            for record in breakup_chunk(chunk, validate_crc=True):
                if isinstance(record, Message):
                    topic = topics[record.channel_id]
                    counts[topic] = counts.get(topic, 0) + 1
            chunks.append(
                {
                    "offset": index.chunk_start_offset,
                    "length": index.chunk_length,
                    "counts": counts,
                }
            )
    print(json.dumps({"chunks": chunks}))


if __name__ == "__main__":
    main(sys.argv[1])
