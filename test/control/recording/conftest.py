"""Serialized JointState messages for the recording tests (rclpy's serializer:
the same bytes a raw subscription hands the recorder)."""

from __future__ import annotations

import numpy as np
import pytest
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState

from svea_control.recording.writer import Topic

JS = "sensor_msgs/msg/JointState"


def joint_state_bytes(k: int, n: int = 1, names: list[str] | None = None, frame: str = "",
                      effort: bool = True) -> bytes:
    m = JointState()
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(k * 333_333, 1_000_000_000)
    m.header.frame_id = frame
    m.name = names if names is not None else [f"joint{i + 1}" for i in range(n)]
    m.position = [0.001 * k + i for i in range(n)]
    m.velocity = [-0.5 * k + i for i in range(n)]
    m.effort = [float(k % 7) - i for i in range(n)] if effort else []
    return serialize_message(m)


@pytest.fixture
def topics() -> list[Topic]:
    return [Topic("/svea/joint_states", JS, "[]"), Topic("/svea/tau_d", JS, "[]")]


@pytest.fixture
def js_bytes():
    return joint_state_bytes


@pytest.fixture
def stamps():
    return lambda k: np.int64(k) * 333_333
