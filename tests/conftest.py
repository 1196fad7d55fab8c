import pytest

from sct_drake.scene.scenario import available_scenarios, load_scenario
from sct_drake.planning.model import PlanningModel

SCENARIOS = available_scenarios()


@pytest.fixture(scope="session")
def planning_models():
    """One planning model per scenario, built once for the session (they are read-only here)."""
    cache = {}

    def get(name):
        if name not in cache:
            cache[name] = PlanningModel(load_scenario(name))
        return cache[name]

    return get
