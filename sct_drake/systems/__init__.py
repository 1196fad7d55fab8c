"""The runtime LeafSystems of the shared-control diagram, one per module, ports in each docstring.

Thin wrappers over the control laws (``sct_drake.control``); the state machine and the Automaton
depend on the :class:`~sct_drake.systems.planner.Planner` protocol, not on the planning package.
"""

from sct_drake.systems.actuation import RobotActuation
from sct_drake.systems.automaton import Automaton
from sct_drake.systems.hand import HandController
from sct_drake.systems.impedance import CartesianImpedanceController
from sct_drake.systems.interpolator import SlerpInterpolator
from sct_drake.systems.joystick import Joystick
from sct_drake.systems.joystick_sources import JoystickMixer, MeshcatGamepadJoystickSource, MeshcatKeyboardJoystickSource, ScriptedJoystickSource
from sct_drake.systems.planner import Planner, PlanOutcome
from sct_drake.systems.posture import JointPostureController
from sct_drake.systems.shared_control import MachineState, Mode, SharedControlStateMachine

__all__ = [
    "Automaton",
    "CartesianImpedanceController",
    "HandController",
    "JointPostureController",
    "Joystick",
    "JoystickMixer",
    "MachineState",
    "MeshcatGamepadJoystickSource",
    "MeshcatKeyboardJoystickSource",
    "Mode",
    "PlanOutcome",
    "Planner",
    "RobotActuation",
    "ScriptedJoystickSource",
    "SharedControlStateMachine",
    "SlerpInterpolator",
]
