"""Fixtures for the node-graph integration tests (helpers in graph_util.py).

Every test gets a ROS domain of its own (``domain``), derived from the session's
ROS_DOMAIN_ID (set by test/conftest.py) plus a per-test offset, kept in 1..101
(Fast DDS on Linux); os.environ carries it while the test runs. The in-process
rclpy (``ros``) runs in a fresh Context initialised with that domain; node
processes (``procs``) run in the same domain on loopback and are ended by PID in
the fixture's finaliser, even when the test fails.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from graph_util import Procs, Ros, next_domain_id, release_domain


@pytest.fixture
def domain() -> int:
    """A ROS domain of this test's own; os.environ carries it while the test runs."""
    did = next_domain_id()
    keys = ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_STATIC_PEERS")
    old = {k: os.environ.get(k) for k in keys}
    os.environ["ROS_DOMAIN_ID"] = str(did)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ.pop("ROS_STATIC_PEERS", None)
    yield did
    for k, v in old.items():
        if v is None:
            os.environ.pop(k, None)
        else:
            os.environ[k] = v
    release_domain(did)


@pytest.fixture
def procs(domain: int, tmp_path: Path):
    """Node processes of this test; whatever still runs at the end gets SIGINT, then SIGKILL."""
    pr = Procs(domain, tmp_path)
    yield pr
    pr.cleanup()


@pytest.fixture
def ros(domain: int):
    """A test node in a fresh rclpy Context on this test's domain."""
    r = Ros(domain)
    yield r
    r.close()
