"""The MCAP records read by hand: a bag's messages in log-time order, straight from its chunks.

This is the only place that parses MCAP records itself; everything else uses the mcap library
(`read_summary`: its summary reader; the writer; repair's stream reader). The evaluator streams
a bag's messages (`BagReader.messages(raw=True)`), and the libraries' readers cost more per
message. Measured with bench/bench_bag_read.py on a 20 s rig bag (12 topics, 88 k messages,
5.4 MB), CPU time, the same messages in the same order, this reader = 1 (42-54 MB/s, 41-52x
real time on the loaded shared machine): all topics: rosbags.rosbag2.Reader 1.4-1.55x, mcap's
make_reader().iter_messages 4.2-4.9x in log-time order (2.0-2.6x in file order); the
evaluator's 9 topics: rosbags 1.7x, mcap 5.0x; the whole evaluation with rosbags' reader
instead of this one 1.6-1.7x (a 3 min bag: 1.6x).

A chunk record (opcode 0x06): start, end, uncompressed size (uint64), CRC32 of the
uncompressed data (uint32), compression (string), the compressed records (uint64 length
first). A record in it: opcode (uint8), length (uint64), body; a message (0x05): channel id
(uint16), sequence (uint32), log time, publish time (uint64), the data.
"""

import heapq
import struct
import zlib
from pathlib import Path

from mcap.reader import make_reader

from .errors import BagError

MCAP_MAGIC = b"\x89MCAP0\r\n"
_TRUNCATED = "truncated (no MCAP footer: the writer was killed?)"
_CHUNK = 0x06
_MESSAGE = 0x05
_CHUNK_HEAD = struct.Struct("<QQQII")  # start, end, uncompressed size, crc, compression len
_MSG_HEAD = struct.Struct("<HIQQ")  # channel id, sequence, log time, publish time
_U64 = struct.Struct("<Q")


def read_summary(mcap_path: Path, repair_hint: str):
    """The mcap library's summary of an intact file; BagError (with `repair_hint`) if it is
    truncated or damaged."""
    size = mcap_path.stat().st_size
    with open(mcap_path, "rb") as f:
        if f.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
            raise BagError(f"{mcap_path}: not an MCAP file")
        f.seek(max(0, size - len(MCAP_MAGIC)))
        if size < 2 * len(MCAP_MAGIC) + 29 or f.read() != MCAP_MAGIC:
            raise BagError(f"{mcap_path}: {_TRUNCATED}, {repair_hint}")
        f.seek(0)
        try:
            summary = make_reader(f).get_summary()
        except Exception as exc:
            raise BagError(f"{mcap_path}: corrupt MCAP summary ({exc}); {repair_hint}") from None
    if summary is None:
        raise BagError(f"{mcap_path}: no MCAP summary; {repair_hint}")
    return summary


def log_time_order(mcap_path: Path, chunk_indexes, wanted: dict, repair_hint: str):
    """(channel id, log time, CDR bytes) of the channels in `wanted` in log-time order (file
    order on ties). Chunks are read one at a time in order of their first log time; a message
    is yielded once no chunk still to be read can hold an earlier one, so at most the chunks
    that overlap in time are in memory."""
    chunks = sorted(
        (c for c in chunk_indexes
         if any(cid in wanted for cid in c.message_index_offsets) or not c.message_index_offsets),
        key=lambda c: (c.message_start_time, c.chunk_start_offset),
    )
    heap: list = []
    seq = i = 0
    with open(mcap_path, "rb") as f:
        while i < len(chunks) or heap:
            while i < len(chunks) and (not heap or chunks[i].message_start_time <= heap[0][0]):
                where = f"{mcap_path}: chunk at byte {chunks[i].chunk_start_offset}"
                for cid, log_time, data in _chunk_messages(f, chunks[i], wanted, where,
                                                           repair_hint):
                    heapq.heappush(heap, (log_time, seq, cid, data))
                    seq += 1
                i += 1
            if heap:
                log_time, _, cid, data = heapq.heappop(heap)
                yield cid, log_time, data


def _chunk_messages(f, index, wanted, where: str, hint: str) -> list:
    """The wanted messages of one chunk: (channel id, log time, data); CRC checked."""
    f.seek(index.chunk_start_offset)
    rec = f.read(index.chunk_length)
    try:
        if rec[0] != _CHUNK:
            raise ValueError("not a chunk record")
        _, _, size, crc, name_len = _CHUNK_HEAD.unpack_from(rec, 9)
        pos = 9 + _CHUNK_HEAD.size
        compression = rec[pos : pos + name_len].decode()
        pos += name_len
        (n,) = _U64.unpack_from(rec, pos)
        body = rec[pos + 8 : pos + 8 + n]
        if len(body) != n:
            raise ValueError("truncated")
        data = _decompress(compression, body, size)
        if crc and zlib.crc32(data) != crc:
            raise ValueError("CRC mismatch")
    except Exception as exc:
        raise BagError(f"{where}: corrupt data ({exc}); {hint}") from None
    out = []
    pos, end = 0, len(data)
    unpack_len, unpack_msg = _U64.unpack_from, _MSG_HEAD.unpack_from
    while pos < end:
        op = data[pos]
        (n,) = unpack_len(data, pos + 1)
        if op == _MESSAGE:
            cid, _, log_time, _ = unpack_msg(data, pos + 9)
            if cid in wanted:
                out.append((cid, log_time, data[pos + 9 + _MSG_HEAD.size : pos + 9 + n]))
        pos += 9 + n
    if pos != end:
        raise BagError(f"{where}: corrupt data (records overrun the chunk); {hint}")
    return out


def _decompress(compression: str, body: bytes, size: int) -> bytes:
    if compression == "":
        return bytes(body)
    if compression == "zstd":
        import zstandard

        return zstandard.ZstdDecompressor().decompress(body, max_output_size=size)
    if compression == "lz4":
        import lz4.frame

        return lz4.frame.decompress(body)
    raise ValueError(f"unsupported chunk compression {compression!r}")


def partial_chunk_span(f, offset: int):
    """(start, end) log times of a truncated chunk record at `offset`, if one starts there
    (its header comes first, so it is known even when its data is lost)."""
    f.seek(offset)
    head = f.read(9 + 16)
    if len(head) == 25 and head[0] == _CHUNK:
        start, end = struct.unpack_from("<QQ", head, 9)
        return start, end
    return None
