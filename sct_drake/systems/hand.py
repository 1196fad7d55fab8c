"""The three-fingered hand's controller.

Grasps are held by friction contact, not by a weld: the fingers close under a torque-limited PD
toward ``hand_closed`` and, blocked by the object, keep squeezing it with their saturated torque;
the object is then carried by friction forces of the simulated contact. A weld switched on at
closure would hold any object, feasible grasp or not, and hide the failures the experiments
measure; friction keeps the ground truth physical.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, Context, LeafSystem

from sct_drake.scene import SceneHandles

#: PD gains of the finger joints (Nm/rad, Nm s/rad); the squeeze torque limits are the
#: scenario's ``robot.hand_squeeze``.
FINGER_STIFFNESS = 6.0
FINGER_DAMPING = 0.15
#: The hand is settled when every finger moves slower than this (rad/s) ...
SETTLED_SPEED = 0.05
#: ... or sits within this of its target (rad; a hand closing on nothing) ...
AT_TARGET_RAD = 0.02
#: ... for this long (s).
SETTLE_TIME = 0.3
PERIOD = 0.01
#: The finger PD is digital: torques computed every CONTROL_PERIOD and held in between.
CONTROL_PERIOD = 0.004

HAND_MOVING = 0
HAND_OPEN = 1
HAND_CLOSED = 2


class HandController(LeafSystem):
    """Opens and closes the fingers on command; reports when the hand has settled.

    ``hand_command``: 0 open, 1 closed. ``finger_torques``: one per hand joint, in the order of
    the scenario's ``hand_joints``, with gravity compensation of the fingers. ``hand_state``:
    :data:`HAND_MOVING`, :data:`HAND_OPEN` or :data:`HAND_CLOSED` (settled on the latest command
    for :data:`SETTLE_TIME`: every finger still, or at its target); on an object the closed hand
    settles before its target positions.

    .. pydrake_system::

        name: HandController
        input_ports:
        - hand_command
        - robot_state
        output_ports:
        - finger_torques
        - hand_state
    """

    def __init__(self, control: SceneHandles):
        super().__init__()
        plant = control.plant
        self._plant = plant
        self._plant_context = plant.CreateDefaultContext()
        self._nq = plant.num_positions()
        self._hand_q = control.hand_position_indices
        self._hand_v = control.hand_velocity_indices
        self._open = np.array(control.scenario.robot.hand_open)
        self._closed = np.array(control.scenario.robot.hand_closed)
        self._squeeze = np.array(control.scenario.robot.hand_squeeze)
        self._command_port = self.DeclareVectorInputPort("hand_command", 1)
        self._state_port = self.DeclareVectorInputPort("robot_state", plant.num_positions() + plant.num_velocities())
        # discrete state: [latest command, time settled on it, reported hand state]
        self._settle_index = self.DeclareDiscreteState(np.array([0.0, 0.0, HAND_MOVING]))
        self._torque_index = self.DeclareDiscreteState(len(self._hand_q))
        self.DeclareVectorOutputPort("finger_torques", len(self._hand_q), self._calc_torques, prerequisites_of_calc={self.discrete_state_ticket(self._torque_index)})
        self.DeclarePeriodicDiscreteUpdateEvent(CONTROL_PERIOD, 0.0, self._update_torques)
        self.DeclareVectorOutputPort("hand_state", 1, self._calc_hand_state, prerequisites_of_calc={self.discrete_state_ticket(self._settle_index)})
        self.DeclarePeriodicDiscreteUpdateEvent(PERIOD, 0.0, self._update)

    def targets(self, command: float) -> np.ndarray:
        return self._closed if command >= 0.5 else self._open

    def _calc_torques(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector(context.get_discrete_state(self._torque_index).get_value())

    def compute_torques(self, x: np.ndarray, command: float) -> np.ndarray:
        """Finger torques for robot state ``x`` and ``command``: gravity compensation plus the
        torque-limited PD toward the commanded positions."""
        q, v = x[: self._nq], x[self._nq:]
        self._plant.SetPositions(self._plant_context, q)
        gravity = -self._plant.CalcGravityGeneralizedForces(self._plant_context)[self._hand_v]
        tau = FINGER_STIFFNESS * (self.targets(command) - q[self._hand_q]) - FINGER_DAMPING * v[self._hand_v]
        return gravity + np.clip(tau, -self._squeeze, self._squeeze)

    def _update_torques(self, context: Context, discrete_state) -> None:
        torques = self.compute_torques(self._state_port.Eval(context), self._command_port.Eval(context)[0])
        discrete_state.get_mutable_vector(self._torque_index).SetFromVector(torques)

    def _calc_hand_state(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector([context.get_discrete_state(self._settle_index).get_value()[2]])

    def _update(self, context: Context, discrete_state) -> None:
        command = 1.0 if self._command_port.Eval(context)[0] >= 0.5 else 0.0
        latest, settled_for, _ = context.get_discrete_state(self._settle_index).get_value()
        x = self._state_port.Eval(context)
        v = x[self._nq:][self._hand_v]
        at_target = np.max(np.abs(x[: self._nq][self._hand_q] - self.targets(command))) < AT_TARGET_RAD
        if command != latest:
            settled_for = 0.0
        elif np.max(np.abs(v)) < SETTLED_SPEED or at_target:
            settled_for += PERIOD
        else:
            settled_for = 0.0
        reported = HAND_MOVING
        if settled_for >= SETTLE_TIME - 1e-9:
            reported = HAND_CLOSED if command else HAND_OPEN
        discrete_state.get_mutable_vector(self._settle_index).SetFromVector([command, settled_for, reported])
