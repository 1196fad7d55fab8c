import pytest

from sct_drake.planning.model import PlanningModel
from sct_drake.scene.scenario import available_scenarios, load_scenario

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


# Hypothesis: one profile for the suite (no per-example deadline: these machines are noisy).
from hypothesis import HealthCheck, settings  # noqa: E402

settings.register_profile("sct", deadline=None, suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("sct")
