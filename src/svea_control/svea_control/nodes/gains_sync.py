"""Keeping track of the peer controller's gains for the passivity guard.

The condition couples K_p, K_d (impedance node) with the torque-loop gains
(torque node).  Each node owns its own gains and learns the peer's:

1. at start from the shared controller file (both nodes load the same one),
2. then from the peer's ``/parameter_events`` (published by every rclpy node
   whenever a parameter is set), so every accepted change on one side is known
   on the other before the next change is validated there.

A change is validated with the node's candidate gains and the peer's latest known
gains.  Two changes made at the same instant on both nodes are each validated
against the other's old values; if their combination violates the condition,
both nodes see it in the next parameter event and report it on /diagnostics
(level ERROR, ``combined_condition_violated``).
"""

from __future__ import annotations

from typing import Any, Callable

from rcl_interfaces.msg import ParameterEvent, ParameterType
from rclpy.node import Node

from ..core.config import TORQUE_PARAM_KEYS

_VALUE_FIELDS = {
    ParameterType.PARAMETER_BOOL: "bool_value",
    ParameterType.PARAMETER_INTEGER: "integer_value",
    ParameterType.PARAMETER_DOUBLE: "double_value",
    ParameterType.PARAMETER_STRING: "string_value",
    ParameterType.PARAMETER_DOUBLE_ARRAY: "double_array_value",
    ParameterType.PARAMETER_INTEGER_ARRAY: "integer_array_value",
    ParameterType.PARAMETER_BOOL_ARRAY: "bool_array_value",
    ParameterType.PARAMETER_STRING_ARRAY: "string_array_value",
}

IMPEDANCE_PARAM_KEYS = ("stiffness", "damping")


def _value(p: Any) -> Any:
    f = _VALUE_FIELDS.get(p.value.type)
    if f is None:
        return None
    v = getattr(p.value, f)
    return list(v) if f.endswith("array_value") else v


class PeerGains:
    """Latest known values of the peer's gain parameters.

    :param node: the node that listens.
    :param peer: fully qualified name of the peer node.
    :param keys: the peer parameters that matter.
    :param initial: their values before any event (from the shared config).
    :param on_change: called with the updated dict after each relevant event.
    """

    def __init__(self, node: Node, peer: str, keys: tuple[str, ...], initial: dict[str, Any],
                 on_change: Callable[[dict[str, Any]], None] | None = None) -> None:
        self.peer = peer
        self.keys = keys
        self.values: dict[str, Any] = dict(initial)
        self.events = 0
        self._on_change = on_change
        node.create_subscription(ParameterEvent, "/parameter_events", self._on_event, 100)

    def _on_event(self, ev: ParameterEvent) -> None:
        if ev.node != self.peer:
            return
        changed = False
        for p in list(ev.new_parameters) + list(ev.changed_parameters):
            if p.name in self.keys:
                v = _value(p)
                if v is not None:
                    self.values[p.name] = v
                    changed = True
        if changed:
            self.events += 1
            if self._on_change is not None:
                self._on_change(dict(self.values))


__all__ = ["IMPEDANCE_PARAM_KEYS", "TORQUE_PARAM_KEYS", "PeerGains"]
