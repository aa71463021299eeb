"""Lifecycle (managed-node) helpers shared by the svea nodes.

Every joint and controller node is an ``rclpy.lifecycle.LifecycleNode``: its
transitions are the services ``~/change_state`` and ``~/get_state`` that
``ros2 lifecycle set`` calls.  What each transition does is the node's own
(its module docstring says); the rules common to all:

* ``autostart: true`` (the default for a node started on its own): the node
  configures and activates itself at start-up;
  ``false``: it waits in *unconfigured* for a manager (``svea-bringup``,
  ``control_node`` or ``ros2 lifecycle set``);
* only an *active* node moves the joint; *inactive* means safe torque off;
* a transition that fails leaves the node where it was, with the reason logged;
  an error in a callback ends in the safe state (rclpy's *ErrorProcessing*, then
  *unconfigured*).
"""

from __future__ import annotations

from typing import Any

from rclpy.lifecycle import LifecycleNode, LifecycleNodeMixin, TransitionCallbackReturn

from .schema import Param, Service

SUCCESS = TransitionCallbackReturn.SUCCESS
FAILURE = TransitionCallbackReturn.FAILURE


class ManagedNode(LifecycleNode):
    """A LifecycleNode whose ``~/change_state`` refuses a transition that does not exist
    from the current state (e.g. *activate* while *unconfigured*) with ``success: false``
    and a warning.  rclpy 7.1 raises instead, and the exception ends the executor: one
    wrong ``ros2 lifecycle set`` would kill the process."""

    def _LifecycleNodeMixin__on_change_state(self, req: Any, resp: Any) -> Any:
        try:
            return LifecycleNodeMixin._LifecycleNodeMixin__on_change_state(self, req, resp)
        except Exception as exc:  # noqa: BLE001 - rclpy raises RCLError for an unknown transition
            self.get_logger().warning(f"transition {req.transition.label or req.transition.id} refused in state "
                                      f"{lifecycle_state(self)}: {exc}")
            resp.success = False
            return resp


def lifecycle_state(node: LifecycleNode) -> str:
    """'unconfigured', 'inactive', 'active', 'finalized' (or a transition state)."""
    return node._state_machine.current_state[1]


AUTOSTART = Param("autostart", "bool", True, "configure and activate at start-up (false: wait in unconfigured "
                  "for the lifecycle services, e.g. from svea-bringup or `ros2 lifecycle set`)", read_only=True)

LIFECYCLE_SERVICES: tuple[Service, ...] = (
    Service("~/change_state", "lifecycle_msgs/srv/ChangeState", "a lifecycle transition (`ros2 lifecycle set`)"),
    Service("~/get_state", "lifecycle_msgs/srv/GetState", "the current lifecycle state"),
    Service("~/get_available_transitions", "lifecycle_msgs/srv/GetAvailableTransitions",
            "the transitions possible from the current state"),
)


class TransitionError(RuntimeError):
    """A transition the node drove itself (autostart) failed: the reason."""


def autostart(node: Any) -> None:
    """What ``autostart: true`` does: configure, then activate unless the node's
    ``AUTOSTART`` is 'configure' (the hardware node: it never enables the motor by itself)."""
    if getattr(node, "AUTOSTART", "activate") == "activate":
        bring_up(node)
        return
    node.transition_error = ""
    if node.trigger_configure() != SUCCESS:
        raise TransitionError(f"{node.get_name()}: configure failed: {node.transition_error}")


def bring_up(node: Any) -> None:
    """configure, then activate; raise :class:`TransitionError` with the node's reason
    (``node.transition_error``) when either fails."""
    for name, trig in (("configure", node.trigger_configure), ("activate", node.trigger_activate)):
        node.transition_error = ""
        ret = trig()
        if ret != SUCCESS:
            raise TransitionError(f"{node.get_name()}: {name} failed: {node.transition_error or ret}")
