"""What the rollout tests share: a scenario's planner at its default start, and the EE pose of a
rolled-out configuration."""

from sct_drake.planning.connect import Connector
from sct_drake.planning.model import PlanningModel
from sct_drake.scene.scenario import load_scenario


def at_default_start(name: str):
    """``(scenario, planning model, connector, q_full)``: the connector set to the scenario's
    default configuration."""
    scenario = load_scenario(name)
    model = PlanningModel(scenario)
    connector = Connector(model)
    q_full = model.plant.GetDefaultPositions()
    connector.set_configuration(q_full)
    return scenario, model, connector, q_full


def rolled_pose(rollout, q_arm, q_hand):
    """The EE pose on the rollout's control plant with the arm at ``q_arm``, the hand at ``q_hand``."""
    plant = rollout.control.plant
    context = plant.CreateDefaultContext()
    q = plant.GetDefaultPositions()
    q[rollout.control.arm_position_indices] = q_arm
    q[rollout.control.hand_position_indices] = q_hand
    plant.SetPositions(context, q)
    return rollout.control.end_effector_frame.CalcPoseInWorld(context)
