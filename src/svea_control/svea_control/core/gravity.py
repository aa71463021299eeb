"""Gravity models tau_g(q) for the impedance law (6) and the feed-forward terms of
(10), (16) and (44), with the time derivatives those terms need: none, a pendulum per
joint, or the rigid-body model of the robot description (:class:`UrdfGravity`)."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Protocol

import numpy as np

from .params import ConfigError, GravityParams

if TYPE_CHECKING:
    from .rigid_body import RigidBodyModel


class GravityModel(Protocol):
    """tau_g and its first two time derivatives along a trajectory."""

    def tau_g(self, q: np.ndarray) -> np.ndarray: ...

    def tau_g_dot(self, q: np.ndarray, qdot: np.ndarray) -> np.ndarray: ...

    def tau_g_ddot(self, q: np.ndarray, qdot: np.ndarray, qddot: np.ndarray) -> np.ndarray: ...


class NoGravity:
    """tau_g = 0 (the gravity-free examples of Sec. V).  Returns one read-only zero
    array per shape (no allocation per cycle), and 0.0 for a float."""

    def __init__(self) -> None:
        self._zeros: dict[tuple[int, ...], np.ndarray] = {}

    def _z(self, q: np.ndarray) -> np.ndarray:
        if type(q) is float:
            return 0.0
        shape = q.shape if isinstance(q, np.ndarray) else np.shape(q)
        z = self._zeros.get(shape)
        if z is None:
            z = self._zeros[shape] = np.zeros(shape)
            z.flags.writeable = False
        return z

    def tau_g(self, q: np.ndarray) -> np.ndarray:
        return self._z(q)

    def tau_g_dot(self, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        return self._z(q)

    def tau_g_ddot(self, q: np.ndarray, qdot: np.ndarray, qddot: np.ndarray) -> np.ndarray:
        return self._z(q)


class PendulumGravity:
    """Per-joint pendulum tau_g = m*g*l*sin(q), q = 0 hanging down (a float q: one joint)."""

    def __init__(self, m: np.ndarray, l: np.ndarray, g: float = 9.81) -> None:
        self.mgl = np.asarray(m, dtype=float) * np.asarray(l, dtype=float) * float(g)
        self._mgl1 = float(self.mgl.reshape(-1)[0]) if self.mgl.size == 1 else float("nan")

    def tau_g(self, q: np.ndarray) -> np.ndarray:
        if type(q) is float:
            return self._mgl1 * math.sin(q)
        return self.mgl * np.sin(q)

    def tau_g_dot(self, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        if type(q) is float:
            return self._mgl1 * math.cos(q) * qdot
        return self.mgl * np.cos(q) * qdot

    def tau_g_ddot(self, q: np.ndarray, qdot: np.ndarray, qddot: np.ndarray) -> np.ndarray:
        if type(q) is float:
            return self._mgl1 * (math.cos(q) * qddot - math.sin(q) * qdot * qdot)
        return self.mgl * (np.cos(q) * qddot - np.sin(q) * qdot * qdot)


class UrdfGravity:
    """tau_g(q) of the coupled links (3), from the robot description's inertias
    (:class:`~svea_control.core.rigid_body.RigidBodyModel`); its derivatives along a
    trajectory as :meth:`RigidBodyModel.tau_g_dot` and :meth:`RigidBodyModel.tau_g_ddot`
    compute them.  A float q is one joint (a one-joint description)."""

    def __init__(self, model: "RigidBodyModel") -> None:
        self.model = model

    def tau_g(self, q: np.ndarray) -> np.ndarray:
        if type(q) is float:
            return float(self.model.tau_g(q)[0])
        return self.model.tau_g(q)

    def tau_g_dot(self, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        if type(q) is float:
            return float(self.model.tau_g_dot(q, qdot)[0])
        return self.model.tau_g_dot(q, qdot)

    def tau_g_ddot(self, q: np.ndarray, qdot: np.ndarray, qddot: np.ndarray) -> np.ndarray:
        if type(q) is float:
            return float(self.model.tau_g_ddot(q, qdot, qddot)[0])
        return self.model.tau_g_ddot(q, qdot, qddot)


def make_gravity(params: GravityParams) -> GravityModel:
    """Build the model a :class:`GravityParams` selects."""
    if params.model == "pendulum":
        return PendulumGravity(params.m, params.l, params.g)
    if params.model == "urdf":
        from .rigid_body import rigid_body_model
        if params.description is None:
            raise ConfigError("gravity.model", "urdf needs the system's robot_description")
        return UrdfGravity(rigid_body_model(params.description, params.joint_names, params.g))
    return NoGravity()
