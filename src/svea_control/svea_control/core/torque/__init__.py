"""Inner joint-torque loops, one class per law, all with the same step interface."""

from __future__ import annotations

from ..gravity import GravityModel
from ..params import ActuatorParams, ConfigError, TorqueGains
from .base import TorqueController, TorqueLoopInput
from .sea_tc_df import SeaTcDf
from .sea_tc_vs import SeaTcVs
from .svea_tc_df import SveaTcDf
from .svea_tc_vs import SveaTcVs

CONTROLLERS: dict[str, type[TorqueController]] = {
    c.law: c for c in (SeaTcDf, SveaTcDf, SveaTcVs, SeaTcVs)
}


def make_torque_controller(actuator: ActuatorParams, gains: TorqueGains,
                           gravity: GravityModel | None = None) -> TorqueController:
    """Instantiate the controller class that ``gains.law`` names."""
    try:
        cls = CONTROLLERS[gains.law]
    except KeyError:
        raise ConfigError("torque.law", f"unknown law {gains.law!r}") from None
    return cls(actuator, gains, gravity)


__all__ = ["CONTROLLERS", "SeaTcDf", "SeaTcVs", "SveaTcDf", "SveaTcVs",
           "TorqueController", "TorqueLoopInput", "make_torque_controller"]
