"""Single-parameter tuning rules of Sec. V: (46) for the SEA, (47) for the SvEA."""

from __future__ import annotations

import numpy as np

from .params import ActuatorParams, ArrayLike, ConfigError, TorqueGains, as_joint_array, check_range


def gains_from_sigma(
    law: str,
    actuator: ActuatorParams,
    sigma: ArrayLike,
    *,
    P_w: ArrayLike | None = None,
    I_w: ArrayLike | None = None,
    load_comp: float = 1.0,
    gravity_ff: bool = True,
) -> TorqueGains:
    """Torque-loop gains for tuning parameter ``sigma`` > 0.

    * ``sea_tc_df`` (46): L_d = sigma^2/K_j, L_p = sigma^3/K_j, L_i = sigma^3/K_j.
    * ``svea_tc_df`` (47): L_p = sigma^2/D_j, L_i = sigma^3/D_j.
    * ``svea_tc_vs``: the servo gain P_w is given; L_p = sigma^2/(D_j P_w) and
      I_w = sigma P_w, so that (45) equals the (47)-tuned SvEA TC-DF loop.
    * ``sea_tc_vs`` (svea's own rule, not in the paper): P_w and I_w are given;
      L_p = 2 sigma/K_j, L_i = sigma^2/K_j, which with an ideal velocity servo places
      a double torque-loop pole at -sigma.
    """
    s = as_joint_array("torque.sigma", sigma, actuator.n)
    try:
        with np.errstate(over="ignore"):
            return _from_sigma(law, actuator, s, P_w, I_w, load_comp, gravity_ff)
    except ConfigError as exc:
        if not exc.name.startswith("torque.L_"):
            raise
        raise ConfigError("torque.sigma", f"{s.tolist()} gives {exc.name} that {exc.message}") from None


def _from_sigma(law: str, actuator: ActuatorParams, s: np.ndarray, P_w: ArrayLike | None, I_w: ArrayLike | None,
                load_comp: float, gravity_ff: bool) -> TorqueGains:
    n = actuator.n
    check_range("torque.sigma", s, gt=0.0)
    K_j, D_j = actuator.K_j, actuator.D_j
    kw = dict(load_comp=load_comp, gravity_ff=gravity_ff, sigma=s, n=n)
    if law in ("svea_tc_df", "svea_tc_vs"):
        zero = np.flatnonzero(D_j <= 0.0)
        if zero.size:
            raise ConfigError(f"actuator.D_j[{int(zero[0])}]",
                              f"{law} needs D_j > 0 (rule (47) divides by D_j); D_j = 0 is an SEA")
    if law == "sea_tc_df":
        return TorqueGains.create(law, L_d=s**2 / K_j, L_p=s**3 / K_j, L_i=s**3 / K_j, **kw)
    if law == "svea_tc_df":
        return TorqueGains.create(law, L_p=s**2 / D_j, L_i=s**3 / D_j, **kw)
    if law == "svea_tc_vs":
        if P_w is None:
            raise ConfigError("torque.P_w", "svea_tc_vs tuning from sigma needs the velocity servo gain P_w")
        pw = as_joint_array("torque.P_w", P_w, n)
        check_range("torque.P_w", pw, gt=0.0)
        return TorqueGains.create(law, L_p=s**2 / (D_j * pw), P_w=pw, I_w=s * pw, **kw)
    if law == "sea_tc_vs":
        if P_w is None or I_w is None:
            raise ConfigError("torque.P_w", "sea_tc_vs tuning from sigma needs the servo gains P_w and I_w")
        return TorqueGains.create(law, L_p=2.0 * s / K_j, L_i=s**2 / K_j, P_w=P_w, I_w=I_w, **kw)
    raise ConfigError("torque.law", f"unknown law {law!r}")
