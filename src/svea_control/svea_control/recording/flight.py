"""The flight recorder: every cycle of a joint host to the run's bag, from inside the
control process, as a drive keeps a trace.

The cycle hands each :class:`~svea_control.runtime.CycleResult` to :meth:`FlightRing.append`:
one reference stored in a preallocated slot, no copy, no allocation, no lock (the
cycle's arrays are fresh each cycle and never written afterwards; the ring keeps them
until they are written).  A full ring drops the cycle and counts it.

A writer thread of its own (:class:`FlightRecorder`) takes whole batches every
``flush_period``, encodes each cyclic topic for the batch at once (:class:`JointStateCdr`:
the CDR of a ``sensor_msgs/msg/JointState`` with fixed names is a fixed template, so a
batch is one numpy fill of stamps and doubles), merges in the low-rate messages other
threads :meth:`~FlightRecorder.submit` (parameter events, diagnostics, set-points), in
log-time order, and writes them through :class:`~svea_control.recording.writer.McapRunWriter`:
the same bag directory, topics, types and CDR bytes as the recorder node writes.

A write error (unwritable path, full disk) stops the recording with the error kept
(:attr:`FlightRecorder.error`) and the cycle running; a kill loses at most what the
thread had not yet flushed (one ``flush_period``); :meth:`FlightRecorder.close` drains
the ring first.
"""

from __future__ import annotations

import os
import struct
import threading
from collections import deque
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from .writer import McapRunWriter, RecordingError, Topic

ENCAPSULATION = b"\x00\x01\x00\x00"
"""CDR little-endian encapsulation header of every ROS 2 message."""

ENCODE_SLICE = 64
"""Cycles encoded per numpy call: each call holds the GIL throughout (no switch inside a
C call), so the cycle thread waits at most about one such call for it (~50 us here),
not one call per batch (several hundred us at 3 kHz)."""

JOINT_STATE = "sensor_msgs/msg/JointState"
CLOCK = "rosgraph_msgs/msg/Clock"


class JointStateCdr:
    """CDR of ``sensor_msgs/msg/JointState`` messages with fixed joint names and an empty
    ``frame_id``, for a batch at once.

    ``fields`` says which of position / velocity / effort carry N values (the others are
    empty sequences).  The layout (offsets relative to the data after the encapsulation
    header, as CDR aligns): stamp sec int32 @0, nanosec uint32 @4, frame_id, the names,
    then each sequence's uint32 length and, when non-empty, its doubles 8-aligned."""

    FIELDS = ("position", "velocity", "effort")

    def __init__(self, names: Sequence[str], fields: Sequence[str] = FIELDS) -> None:
        unknown = [f for f in fields if f not in self.FIELDS]
        if unknown:
            raise ValueError(f"fields: unknown {unknown[0]!r} (JointState has {', '.join(self.FIELDS)})")
        self.names = [str(x) for x in names]
        self.n = len(self.names)
        body = bytearray()

        def put(fmt: str, *v: Any, align: int) -> int:
            while len(body) % align:
                body.append(0)
            at = len(body)
            body.extend(struct.pack("<" + fmt, *v))
            return at

        put("iI", 0, 0, align=4)
        put("I", 1, align=4)
        body.append(0)                                   # frame_id "" (its null)
        put("I", self.n, align=4)
        for x in self.names:
            raw = x.encode()
            put("I", len(raw) + 1, align=4)
            body.extend(raw + b"\x00")
        self.offsets: dict[str, int] = {}
        for f in self.FIELDS:
            count = self.n if f in fields else 0
            put("I", count, align=4)
            if count:
                self.offsets[f] = put(f"{count}d", *([0.0] * count), align=8) + 4
        self.template = np.frombuffer(ENCAPSULATION + bytes(body), dtype=np.uint8)
        self.size = self.template.size

    def encode(self, stamps_ns: np.ndarray, **values: np.ndarray) -> list[bytes]:
        """One message per stamp; ``values[field]`` of shape (B, N) for each field given
        at construction."""
        b = int(np.size(stamps_ns))
        out = np.empty((b, self.size), dtype=np.uint8)
        out[:] = self.template
        st = np.asarray(stamps_ns, dtype=np.int64)
        out[:, 4:8] = (st // 1_000_000_000).astype("<i4").view(np.uint8).reshape(b, 4)
        out[:, 8:12] = (st % 1_000_000_000).astype("<u4").view(np.uint8).reshape(b, 4)
        for f, at in self.offsets.items():
            v = np.ascontiguousarray(values[f], dtype="<f8").reshape(b, self.n)
            out[:, at:at + 8 * self.n] = v.view(np.uint8).reshape(b, 8 * self.n)
        raw = out.tobytes()
        s = self.size
        return [raw[i * s:(i + 1) * s] for i in range(b)]


def encode_clocks(stamps_ns: np.ndarray) -> list[bytes]:
    """CDR of ``rosgraph_msgs/msg/Clock`` for each stamp."""
    st = np.asarray(stamps_ns, dtype=np.int64)
    rec = np.empty(st.size, dtype=[("e", "<u4"), ("sec", "<i4"), ("nsec", "<u4")])
    rec["e"] = np.frombuffer(ENCAPSULATION, dtype="<u4")[0]
    rec["sec"], rec["nsec"] = st // 1_000_000_000, st % 1_000_000_000
    raw = rec.tobytes()
    return [raw[i * 12:(i + 1) * 12] for i in range(st.size)]


class FlightRing:
    """Preallocated single-producer / single-consumer ring of cycle records.

    The producer (the cycle) only advances :attr:`head`, the consumer only :attr:`tail`;
    a slot is reused only after the consumer has taken it, so neither waits on the other."""

    def __init__(self, capacity: int) -> None:
        if capacity < 1:
            raise ValueError(f"capacity must be >= 1, got {capacity}")
        self.capacity = int(capacity)
        self._rec: list[Any] = [None] * self.capacity
        self._log: list[int] = [0] * self.capacity
        self._obs: list[Any] = [None] * self.capacity
        self.head = 0          # records appended
        self.tail = 0          # records taken
        self.dropped = 0       # records refused because the ring was full

    def append(self, rec: Any, log_ns: int, obs: Any = None) -> bool:
        """Store one record (False, counted in :attr:`dropped`, when full)."""
        h = self.head
        if h - self.tail >= self.capacity:
            self.dropped += 1
            return False
        i = h % self.capacity
        self._rec[i], self._log[i], self._obs[i] = rec, log_ns, obs
        self.head = h + 1
        return True

    def take(self, limit: int | None = None) -> tuple[list[Any], list[int], list[Any]]:
        """The records appended since the last take (at most ``limit``), oldest first;
        their slots are free again afterwards."""
        t, h = self.tail, self.head
        if limit is not None:
            h = min(h, t + limit)
        cap = self.capacity
        idx = [(t + j) % cap for j in range(h - t)]
        recs = [self._rec[i] for i in idx]
        logs = [self._log[i] for i in idx]
        obs = [self._obs[i] for i in idx]
        for i in idx:
            self._rec[i] = self._obs[i] = None
        self.tail = h
        return recs, logs, obs

    def __len__(self) -> int:
        return self.head - self.tail


@dataclass(frozen=True)
class FlightTopics:
    """Fully qualified names of the cyclic topics the ring fills, and their offered QoS
    (rosbag2 YAML, per topic name); a name left empty is not recorded from the ring
    (``tau_d``: no impedance stage in this process; ``clock``: not lockstep)."""

    joint_states: str
    motor_states: str
    motor_torque_cmd: str
    tau_d: str = ""
    passivity_observer: str = ""
    clock: str = ""
    offered_qos: Mapping[str, str] = field(default_factory=dict)

    def names(self) -> list[str]:
        """The topics the ring fills."""
        return [t for t in (self.joint_states, self.motor_states, self.motor_torque_cmd, self.tau_d,
                            self.passivity_observer, self.clock) if t]


WRITER_NICE = 10
"""How much nicer than the control process the writer thread runs: CFS then gives the cycle
thread about nine tenths of a core both want, and the writer still about a tenth (it needs
a few %)."""


def lower_priority(nice: int) -> int:
    """Raise the calling thread's niceness by ``nice`` (Linux schedules threads one by one;
    elsewhere nothing changes); the niceness it runs at."""
    try:
        tid = threading.get_native_id()
        now = os.getpriority(os.PRIO_PROCESS, tid)
        if nice > 0:
            os.setpriority(os.PRIO_PROCESS, tid, min(19, now + nice))
        return os.getpriority(os.PRIO_PROCESS, tid)
    except (AttributeError, OSError):
        return 0


class FlightRecorder:
    """The ring, its writer thread and the bag (see the module docstring).

    :param writer: the bag's writer (its own ``flush_period`` is ignored: this thread
        flushes after every batch);
    :param flush_period: [s] how often the thread writes and flushes a batch;
    :param observer_every: every this many cycles with a command, a passivity_observer
        message (as the torque node publishes it);
    :param nice: the writer thread's niceness above the process's (Linux: per thread), so
        that the scheduler prefers the cycle thread when both want a core;
    """

    def __init__(self, writer: McapRunWriter, names: Sequence[str], topics: FlightTopics, *,
                 capacity: int, flush_period: float = 0.1, observer_every: int = 10,
                 on_error: Callable[[RecordingError], None] | None = None, nice: int = WRITER_NICE) -> None:
        self.writer: McapRunWriter | None = writer
        self.topics = topics
        self.ring = FlightRing(capacity)
        self.flush_period = float(flush_period)
        self.observer_every = max(1, int(observer_every))
        self.on_error = on_error
        self.nice = int(nice)
        self.error = ""
        self.counts = {"cycles": 0, "messages": 0, "batches": 0, "low_rate": 0, "dropped_ring_full": 0,
                       "dropped_not_recording": 0, "write_errors": 0}
        self._state = JointStateCdr(names)
        self._cmd = JointStateCdr(names, ("effort",))
        self._low: deque[tuple[int, str, bytes, str, str]] = deque()
        self._meta: deque[tuple[str, dict[str, str]]] = deque()
        self._commands = 0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.active = True
        for name, typ in ((topics.joint_states, JOINT_STATE), (topics.motor_states, JOINT_STATE),
                          (topics.motor_torque_cmd, JOINT_STATE), (topics.tau_d, JOINT_STATE),
                          (topics.passivity_observer, JOINT_STATE), (topics.clock, CLOCK)):
            if name:
                self._guard(lambda: writer.add_topic(Topic(name, typ, topics.offered_qos.get(name, ""))))

    # -- producers ------------------------------------------------------------------------------
    def record(self, res: Any, log_ns: int, obs: Any = None) -> None:
        """From the cycle: one :class:`~svea_control.runtime.CycleResult` (``obs``: the
        observer's (G, excess, alpha) to record with it, or None)."""
        if not self.active:
            self.counts["dropped_not_recording"] += 1
            return
        if not self.ring.append(res, log_ns, obs):
            self.counts["dropped_ring_full"] += 1

    def submit(self, topic: str, data: bytes, log_ns: int, type_name: str = "", offered_qos: str = "") -> None:
        """From any other thread: one serialized message of a low-rate topic (registered on
        first use with ``type_name``)."""
        if not self.active:
            self.counts["dropped_not_recording"] += 1
            return
        self._low.append((log_ns, topic, data, type_name, offered_qos))

    def submit_metadata(self, name: str, data: Mapping[str, str]) -> None:
        """From any other thread: a metadata record, written by the writer thread."""
        if self.active:
            self._meta.append((name, {str(k): str(v) for k, v in data.items()}))

    # -- the writer thread --------------------------------------------------------------------------
    def start(self) -> None:
        self._thread = threading.Thread(target=self._run, name="flight-recorder", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        lower_priority(self.nice)
        while not self._stop.wait(self.flush_period):
            if self.active:
                self.write_batch()

    def write_batch(self) -> int:
        """Encode and write what is in the ring and the low-rate queue, then flush; the
        number of messages written.  On a write error the recording stops."""
        w = self.writer
        if w is None:
            return 0
        recs, logs, obs = self.ring.take()
        low = [self._low.popleft() for _ in range(len(self._low))]
        meta = [self._meta.popleft() for _ in range(len(self._meta))]
        try:
            for name, data in meta:
                w.add_metadata(name, data)
            msgs: list[tuple[int, str, bytes]] = []
            for i in range(0, len(recs), ENCODE_SLICE):
                msgs.extend(self._encode(recs[i:i + ENCODE_SLICE], logs[i:i + ENCODE_SLICE], obs[i:i + ENCODE_SLICE]))
            for log_ns, topic, data, typ, q in low:
                if topic not in w.topics:
                    w.add_topic(Topic(topic, typ, q))
                msgs.append((log_ns, topic, data))
            self.counts["low_rate"] += len(low)
            msgs.sort(key=lambda m: m[0])
            w.write_sorted(msgs)
            w.flush()
        except RecordingError as exc:
            self._fail(exc)
            return 0
        self.counts["cycles"] += len(recs)
        self.counts["messages"] += len(msgs)
        self.counts["batches"] += 1
        return len(msgs)

    def _encode(self, recs: list[Any], logs: list[int], obs: list[Any]) -> list[tuple[int, str, bytes]]:
        if not recs:
            return []
        t = self.topics
        rd = [r.reading for r in recs]
        st = np.fromiter((r.stamp_ns for r in rd), dtype=np.int64, count=len(rd))
        out: list[tuple[int, str, bytes]] = []

        def add(topic: str, idx: Sequence[int] | None, msgs: list[bytes]) -> None:
            ls = logs if idx is None else [logs[i] for i in idx]
            out.extend(zip(ls, [topic] * len(msgs), msgs))

        if t.clock:
            add(t.clock, None, encode_clocks(st))
        add(t.motor_states, None, self._state.encode(st, position=np.array([r.theta for r in rd]),
                                                     velocity=np.array([r.thetadot for r in rd]),
                                                     effort=np.array([r.tau_m for r in rd])))
        add(t.joint_states, None, self._state.encode(st, position=np.array([r.q for r in rd]),
                                                     velocity=np.array([r.qdot for r in rd]),
                                                     effort=np.array([r.tau_j for r in rd])))
        if t.tau_d:
            outs = [r.out for r in recs]
            add(t.tau_d, None, self._state.encode(st, position=np.array([o.q_d for o in outs]),
                                                  velocity=np.array([o.tau_d_dot for o in outs]),
                                                  effort=np.array([o.tau_d for o in outs])))
        cmd = [i for i, r in enumerate(recs) if getattr(r.out, "tau_m", None) is not None]
        if cmd:
            add(t.motor_torque_cmd, cmd, self._cmd.encode(st[cmd], effort=np.array([recs[i].out.tau_m for i in cmd])))
        ob = [i for i, o in enumerate(obs) if o is not None]
        if t.passivity_observer and ob:
            add(t.passivity_observer, ob, self._state.encode(st[ob], position=np.array([obs[i][0] for i in ob]),
                                                             velocity=np.array([obs[i][1] for i in ob]),
                                                             effort=np.array([obs[i][2] for i in ob])))
        return out

    def _guard(self, fn: Callable[[], Any]) -> None:
        try:
            fn()
        except RecordingError as exc:
            self._fail(exc)

    def _fail(self, exc: RecordingError) -> None:
        self.counts["write_errors"] += 1
        self.error = str(exc)
        self.active = False
        w, self.writer = self.writer, None
        if w is not None:
            w.close_after_error()
        if self.on_error is not None:
            self.on_error(exc)

    def observer_due(self, has_command: bool) -> bool:
        """Whether the cycle with (or without) a command records the observer, every
        ``observer_every`` commands."""
        if not has_command:
            return False
        self._commands += 1
        return self._commands % self.observer_every == 0

    def close(self, timeout: float = 10.0) -> None:
        """Stop the thread, write everything still in the ring, finish the bag."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout)
            self._thread = None
        if self.active:
            while len(self.ring) or self._low or self._meta:
                if not self.write_batch() and not self._meta:
                    break
        self.counts["dropped_ring_full"] = max(self.counts["dropped_ring_full"], self.ring.dropped)
        self.active = False
        w, self.writer = self.writer, None
        if w is not None:
            try:
                w.close()
            except RecordingError as exc:
                self.counts["write_errors"] += 1
                self.error = str(exc)

    def stats(self) -> dict[str, Any]:
        """Counters for diagnostics and the summary."""
        w = self.writer
        return {**self.counts, "in_ring": len(self.ring), "error": self.error,
                "messages_flushed": w.messages_flushed if w is not None else 0,
                "file": str(w.path) if w is not None else ""}
