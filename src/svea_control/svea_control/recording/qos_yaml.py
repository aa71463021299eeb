"""Offered QoS profiles in rosbag2's metadata YAML (format version 9: policy names
as lower-case strings, durations as sec/nsec)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

INFINITE_NS = 9_223_372_036_854_775_807


@dataclass(frozen=True)
class OfferedQos:
    """One publisher's QoS, in plain values (names as rclpy spells its enums)."""

    history: str = "keep_last"
    depth: int = 10
    reliability: str = "reliable"
    durability: str = "volatile"
    liveliness: str = "automatic"
    deadline_ns: int = INFINITE_NS
    lifespan_ns: int = INFINITE_NS
    liveliness_lease_duration_ns: int = INFINITE_NS
    avoid_ros_namespace_conventions: bool = False


def _duration(ns: int) -> str:
    ns = INFINITE_NS if ns < 0 or ns >= INFINITE_NS else int(ns)
    return f"{{sec: {ns // 1_000_000_000}, nsec: {ns % 1_000_000_000}}}"


def offered_qos_yaml(profiles: Sequence[OfferedQos]) -> str:
    """The ``offered_qos_profiles`` string of an MCAP channel (empty list: ``[]``)."""
    if not profiles:
        return "[]"
    out = []
    for p in profiles:
        out.append(
            f"- history: {p.history.lower()}\n"
            f"  depth: {int(p.depth)}\n"
            f"  reliability: {p.reliability.lower()}\n"
            f"  durability: {p.durability.lower()}\n"
            f"  deadline: {_duration(p.deadline_ns)}\n"
            f"  lifespan: {_duration(p.lifespan_ns)}\n"
            f"  liveliness: {p.liveliness.lower()}\n"
            f"  liveliness_lease_duration: {_duration(p.liveliness_lease_duration_ns)}\n"
            f"  avoid_ros_namespace_conventions: {'true' if p.avoid_ros_namespace_conventions else 'false'}")
    return "\n".join(out) + "\n"
