"""The real-time runtime, ROS-free: one control cycle (``read -> update -> write``)
shared by the offline simulator, the plant and hardware nodes and the
controller nodes; the controller stages, the gain handover and the pacer.

Layer 1 of DESIGN.md beside :mod:`svea_control.core`: imports numpy and the core only.
"""

from .chain import ChainOutput, ControllerChain, same_impedance_signals
from .cycle import ControlCycle, CycleResult
from .front_end import SignalFrontEnd
from .handover import Handover
from .joint import JointInterface, JointReading
from .pacer import STALL_S, Pacer
from .stages import ExternalTauD, ImpedanceStage, SetpointSchedule, TorqueStage, Tuning

__all__ = ["STALL_S", "ChainOutput", "ControlCycle", "ExternalTauD", "ControllerChain", "CycleResult", "Handover",
           "ImpedanceStage", "JointInterface", "JointReading", "Pacer", "SetpointSchedule", "SignalFrontEnd",
           "TorqueStage", "Tuning", "same_impedance_signals"]
