"""The scenario description lives in the core (the nodes use it too); re-exported here."""

from svea_control.core.scenario import (Pulse, Scenario, Step, cycle_stamp_ns, load_scenario, scenario_from_dict,
                                        seconds_to_ns)

__all__ = ["Pulse", "Scenario", "Step", "cycle_stamp_ns", "load_scenario", "scenario_from_dict", "seconds_to_ns"]
