"""A model's parser warnings are said once per process, however often the model is parsed."""

import logging

from pydrake.multibody.plant import MultibodyPlant

from sct_drake.scene.parser_warnings import OncePerMessage, say_once
from sct_drake.scene.plant import make_parser


def _record(message: str) -> logging.LogRecord:
    return logging.LogRecord("drake", logging.WARNING, __file__, 0, message, None, None)


def test_a_parser_warning_passes_once_and_other_records_always():
    once = OncePerMessage()
    warning = "/cache/arm.urdf:12: warning: The tag 'verbose' found as a child of 'collision' is currently unsupported"
    other = "/cache/arm.urdf:30: warning: The tag 'calibration' found as a child of 'joint' is currently unsupported"
    assert once.filter(_record(warning)) and not once.filter(_record(warning))
    assert once.filter(_record(other))  # another line of the file is news
    assert once.filter(_record("Allocating contexts")) and once.filter(_record("Allocating contexts"))  # not a parser's


def test_say_once_installs_one_filter_however_often_it_is_called():
    logger = logging.getLogger("sct_drake.test_parser_warnings")
    first = say_once(logger)
    assert say_once(logger) is first and sum(isinstance(f, OncePerMessage) for f in logger.filters) == 1
    logger.removeFilter(first)


INERTIA = '<inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>'
URDF = f"""<robot name="noisy">
  <link name="base">{INERTIA}</link>
  <link name="arm">{INERTIA}</link>
  <joint name="j" type="revolute"><parent link="base"/><child link="arm"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/><calibration rising="0.0"/></joint>
</robot>"""


def test_parsing_a_model_twice_says_its_unsupported_tag_once(tmp_path, caplog):
    path = tmp_path / "noisy.urdf"
    path.write_text(URDF)
    with caplog.at_level(logging.WARNING, logger="drake"):
        for _ in range(3):
            plant = MultibodyPlant(0.0)
            parser = make_parser(plant)
            parser.AddModels(str(path))
    said = [r.getMessage() for r in caplog.records if "calibration" in r.getMessage()]
    assert len(said) == 1 and str(path) in said[0]
