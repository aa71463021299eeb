"""Rigid-body link dynamics of (3) from a URDF, through Pinocchio.

    M(q) qddot + C(q, qdot) qdot + tau_g(q) = tau                                  (3)

with tau the sum of the torques on the links (tau_j + tau_ext + the environment - the
link friction).  :class:`RigidBodyModel` gives M(q) (``crba``), C(q, qdot) qdot
(``nonLinearEffects`` - tau_g), tau_g(q) (``computeGeneralizedGravity``), its Jacobian
d tau_g / dq (``computeGeneralizedGravityDerivatives``) and the forward dynamics
(``aba``), in svea's joint order (the system's ``joint_names``), whatever order Pinocchio's
tree puts them in.

Gravity is ``g`` along the URDF world's -z (the ROS convention, REP 103); ``g = 0`` is an
arm in the horizontal plane or in space.  Pinocchio (PyPI ``pin``) is imported when a
model is built, so a decoupled system never loads it.
"""

from __future__ import annotations

import math
from functools import lru_cache
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from .params import ConfigError

#: central-difference step [rad] along qdot for the second derivative of tau_g
#: (:meth:`RigidBodyModel.tau_g_ddot`): the truncation error goes as the step squared,
#: the rounding error as 1e-16 / step; at 1e-4 both are below 1e-7 of |tau_g|''
SECOND_DERIVATIVE_STEP = 1e-4


def _pinocchio() -> Any:
    try:
        import pinocchio
    except ImportError as exc:  # pragma: no cover - the pinned requirements have it
        raise ConfigError("robot_description", f"the rigid-body model needs Pinocchio (PyPI: pin): {exc}") from None
    return pinocchio


class RigidBodyModel:
    """The link side of (3) for the joints ``joint_names`` of the URDF at ``urdf``.

    Every joint of the tree that moves must be one of ``joint_names`` and have one
    coordinate (revolute or prismatic; a continuous joint has two in Pinocchio: give it
    limits).  Not thread-safe: each instance owns one Pinocchio ``Data``.
    """

    def __init__(self, urdf: str | Path, joint_names: Sequence[str], g: float = 9.81) -> None:
        pin = _pinocchio()
        self._pin = pin
        self.urdf = Path(urdf)
        self.joint_names = tuple(joint_names)
        self.g = float(g)
        try:
            model = pin.buildModelFromUrdf(str(self.urdf))
        except (RuntimeError, ValueError) as exc:
            raise ConfigError("robot_description", f"{self.urdf.name}: Pinocchio cannot build a model: {exc}") from None
        moving = [model.names[i] for i in range(1, model.njoints)]
        for i in range(1, model.njoints):
            jm = model.joints[i]
            if jm.nq != 1 or jm.nv != 1:
                raise ConfigError("robot_description", f"{self.urdf.name}: joint {model.names[i]!r} has {jm.nq} "
                                                       f"coordinates; svea's joints have one (revolute or prismatic; "
                                                       f"a continuous joint needs limits)")
        missing = [nm for nm in self.joint_names if nm not in moving]
        extra = [nm for nm in moving if nm not in self.joint_names]
        if missing or extra:
            raise ConfigError("robot_description", f"{self.urdf.name}: the model's moving joints {moving} are not "
                                                   f"the system's {list(self.joint_names)}")
        model.gravity.linear = np.array([0.0, 0.0, -self.g])
        self.model, self.data = model, model.createData()
        self.n = len(self.joint_names)
        #: svea joint i is Pinocchio coordinate idx[i]
        self.idx = np.array([model.joints[model.getJointId(nm)].idx_v for nm in self.joint_names])
        self._identity = bool(np.array_equal(self.idx, np.arange(self.n)))
        self._shape = (self.n,)

    # -- ordering --------------------------------------------------------------------------
    def _in(self, x: Any) -> np.ndarray:
        """svea order -> Pinocchio order, a float64 vector."""
        if self._identity and type(x) is np.ndarray and x.dtype == np.float64 and x.shape == self._shape:
            return x   # the common case: a state row, passed as it is
        a = np.asarray(x, dtype=float).reshape(self.n)
        if self._identity:
            return a
        out = np.empty(self.n)
        out[self.idx] = a
        return out

    def _out(self, v: np.ndarray) -> np.ndarray:
        return np.array(v) if self._identity else v[self.idx]

    def _out_mat(self, m: np.ndarray) -> np.ndarray:
        return np.array(m) if self._identity else m[np.ix_(self.idx, self.idx)]

    # -- (3) ------------------------------------------------------------------------------------
    def mass_matrix(self, q: Any) -> np.ndarray:
        """M(q), symmetric (``crba`` fills the upper triangle)."""
        M = self._pin.crba(self.model, self.data, self._in(q))
        M = np.triu(M) + np.triu(M, 1).T
        return self._out_mat(M)

    def tau_g(self, q: Any) -> np.ndarray:
        """tau_g(q), the generalised gravity torque: what holds the arm still at q."""
        return self._out(self._pin.computeGeneralizedGravity(self.model, self.data, self._in(q)))

    def coriolis(self, q: Any, qdot: Any) -> np.ndarray:
        """C(q, qdot) qdot, the Coriolis and centrifugal torques."""
        qp = self._in(q)
        h = self._pin.nonLinearEffects(self.model, self.data, qp, self._in(qdot))
        return self._out(h - self._pin.computeGeneralizedGravity(self.model, self.data, qp))

    def forward_dynamics(self, q: Any, qdot: Any, tau: Any) -> np.ndarray:
        """qddot = M(q)^-1 (tau - C(q, qdot) qdot - tau_g(q)) of (3) (``aba``)."""
        return self._out(self._pin.aba(self.model, self.data, self._in(q), self._in(qdot), self._in(tau)))

    def forward_dynamics_raw(self) -> Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]:
        """:meth:`forward_dynamics` for float64 vectors in svea's order, with the least
        overhead (an integrator's inner loop): the result may be Pinocchio's own buffer,
        valid until the next call on this model."""
        if not self._identity:
            return self.forward_dynamics
        aba, model, data = self._pin.aba, self.model, self.data
        return lambda q, qdot, tau: aba(model, data, q, qdot, tau)

    def dtau_g_dq(self, q: Any) -> np.ndarray:
        """The Jacobian d tau_g / dq (analytic, Pinocchio's derivatives)."""
        return self._out_mat(self._pin.computeGeneralizedGravityDerivatives(self.model, self.data, self._in(q)))

    def tau_g_dot(self, q: Any, qdot: Any) -> np.ndarray:
        """d/dt tau_g = (d tau_g / dq) qdot."""
        return self.dtau_g_dq(q) @ np.asarray(qdot, dtype=float).reshape(self.n)

    def tau_g_ddot(self, q: Any, qdot: Any, qddot: Any) -> np.ndarray:
        """d^2/dt^2 tau_g = (d tau_g / dq) qddot + (d/dt d tau_g / dq) qdot.

        The first term is analytic; the second, qdot^T (d^2 tau_g / dq^2) qdot, is a central
        difference of the analytic Jacobian along qdot (step :data:`SECOND_DERIVATIVE_STEP`
        rad; Pinocchio's Python API has no second derivative of tau_g).
        test_rigid_body.py holds it to the hand-derived second derivative of the planar arm."""
        q = np.asarray(q, dtype=float).reshape(self.n)
        qd = np.asarray(qdot, dtype=float).reshape(self.n)
        out = self.dtau_g_dq(q) @ np.asarray(qddot, dtype=float).reshape(self.n)
        s = float(np.sqrt(qd @ qd))
        if s > 0.0:
            u = qd / s
            h = SECOND_DERIVATIVE_STEP
            d2 = (self.dtau_g_dq(q + h * u) - self.dtau_g_dq(q - h * u)) @ u / (2.0 * h)
            out = out + (s * s) * d2
        return out

    def joint_inertia_bounds(self, samples: int = 2000, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """The smallest and largest M_jj(q) of each joint over its description's range of motion
        (the zero pose and ``samples`` poses drawn uniformly within the joint limits, a fixed
        ``seed``): the inertia joint j sees with the others held.  A joint without finite
        limits is drawn over one turn."""
        lo = np.array(self.model.lowerPositionLimit, dtype=float)
        hi = np.array(self.model.upperPositionLimit, dtype=float)
        bad = ~(np.isfinite(lo) & np.isfinite(hi) & (hi > lo))
        lo[bad], hi[bad] = -math.pi, math.pi
        rng = np.random.default_rng(seed)
        poses = np.vstack([np.zeros(self.n), rng.uniform(lo, hi, size=(int(samples), self.n))])
        d = np.array([np.diag(self._pin.crba(self.model, self.data, qp)) for qp in poses])   # Pinocchio order
        d = d[:, self.idx] if not self._identity else d
        return d.min(axis=0), d.max(axis=0)

    # -- energy -------------------------------------------------------------------------------
    def kinetic_energy(self, q: Any, qdot: Any) -> float:
        """1/2 qdot^T M(q) qdot [J]."""
        return float(self._pin.computeKineticEnergy(self.model, self.data, self._in(q), self._in(qdot)))

    def potential_energy(self, q: Any) -> float:
        """The links' gravity potential [J] (zero at the world origin's height): its
        gradient is tau_g(q)."""
        return float(self._pin.computePotentialEnergy(self.model, self.data, self._in(q)))


@lru_cache(maxsize=32)
def _cached(urdf: str, joint_names: tuple[str, ...], g: float) -> RigidBodyModel:
    return RigidBodyModel(urdf, joint_names, g)


def rigid_body_model(urdf: str | Path, joint_names: Sequence[str], g: float = 9.81) -> RigidBodyModel:
    """A new :class:`RigidBodyModel` (its own Data), the URDF parsed once per process."""
    proto = _cached(str(Path(urdf).resolve()), tuple(joint_names), float(g))
    m = object.__new__(RigidBodyModel)
    m.__dict__.update(proto.__dict__)
    m.data = proto.model.createData()
    return m
