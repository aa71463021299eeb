"""Shared test set-up: keep every ROS process on loopback, in a DDS domain of its own."""

import os
import sys
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parent.parent

sys.path.insert(0, str(Path(__file__).resolve().parent))
from domains import claim_domain  # noqa: E402

# Forced, not setdefault: whatever the caller (or make) had, this test session gets a
# domain of its own, in 1..101 from its PID on, claimed machine-wide (test/domains.py).
# Set at import, before any test imports rclpy.
ROS_DOMAIN_ID = claim_domain(1 + os.getpid() % 101)
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ["ROS_DOMAIN_ID"] = str(ROS_DOMAIN_ID)
os.environ.pop("ROS_STATIC_PEERS", None)  # no unicast peers off loopback
# The venv is the ament prefix (message packages and ours live in <venv>/share).
_prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
if sys.prefix not in _prefixes:
    os.environ["AMENT_PREFIX_PATH"] = os.pathsep.join([sys.prefix, *_prefixes])


@pytest.fixture(scope="session")
def repo_root() -> Path:
    return REPO_ROOT


@pytest.fixture
def ros_env() -> dict:
    """A fresh env dict for subprocesses (tests may change it, e.g. their own ROS_DOMAIN_ID)."""
    env = dict(os.environ)
    env.update(
        ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
        ROS_DOMAIN_ID=str(ROS_DOMAIN_ID),
        AMENT_PREFIX_PATH=os.environ["AMENT_PREFIX_PATH"],
        PYTHONUNBUFFERED="1",
    )
    return env
