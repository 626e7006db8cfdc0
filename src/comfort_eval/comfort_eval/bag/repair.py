"""Repairing a bag whose writer died (SIGKILL, power loss): `repair(DIR)` -> RepairReport.

It scans the MCAP's records in file order with the mcap library's stream reader until the
first damaged one, keeps every chunk whose CRC checks and the schemas and channels (with their
QoS and type hashes), rewrites the MCAP with a summary (same chunk boundaries) if it had none
or was damaged, and (re)writes metadata.yaml from what was recovered. The report also compares
what was recovered with the recorder's acknowledged progress (`progress.PROGRESS_FILE`) and the
plant's step count in its last recovered diagnostics: a killed recorder loses at most its open
chunk, <= CHUNK_BYTES (1 MiB) of messages handed to the writer within the last `flush_after`
(1 s wall) - in lockstep at 6x real time up to ~6 s of sim time, fewer when the chunk fills.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import yaml
from mcap.records import Channel, Chunk, Footer, Header, Message, Schema
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap.writer import CompressionType, Writer

from .chunks import partial_chunk_span, read_summary
from .errors import BagError
from .metadata import METADATA_FILE, bag_metadata, write_metadata
from .progress import read_progress
from .reader import BagReader
from .repair_report import RepairReport
from .writer import CHUNK_BYTES, LIBRARY, MCAP_PROFILE

DIAGNOSTICS_TOPIC = "/diagnostics"


def repair(path) -> RepairReport:
    """Rebuild the bag in directory `path` after its writer died (SIGKILL, power loss).

    Keeps every intact chunk of the MCAP (CRC checked) and the schemas and channels (with
    their QoS and type hashes), rewrites the MCAP with a summary if it had none or was
    damaged, and (re)writes metadata.yaml from what was recovered. Raises BagError when there
    is nothing to recover.
    """
    path = Path(path)
    if not path.is_dir():
        raise BagError(f"{path}: no such bag directory")
    mcaps = sorted(path.glob("*.mcap"))
    if len(mcaps) != 1:
        raise BagError(f"{path}: expected one .mcap file, found {len(mcaps)}")
    mcap_path = mcaps[0]
    report = RepairReport(path)
    try:
        read_summary(mcap_path, "")
        intact = True
    except BagError as exc:
        intact = False
        report.problem = str(exc).removeprefix(f"{mcap_path}: ").rstrip(" ,;")
    scan = _scan(mcap_path, report)
    if not scan.channels:
        raise BagError(f"{mcap_path}: no intact channel record; nothing to recover")
    if not intact:
        _rewrite(mcap_path, scan)
        report.rebuilt = True
    topics = []
    for cid, ch in scan.channels.items():
        qos = yaml.safe_load(ch.metadata.get("offered_qos_profiles", "[]")) or []
        schema = scan.schemas.get(ch.schema_id)
        topics.append(
            (
                ch.topic,
                schema.name if schema else "",
                qos,
                ch.metadata.get("topic_type_hash", ""),
                scan.counts.get(cid, 0),
            )
        )
    report.counts = {t[0]: t[4] for t in topics}
    report.topic_end_ns = {scan.channels[c].topic: t for c, t in scan.ends.items()
                           if c in scan.channels}
    report.acknowledged_ns = read_progress(path)
    if not (path / METADATA_FILE).exists() or not intact:
        if not (path / METADATA_FILE).exists() and intact:
            report.problem = f"{METADATA_FILE} missing"
        write_metadata(
            path,
            bag_metadata(mcap_path.name, topics, report.start_ns, report.end_ns, scan.custom_data),
        )
    report.plant_steps = _plant_steps(path, report.topic_end_ns)
    return report


def _plant_steps(path: Path, ends: dict) -> int | None:
    """The plant's step count in its last recovered /diagnostics (key `steps`), or None."""
    if DIAGNOSTICS_TOPIC not in ends:
        return None
    steps = None
    try:
        for _, _, msg in BagReader(path).messages([DIAGNOSTICS_TOPIC]):
            for st in msg.status:
                if st.name == "plant_node":
                    for kv in st.values:
                        if kv.key == "steps" and kv.value.isdigit():
                            steps = max(steps or 0, int(kv.value))
    except BagError:
        return None
    return steps


@dataclass
class _Scan:
    schemas: dict = field(default_factory=dict)
    channels: dict = field(default_factory=dict)
    counts: dict = field(default_factory=dict)
    header: Header | None = None
    custom_data: dict = field(default_factory=dict)
    good_end: int = 0  # file offset after the last intact record
    ends: dict = field(default_factory=dict)  # channel id -> last log time


def _scan(mcap_path: Path, report: RepairReport) -> _Scan:
    """Read records in file order until the first damaged one; count what is intact."""
    scan = _Scan()
    size = mcap_path.stat().st_size
    with open(mcap_path, "rb") as f:
        reader = StreamReader(f, skip_magic=False, emit_chunks=True, validate_crcs=True)
        try:
            for record in reader.records:
                if isinstance(record, Header):
                    scan.header = record
                elif isinstance(record, Schema):
                    scan.schemas[record.id] = record
                elif isinstance(record, Channel):
                    scan.channels[record.id] = record
                elif isinstance(record, Chunk):
                    _scan_chunk(record, scan, report)
                elif isinstance(record, Footer):
                    scan.good_end = size  # the closing magic follows
                    break
                scan.good_end = f.tell()
        except Exception:  # the damaged tail: stop at the last intact record
            pass
        report.lost_bytes = max(0, size - scan.good_end)
        if report.lost_bytes:
            report.lost_span_ns = partial_chunk_span(f, scan.good_end)
    return scan


def _scan_chunk(chunk: Chunk, scan: _Scan, report: RepairReport):
    """Account for the records of one intact chunk (the reader checked its CRC)."""

    records = breakup_chunk(chunk, validate_crc=True)
    for r in records:
        if isinstance(r, Schema):
            scan.schemas[r.id] = r
        elif isinstance(r, Channel):
            scan.channels[r.id] = r
        elif isinstance(r, Message):
            scan.counts[r.channel_id] = scan.counts.get(r.channel_id, 0) + 1
            if r.log_time > scan.ends.get(r.channel_id, -1):
                scan.ends[r.channel_id] = r.log_time
            if report.start_ns is None or r.log_time < report.start_ns:
                report.start_ns = r.log_time
            if report.end_ns is None or r.log_time > report.end_ns:
                report.end_ns = r.log_time
    report.chunks_recovered += 1


def _rewrite(mcap_path: Path, scan: _Scan):
    """Copy the intact prefix's data into a fresh MCAP with a summary, replace the file."""

    tmp = mcap_path.with_suffix(".mcap.repair")
    with open(mcap_path, "rb") as src, open(tmp, "wb") as dst:
        writer = Writer(dst, chunk_size=CHUNK_BYTES, compression=CompressionType.ZSTD)
        header = scan.header
        writer.start(
            profile=header.profile if header else MCAP_PROFILE,
            library=(header.library if header else LIBRARY) + " (repaired)",
        )
        schema_ids, channel_ids = {}, {}

        def channel_of(cid):
            if cid not in channel_ids:
                ch = scan.channels[cid]
                sid = ch.schema_id
                if sid not in schema_ids:
                    s = scan.schemas[sid]
                    schema_ids[sid] = writer.register_schema(s.name, s.encoding, s.data)
                channel_ids[cid] = writer.register_channel(
                    ch.topic, ch.message_encoding, schema_ids[sid], dict(ch.metadata)
                )
            return channel_ids[cid]

        for cid in sorted(scan.channels):
            channel_of(cid)
        src.seek(0)
        end = scan.good_end
        reader = StreamReader(
            _Bounded(src, end), skip_magic=False, emit_chunks=True, validate_crcs=True
        )
        for record in reader.records:
            if isinstance(record, Footer):
                break
            if isinstance(record, Chunk):
                for r in breakup_chunk(record, validate_crc=True):
                    if isinstance(r, Message) and r.channel_id in scan.channels:
                        writer.add_message(
                            channel_of(r.channel_id), r.log_time, r.data, r.publish_time, r.sequence
                        )
                writer.flush()  # keep the original chunk boundaries (<= 1 s each)
            elif isinstance(record, Message) and record.channel_id in scan.channels:
                writer.add_message(
                    channel_of(record.channel_id),
                    record.log_time,
                    record.data,
                    record.publish_time,
                    record.sequence,
                )
            if src.tell() >= end:
                break
        writer.finish()
        dst.flush()
        os.fsync(dst.fileno())
    os.replace(tmp, mcap_path)


class _Bounded:
    """A read-only view of a file up to `end` (the intact prefix)."""

    def __init__(self, f, end: int):
        self._f = f
        self._end = end

    def read(self, n: int = -1) -> bytes:
        left = self._end - self._f.tell()
        if left <= 0:
            return b""
        return self._f.read(left if n is None or n < 0 else min(n, left))

    def tell(self) -> int:
        return self._f.tell()

    def seek(self, *args):
        return self._f.seek(*args)
