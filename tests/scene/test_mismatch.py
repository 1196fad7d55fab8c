"""The scenario's mismatch block (sct_drake.scene.mismatch): parsing, bad input, levels and
overrides, reproducible draws, and a world that is the scenario itself at level none."""

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from sct_drake.scene.mismatch import LEVELS, PARAMETERS, SOURCES, Mismatch, is_none, load_mismatch, object_errors, parameters, world_scenario
from sct_drake.scene.paths import DIAGRAMS_DIR, ScenarioError
from sct_drake.scene.scenario import load_scenario, load_scenario_from_string, replace

DRAWER_V = (Path(DIAGRAMS_DIR) / "drawer_v.yaml").read_text()


def test_every_level_gives_every_parameter_and_each_has_a_source():
    for level in LEVELS.values():
        assert set(level) == set(PARAMETERS)
    assert set(SOURCES) == set(PARAMETERS)
    assert all(value == 0 for value in LEVELS["none"].values())
    assert all(LEVELS["severe"][name] >= LEVELS["moderate"][name] > 0 for name in PARAMETERS)


def test_a_scenario_block_names_a_level_and_overrides_its_parameters():
    scenario = load_scenario_from_string(DRAWER_V + "\nmismatch: {level: moderate, seed: 4, coulomb_friction_nm: 1.0, delay_periods: 2}\n")
    values = parameters(scenario.mismatch)
    assert values["coulomb_friction_nm"] == 1.0 and values["delay_periods"] == 2
    assert values["mass_scale"] == LEVELS["moderate"]["mass_scale"]
    assert scenario.mismatch.seed == 4


def test_a_scenario_without_the_block_has_no_mismatch():
    assert is_none(load_scenario("drawer_v").mismatch)
    assert not is_none(Mismatch(level="none", mass_scale=0.1))


@pytest.mark.parametrize(
    "block, named",
    [
        ("{level: huge}", "mismatch.level"),
        ("{level: moderate, mass_scale: fast}", "mismatch.mass_scale"),
        ("{level: moderate, mass_scale: 2.0}", "mismatch.mass_scale"),
        ("{level: moderate, torque_noise_nm: -1}", "mismatch.torque_noise_nm"),
        ("{level: moderate, delay_periods: 1.5}", "mismatch.delay_periods"),
        ("moderate", "mismatch"),
    ],
)
def test_bad_blocks_are_one_line_errors_naming_the_field(block, named):
    with pytest.raises(ScenarioError) as error:
        load_scenario_from_string(DRAWER_V + f"\nmismatch: {block}\n", source="s.yaml")
    message = str(error.value)
    assert "\n" not in message and message.startswith("s.yaml") and f"'{named}" in message


def test_a_block_file_is_read_bare_or_under_mismatch_and_unknown_fields_are_named():
    assert load_mismatch("level: severe\nseed: 2\n", source="m.yaml").level == "severe"
    assert load_mismatch("mismatch: {level: moderate, mass_scale: 0.05}\n", source="m.yaml").mass_scale == 0.05
    with pytest.raises(ScenarioError, match="m.yaml: unknown field 'mismatch.mass'"):
        load_mismatch("level: severe\nmass: 0.2\n", source="m.yaml")


def test_draws_are_reproduced_by_the_seed_and_change_with_it():
    base = load_scenario("mug_table")

    def draw(seed, level="moderate"):
        return object_errors(replace(base, mismatch=Mismatch(level=level, seed=seed)))

    a, b, c = draw(7), draw(7), draw(8)
    for name in a:
        np.testing.assert_array_equal(a[name][0], b[name][0])
        np.testing.assert_array_equal(a[name][1], b[name][1])
    assert any(not np.array_equal(a[name][0], c[name][0]) for name in a)
    # Common random numbers: severe is moderate's draw scaled (position error 10 mm vs 5 mm).
    severe = draw(7, "severe")
    ratio = LEVELS["severe"]["object_position_mm"] / LEVELS["moderate"]["object_position_mm"]
    height_ratio = LEVELS["severe"]["furniture_height_mm"] / LEVELS["moderate"]["furniture_height_mm"]
    np.testing.assert_allclose(severe["table"][0], height_ratio * a["table"][0], atol=1e-12)
    assert ratio == height_ratio  # the mug's error is its own (x, y) plus the table's height: both scale alike
    np.testing.assert_allclose(severe["mug"][0], ratio * a["mug"][0], atol=1e-12)


def test_a_free_object_moves_in_x_y_and_yaw_and_with_the_furniture_height():
    base = load_scenario("mug_table")
    errors = object_errors(replace(base, mismatch=Mismatch(level="severe", seed=3)))
    mug_dxyz, mug_drpy = errors["mug"]
    table_dxyz, table_drpy = errors["table"]
    assert mug_drpy[0] == mug_drpy[1] == 0.0 and mug_drpy[2] != 0.0
    assert mug_dxyz[2] == pytest.approx(table_dxyz[2]) and not np.any(table_dxyz[:2]) and not np.any(table_drpy)
    assert np.abs(mug_dxyz[:2]).max() <= LEVELS["severe"]["object_position_mm"] / 1000.0


def test_at_level_none_the_world_is_the_scenario_itself():
    base = load_scenario("mug_table")
    scenario = replace(base, mismatch=Mismatch(level="none", seed=5))
    assert world_scenario(scenario) is scenario
    moved = world_scenario(replace(base, mismatch=Mismatch(level="moderate", seed=5)))
    assert moved.object("mug").pose.xyz != base.object("mug").pose.xyz
    assert dataclasses.replace(moved.object("mug"), pose=base.object("mug").pose) == base.object("mug")
