"""The one-parameter-at-a-time ablation of a mismatch (experiments.table1.ablation)."""

import pytest

from sct_drake.experiments.table1.ablation import changed_trials, main, single_parameter
from sct_drake.scene.mismatch import LEVELS, PARAMETERS, is_none, parameters


@pytest.mark.parametrize("name", PARAMETERS)
def test_a_single_parameter_block_keeps_that_parameter_at_the_level_and_zeroes_the_rest(name):
    values = parameters(single_parameter("severe", name))
    assert values[name] == LEVELS["severe"][name]
    assert all(values[other] == 0 for other in PARAMETERS if other != name)
    assert not is_none(single_parameter("severe", name))


def test_changed_trials_are_those_whose_ground_truth_differs():
    nominal = {"a": {"failed": "True"}, "b": {"failed": "False"}, "c": {"failed": "True"}}
    mismatched = {"a": {"failed": "True"}, "b": {"failed": "True"}, "c": {"failed": "False"}, "d": {"failed": "True"}}
    assert changed_trials(nominal, mismatched) == ["b", "c"]


def test_a_folder_that_is_not_a_sweep_is_a_one_line_error(tmp_path, capsys):
    assert main([str(tmp_path), str(tmp_path)]) == 2
    assert "no trials.csv" in capsys.readouterr().err
