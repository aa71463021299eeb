"""Recovery of a recording whose writer was killed: every complete record up to the
truncation is copied into a new, properly finished (indexed, with statistics)
MCAP file.  The open chunk of a killed writer is lost; everything flushed before
it (the recorder flushes every ``flush_period``) is kept."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from mcap.records import Attachment, Channel, Header, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer


class RecoveryError(ValueError):
    """The input holds nothing recoverable (names the file and why)."""


@dataclass
class RecoveryReport:
    input: Path
    output: Path
    messages: int = 0
    channels: int = 0
    metadata: int = 0
    per_topic: dict[str, int] = field(default_factory=dict)
    last_log_time_ns: int | None = None
    complete: bool = False            # the input had its footer (nothing was lost)
    stopped_at: str = ""              # why reading stopped before the end, if it did

    def text(self) -> str:
        state = "input was complete" if self.complete else f"input truncated: {self.stopped_at}"
        last = "" if self.last_log_time_ns is None else f", last log time {self.last_log_time_ns * 1e-9:.6f} s"
        return (f"{self.output}: {self.messages} messages on {self.channels} channels, {self.metadata} metadata "
                f"records ({state}{last})")


def recover(src: str | Path, dst: str | Path) -> RecoveryReport:
    """Copy every complete record of ``src`` into a finished file ``dst``."""
    src, dst = Path(src), Path(dst)
    if src.resolve() == dst.resolve():
        raise RecoveryError(f"{src}: output must be a different file")
    rep = RecoveryReport(src, dst)
    schemas: dict[int, int] = {}
    channels: dict[int, int] = {}
    topic_of: dict[int, str] = {}
    pending_schemas: dict[int, Schema] = {}
    try:
        fin = open(src, "rb")
    except OSError as exc:
        raise RecoveryError(f"{src}: {exc.strerror}") from exc
    try:
        fout = open(dst, "wb")
    except OSError as exc:
        fin.close()
        raise RecoveryError(f"{dst}: cannot write the output: {exc.strerror}") from exc
    with fin, fout:
        w = Writer(fout, compression=CompressionType.ZSTD)
        started = False
        try:
            for rec in StreamReader(fin, skip_magic=False, emit_chunks=False).records:
                if isinstance(rec, Header):
                    w.start(profile=rec.profile, library=rec.library or "svea-mcap recover")
                    started = True
                    continue
                if not started:
                    w.start(profile="ros2", library="svea-mcap recover")
                    started = True
                if isinstance(rec, Schema):
                    pending_schemas[rec.id] = rec
                    if rec.id not in schemas:
                        schemas[rec.id] = w.register_schema(rec.name, rec.encoding, rec.data)
                elif isinstance(rec, Channel):
                    if rec.id not in channels:
                        sid = schemas.get(rec.schema_id, 0)
                        channels[rec.id] = w.register_channel(rec.topic, rec.message_encoding, sid,
                                                              dict(rec.metadata))
                        topic_of[rec.id] = rec.topic
                        rep.channels += 1
                elif isinstance(rec, Message):
                    if rec.channel_id not in channels:
                        continue  # its channel record was lost: nothing to attach it to
                    w.add_message(channels[rec.channel_id], rec.log_time, rec.data, rec.publish_time,
                                  rec.sequence)
                    rep.messages += 1
                    t = topic_of[rec.channel_id]
                    rep.per_topic[t] = rep.per_topic.get(t, 0) + 1
                    rep.last_log_time_ns = rec.log_time if rep.last_log_time_ns is None else \
                        max(rep.last_log_time_ns, rec.log_time)
                elif isinstance(rec, Metadata):
                    w.add_metadata(rec.name, dict(rec.metadata))
                    rep.metadata += 1
                elif isinstance(rec, Attachment):
                    w.add_attachment(rec.log_time, rec.create_time, rec.name, rec.media_type, rec.data)
            rep.complete = True
        except Exception as exc:  # noqa: BLE001 - any decoding error marks the truncation point
            rep.stopped_at = f"truncated record at byte {fin.tell()} ({exc})"[:200]
        if not started:
            raise RecoveryError(f"{src}: no MCAP header (not an MCAP file, or empty)")
        w.finish()
    if not rep.complete and "Footer" in rep.stopped_at:
        rep.complete = True
    return rep
