"""rosbag2-compatible MCAP writing: profile ``ros2``, ``ros2msg`` schemas, ``cdr``
messages, channel metadata (``offered_qos_profiles``, ``topic_type_hash``),
statistics and a summary index, chunked and compressed, flushed every
``flush_period`` seconds so that a killed writer loses at most that much, and
rotated by size or duration.

Errors (unwritable path, disk full) raise :class:`RecordingError` naming the file;
the caller decides (the recorder node keeps running and reports it).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO, Callable, Mapping

from mcap.writer import CompressionType, Writer

from .schema import ros2msg_schema, type_hash

COMPRESSION = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}
LIBRARY = "svea recorder (mcap python)"


class RecordingError(OSError):
    """A recording file could not be opened, written or closed (names the file)."""


@dataclass(frozen=True)
class Topic:
    """One recorded topic: name, ROS type, offered QoS (rosbag2 YAML)."""

    name: str
    type: str
    offered_qos_profiles: str = ""


@dataclass
class WriterOptions:
    compression: str = "zstd"
    chunk_size: int = 1 << 20
    flush_period: float = 0.1           # [s] wall: at most this much is lost when killed
    rotate_bytes: int = 0               # 0: never rotate by size
    rotate_seconds: float = 0.0         # 0: never rotate by duration
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)  # written at the start of every file

    def __post_init__(self) -> None:
        if self.compression not in COMPRESSION:
            raise ValueError(f"compression: expected one of {', '.join(COMPRESSION)}, got {self.compression!r}")
        for name in ("chunk_size", "rotate_bytes"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name}: must be >= 0, got {getattr(self, name)}")
        for name in ("flush_period", "rotate_seconds"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name}: must be >= 0, got {getattr(self, name)}")


def rotated_path(base: Path, index: int) -> Path:
    """run.mcap, run_001.mcap, run_002.mcap, ..."""
    return base if index == 0 else base.with_name(f"{base.stem}_{index:03d}{base.suffix}")


class McapRunWriter:
    """Writes serialized messages of a fixed set of topics to one MCAP file, or to
    a series of files when rotation is on (each file is complete on its own:
    schemas, channels and the start metadata are repeated)."""

    def __init__(self, path: str | Path, options: WriterOptions | None = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.base = Path(path)
        self.options = options or WriterOptions()
        self._clock = clock
        self.files: list[Path] = []
        self.topics: dict[str, Topic] = {}
        self._channel: dict[str, int] = {}
        self.counts: dict[str, int] = {}
        self.bytes_written = 0
        self.flushes = 0
        self._stream: BinaryIO | None = None
        self._writer: Writer | None = None
        self._seq = 0
        self._open(0)

    # -- files ---------------------------------------------------------------------------
    @property
    def path(self) -> Path:
        return self.files[-1]

    def _open(self, index: int) -> None:
        path = rotated_path(self.base, index)
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            self._stream = open(path, "wb")
            self._writer = Writer(self._stream, chunk_size=self.options.chunk_size,
                                  compression=COMPRESSION[self.options.compression])
            self._writer.start(profile="ros2", library=LIBRARY)
            for name, data in self.options.metadata.items():
                self._writer.add_metadata(name, dict(data))
        except OSError as exc:
            raise RecordingError(exc.errno, f"cannot record to {path}: {exc.strerror}") from exc
        self.files.append(path)
        self._channel = {}
        for t in self.topics.values():
            self._register(t)
        self._opened_at = self._clock()
        self._last_flush = self._opened_at
        self._size_at_open = 0

    def _register(self, t: Topic) -> None:
        assert self._writer is not None
        sid = self._writer.register_schema(name=t.type, encoding="ros2msg", data=ros2msg_schema(t.type).encode())
        meta = {"offered_qos_profiles": t.offered_qos_profiles, "topic_type_hash": type_hash(t.type)}
        self._channel[t.name] = self._writer.register_channel(topic=t.name, message_encoding="cdr", schema_id=sid,
                                                              metadata=meta)

    def add_topic(self, topic: Topic) -> None:
        """Register a topic (before its first message)."""
        if topic.name in self.topics:
            return
        self.topics[topic.name] = topic
        self.counts.setdefault(topic.name, 0)
        self._guard(lambda: self._register(topic))

    # -- data ------------------------------------------------------------------------------
    def write(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int | None = None) -> None:
        """One serialized (CDR) message of a registered topic."""
        w = self._writer
        if w is None:
            raise RecordingError(0, f"{self.base}: writer is closed")
        cid = self._channel[topic]
        self._seq += 1
        try:
            w.add_message(channel_id=cid, log_time=log_time_ns, data=data,
                          publish_time=log_time_ns if publish_time_ns is None else publish_time_ns,
                          sequence=self._seq)
        except OSError as exc:
            raise RecordingError(exc.errno, f"writing {self.path}: {exc.strerror}") from exc
        self.counts[topic] += 1
        self.bytes_written += len(data)
        now = self._clock()
        if now - self._last_flush >= self.options.flush_period:
            self.flush()
            o = self.options
            if (o.rotate_bytes and self._stream is not None and self._stream.tell() >= o.rotate_bytes) or \
                    (o.rotate_seconds and now - self._opened_at >= o.rotate_seconds):
                self.rotate()

    def add_metadata(self, name: str, data: Mapping[str, Any]) -> None:
        """A metadata record (values as strings)."""
        w = self._writer
        if w is not None:
            self._guard(lambda: w.add_metadata(name, {str(k): str(v) for k, v in data.items()}))

    def flush(self) -> None:
        """Close the open chunk and push it to the file (what survives a kill)."""
        if self._writer is not None:
            self._guard(self._writer.flush)
            self.flushes += 1
            self._last_flush = self._clock()

    def rotate(self) -> None:
        """Finish this file and continue in the next one."""
        self._finish()
        self._open(len(self.files))

    def _finish(self) -> None:
        if self._writer is None:
            return
        w, s = self._writer, self._stream
        self._writer, self._stream = None, None
        try:
            w.finish()
            if s is not None:
                s.close()
        except OSError as exc:
            raise RecordingError(exc.errno, f"closing {self.files[-1]}: {exc.strerror}") from exc

    def close(self) -> None:
        """Write the summary (statistics, index) and close."""
        self._finish()

    def _guard(self, fn: Callable[[], Any]) -> Any:
        try:
            return fn()
        except OSError as exc:
            raise RecordingError(exc.errno, f"writing {self.path}: {exc.strerror}") from exc

    def __enter__(self) -> "McapRunWriter":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()
