"""The simulated driver on its own: the scenario's plant behind its LCM driver's messages, as
``sct-drake sim-driver`` runs it for a controller in another process (``sct-drake run``)."""

from __future__ import annotations

from dataclasses import dataclass

from pydrake.geometry import Meshcat
from pydrake.lcm import DrakeLcm
from pydrake.systems.framework import Diagram, DiagramBuilder

from sct_drake.control.gains import impedance_gains_for
from sct_drake.planning.ik import resolve_start_pose
from sct_drake.scene.drivers import IiwaLcm, JacoLcm, TorqueLcm, is_lcm, is_velocity
from sct_drake.scene.paths import ScenarioError
from sct_drake.scene.plant import SceneHandles, add_scene, make_control_plant
from sct_drake.scene.scenario import Scenario
from sct_drake.station.diagram import add_obstacle_driver, add_visualization
from sct_drake.station.jaco_sim_driver import JacoDriverLoop, add_jaco_sim_driver
from sct_drake.station.lcm_driver import DriverWatchdog, add_lcm_interface, add_sim_driver
from sct_drake.station.lcm_iiwa import add_iiwa_sim_driver


@dataclass
class SimDriverDiagram:
    """What :func:`MakeSimDriverDiagram` built."""

    diagram: Diagram
    handles: SceneHandles
    watchdog: DriverWatchdog | JacoDriverLoop
    lcm: DrakeLcm
    driver: TorqueLcm | JacoLcm


def MakeSimDriverDiagram(
    scenario: Scenario, meshcat: Meshcat | None = None, *, lcm_url: str | None = None, lcm: DrakeLcm | None = None
) -> SimDriverDiagram:
    """The plant of ``scenario`` behind its driver's messages (``scenario.driver``; ``!TorqueLcm {}``
    where it names none) on ``lcm_url`` (default the driver's) or the bus ``lcm``, drawn in
    ``meshcat`` if given."""
    scenario = resolve_start_pose(scenario)
    driver = scenario.driver if is_lcm(scenario.driver) else TorqueLcm()
    if lcm_url is not None:
        driver = type(driver)(**{**driver.__dict__, "lcm_url": lcm_url})
    if not driver.lcm_url:
        raise ScenarioError(f"{scenario.source}: field 'driver.lcm_url' is empty")
    builder = DiagramBuilder()
    handles, scene_graph = add_scene(builder, scenario)
    lcm = add_lcm_interface(builder, driver.lcm_url, lcm)
    if is_velocity(driver):  # a Kinova: its joint-velocity loop
        watchdog = add_jaco_sim_driver(builder, driver, lcm, handles)
    else:
        damping = impedance_gains_for(make_control_plant(scenario), scenario.control.impedance).joint_damping
        add_driver = add_iiwa_sim_driver if isinstance(driver, IiwaLcm) else add_sim_driver
        watchdog = add_driver(builder, driver, lcm, handles, joint_damping=damping)
    add_obstacle_driver(builder, handles)
    builder.ExportOutput(handles.plant.get_state_output_port(), "plant_state")
    builder.ExportOutput(watchdog.GetOutputPort("summary"), "driver")
    if meshcat is not None:
        add_visualization(builder, scene_graph, meshcat)
    diagram = builder.Build()
    diagram.set_name("sim_driver")
    return SimDriverDiagram(diagram, handles, watchdog, lcm, driver)
