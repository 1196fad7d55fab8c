"""Diagram builders.

``make_posture_hold_diagram`` is the simulation of a scenario with the robot held at its start
posture (the foundation's demo and model tests); the shared-control diagram is built on the
same scene.
"""

from __future__ import annotations

from dataclasses import dataclass

from pydrake.geometry import Meshcat, MeshcatVisualizer, MeshcatVisualizerParams, Role, SceneGraph
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from sct_drake.scenario import Scenario
from sct_drake.scene import SceneHandles, add_scene, make_control_plant
from sct_drake.systems.posture import JointPostureController


@dataclass
class BuiltDiagram:
    diagram: Diagram
    handles: SceneHandles
    scene_graph: SceneGraph
    visualizer: MeshcatVisualizer | None = None


def add_visualization(builder: DiagramBuilder, scene_graph: SceneGraph, meshcat: Meshcat) -> MeshcatVisualizer:
    """Illustration geometry (the virtual walls drawn translucent) and, hidden, the collision shapes."""
    visualizer = MeshcatVisualizer.AddToBuilder(
        builder, scene_graph, meshcat, MeshcatVisualizerParams(role=Role.kIllustration, prefix="illustration")
    )
    MeshcatVisualizer.AddToBuilder(
        builder, scene_graph, meshcat,
        MeshcatVisualizerParams(role=Role.kProximity, prefix="collision", visible_by_default=False),
    )
    return visualizer


def make_posture_hold_diagram(scenario: Scenario, meshcat: Meshcat | None = None) -> BuiltDiagram:
    builder = DiagramBuilder()
    handles, scene_graph = add_scene(builder, scenario)
    plant = handles.plant
    control = make_control_plant(scenario)
    controller = builder.AddNamedSystem("posture_controller", JointPostureController(control))
    desired = builder.AddNamedSystem(
        "desired_posture", ConstantVectorSource(plant.GetPositionsFromArray(handles.robot, plant.GetDefaultPositions()))
    )
    builder.Connect(plant.get_state_output_port(handles.robot), controller.GetInputPort("robot_state"))
    builder.Connect(desired.get_output_port(), controller.GetInputPort("desired_positions"))
    builder.Connect(controller.GetOutputPort("actuation"), plant.get_actuation_input_port(handles.robot))
    visualizer = add_visualization(builder, scene_graph, meshcat) if meshcat is not None else None
    diagram = builder.Build()
    diagram.set_name(f"posture_hold[{scenario.source}]")
    return BuiltDiagram(diagram=diagram, handles=handles, scene_graph=scene_graph, visualizer=visualizer)
