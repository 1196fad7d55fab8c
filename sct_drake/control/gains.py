"""Default gains scaled from the robot: its effort limits, its lengths and its inertia.

A gain the scenario's ``control.impedance`` or ``control.hand`` block leaves ``None`` is derived here
once, when a controller is built, from the controller's robot-only plant; the reference ratios keep
the EDAN-like arm's measured gains. Entry points: :func:`impedance_gains_for` (Cartesian impedance)
and :func:`finger_gains_for` (the fingers' PD and settle test). The formulas: docs/design-notes.md.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from pydrake.multibody.tree import PrismaticJoint

from sct_drake.scene.actuators import actuator_effort_limit
from sct_drake.scene.plant import SceneHandles
from sct_drake.scene.settings import HandGains, ImpedanceGains

#: The EE error (m, rad) at which the Cartesian spring alone reaches the weakest joint's effort limit.
REFERENCE_ERROR_M = 0.16
REFERENCE_ERROR_RAD = 1.0
#: The posture error (rad) at which the null-space spring reaches the weakest joint's effort limit.
POSTURE_REFERENCE_ERROR_RAD = 5.0
#: The damping ratio of the null-space posture task on the mean joint inertia.
POSTURE_DAMPING_RATIO = 0.37
#: The fingers' PD torque at the full open-to-closed error, in units of the strongest squeeze.
FULL_SCALE_SQUEEZE_RATIO = 1.875
FINGER_DAMPING_RATIO = 0.635
#: Largest ``omega * control_period`` of the digital finger PD.
MAX_DISCRETE_FREQUENCY = 0.5
SETTLED_SPEED_PER_SPAN = 0.04
AT_TARGET_PER_SPAN = 0.016


def chain_lengths(control: SceneHandles) -> np.ndarray:
    """Per arm joint, the stretched chain's length from its origin to the tool centre point."""
    plant = control.plant
    context = plant.CreateDefaultContext()
    points = [joint.frame_on_child().CalcPoseInWorld(context).translation() for joint in control.arm_joints]
    points.append(control.end_effector_frame.CalcPoseInWorld(context).translation())
    segments = np.linalg.norm(np.diff(np.array(points), axis=0), axis=1)
    return np.cumsum(segments[::-1])[::-1]


def mean_arm_inertia(control: SceneHandles) -> float:
    """The mean diagonal of the arm's mass matrix at the centre of its joint box (kg m^2)."""
    plant = control.plant
    context = plant.CreateDefaultContext()
    lower, upper = control.arm_position_limits()
    with np.errstate(invalid="ignore"):  # a continuous joint: inf - inf, at 0 instead
        centre = np.where(np.isfinite(lower + upper), 0.5 * (lower + upper), 0.0)
    control.set_arm_positions(context, centre)
    return float(np.mean(np.diag(plant.CalcMassMatrix(context))[control.arm_velocity_indices]))


def impedance_gains_for(control: SceneHandles, gains: ImpedanceGains | None = None) -> ImpedanceGains:
    """``gains`` with every ``None`` field derived from the robot (docs/design-notes.md)."""
    gains = gains or ImpedanceGains()
    efforts = control.arm_effort_limits()
    derived = {}
    if gains.translational_stiffness is None:
        derived["translational_stiffness"] = float(np.min(efforts / np.maximum(chain_lengths(control), 1e-3))) / REFERENCE_ERROR_M
    if gains.rotational_stiffness is None:
        derived["rotational_stiffness"] = float(np.min(efforts)) / REFERENCE_ERROR_RAD
    null_stiffness = gains.null_space_stiffness
    if null_stiffness is None:
        null_stiffness = derived["null_space_stiffness"] = float(np.min(efforts)) / POSTURE_REFERENCE_ERROR_RAD
    null_damping = 2.0 * POSTURE_DAMPING_RATIO * float(np.sqrt(null_stiffness * mean_arm_inertia(control)))
    if gains.null_space_damping is None:
        derived["null_space_damping"] = null_damping
    if gains.joint_damping is None:
        derived["joint_damping"] = 0.5 * (null_damping if gains.null_space_damping is None else gains.null_space_damping)
    return dataclasses.replace(gains, **derived)


#: A hand joint whose open and closed positions differ by no more than this (rad or m) is held still.
HELD_SPAN = 1e-12


def held_still(opened, closed) -> np.ndarray:
    """Which hand joints are held still (``hand_open`` equal to ``hand_closed``, a distal phalanx
    kept straight, say): the one rule of the finger gains' settle test and the grasp criterion."""
    return np.abs(np.asarray(closed, dtype=float) - np.asarray(opened, dtype=float)) <= HELD_SPAN


@dataclass
class FingerGains:
    """The finger PD and settle test, one value per hand joint (the joint's units)."""

    stiffness: np.ndarray
    damping: np.ndarray
    settled_speed: np.ndarray
    at_target: np.ndarray


def finger_inertias(control: SceneHandles) -> np.ndarray:
    """Per hand joint, its joint-space inertia with the fingers that mimic it (kg or kg m^2)."""
    plant = control.plant
    M = np.diag(plant.CalcMassMatrix(plant.CreateDefaultContext()))
    inertia = M[control.hand_velocity_indices].copy()
    for mimic in control.hand_mimics:
        inertia[mimic.leader] += mimic.multiplier**2 * M[mimic.joint.velocity_start()]
    return inertia


def finger_gains_for(control: SceneHandles, gains: HandGains | None = None) -> FingerGains:
    """The per-finger gains: ``gains``' numbers where set, else derived (docs/design-notes.md)."""
    gains = gains or HandGains()
    robot = control.scenario.robot
    n = len(control.hand_joints)
    span = np.maximum(np.abs(np.array(robot.hand_closed, dtype=float) - np.array(robot.hand_open, dtype=float)), 1e-9)
    prismatic = np.array([isinstance(joint, PrismaticJoint) for joint in control.hand_joints], dtype=bool)
    squeeze = np.array(robot.hand_squeeze, dtype=float)
    efforts = np.array([actuator_effort_limit(control.plant, joint) for joint in control.hand_joints], dtype=float)
    scale = np.zeros(n)
    for kind in (True, False):
        same = prismatic == kind
        if same.any():
            scale[same] = np.max(squeeze[same]) if np.max(squeeze[same]) > 0 else np.max(efforts[same])
    inertia = finger_inertias(control) if n else np.zeros(0)
    if gains.finger_stiffness is None:
        stiffness = np.minimum(FULL_SCALE_SQUEEZE_RATIO * scale / span, inertia * (MAX_DISCRETE_FREQUENCY / gains.control_period) ** 2)
    else:
        stiffness = np.full(n, float(gains.finger_stiffness))
    if gains.finger_damping is None:
        damping = 2.0 * FINGER_DAMPING_RATIO * np.sqrt(stiffness * inertia)
    else:
        damping = np.full(n, float(gains.finger_damping))
    # A joint held still (hand_open == hand_closed, a distal phalanx kept straight) is judged by
    # the travel of the hand's joints of its kind: a zero span would never let the hand settle.
    still = held_still(robot.hand_open, robot.hand_closed)
    judged = span.copy()
    for kind in (True, False):
        held = (prismatic == kind) & still
        if held.any():
            judged[held] = float(np.max(span[prismatic == kind]))  # span: the travel, at least 1e-9
    settled = SETTLED_SPEED_PER_SPAN * judged if gains.settled_speed is None else np.full(n, float(gains.settled_speed))
    at_target = AT_TARGET_PER_SPAN * judged if gains.at_target_rad is None else np.full(n, float(gains.at_target_rad))
    return FingerGains(stiffness, damping, settled, at_target)
