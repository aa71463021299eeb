"""The controllers' sampled guard takes the link inertia each joint sees: the system file's
plant.M, or for coupled links the smallest M_jj(q) of the robot description."""

from __future__ import annotations

import pytest

from svea_control.core import ConfigError


def test_the_controllers_guard_takes_each_joints_own_inertia():
    from svea_control.core.sampled import Link
    from svea_control.nodes.controller_base import ControllerContext, _link_inertia
    arm = _link_inertia(ControllerContext({"system_file": "planar2_svea"}))
    assert arm == pytest.approx([0.2917, 0.125], rel=1e-3)
    assert _link_inertia(ControllerContext({"system_file": "table2_svea"})) == [1.0]
    assert _link_inertia(ControllerContext({"system_file": "two_joint_svea"})) == [1.0, 1.0]
    link = Link(M=tuple(arm))
    assert link.inertia(1) == 0.125 and Link(M=2.0).inertia(1) == 2.0 and Link(M=(3.0,)).inertia(4) == 3.0
    with pytest.raises(ConfigError, match="2 link inertias, no value for joint 2"):
        link.inertia(2)
    with pytest.raises(ConfigError, match="finite and > 0"):
        Link(M=(1.0, 0.0))
