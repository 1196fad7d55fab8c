"""A table of bad inputs over every subcommand: each exits with status 2 and one stderr line naming
the problem, never a traceback, never a hang, and before any work is done.

Most cases run ``sct_drake.cli.main`` in this process, with the heavy entry points (the
simulation, the demo, teleop, the bench, drawing sweep specs, planning, the posture hold,
building the diagram) replaced by a tripwire: a case that got past the checks fails loudly
instead of running for minutes. The cases of :data:`SUBPROCESS_CASES` run the real command in a
process of its own (real exit status, real stderr, Drake's own logging included), a few at a time.
Files (scenarios, joystick CSVs, sweep directories) are written to a temporary directory; a start
configuration 9.7 cm inside the virtual walls and one inside the wheelchair are made from
``diagrams/mug_table.yaml``. A Dask scheduler without workers runs in this process for the
scheduler cases. The cases of :data:`OUTPUT_CASES` run every subcommand's help with a stdout that
fails (a full disk, a closed pipe): one line, status 2, as for a bad input.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import csv
import errno
import io
import json
import os
import subprocess
import sys
import time

import pytest
from cli_helpers import closed_port, run_cli, silent_server

from sct_drake import cli
from sct_drake.scene.scenario import DIAGRAMS_DIR

MUG_TABLE = (DIAGRAMS_DIR / "mug_table.yaml").read_text()
MUG_START = "start_configuration: [-0.846, 0.847, 0.536, 0.106, 1.892, 0.12, -0.863, 1.438]"
MUG_XYZ = "xyz: [1.05, -0.42, 0.72]"
#: The mount joint turned toward the user: edan_link_3 96.8 mm inside the virtual walls.
START_IN_WALLS = "start_configuration: [0.227, 0.847, 0.536, 0.106, 1.892, 0.12, -0.863, 1.438]"
#: The wrist folded back into the wheelchair's base (with the virtual walls off): 136.0 mm deep.
START_IN_WHEELCHAIR = "start_configuration: [0.472, 1.581, 1.39, 0.144, 2.094, 0.417, -0.372, 1.316]"
MAX_SECONDS = 30.0


def mug(old: str, new: str, *, count: int = 1) -> str:
    """mug_table.yaml with ``old`` replaced by ``new``."""
    assert MUG_TABLE.count(old) == count, old
    return MUG_TABLE.replace(old, new)


#: Scenario files: name -> text (str) or bytes.
SCENARIOS = {
    "binary.yaml": bytes(range(256)) * 4,
    "utf16.yaml": MUG_TABLE.encode("utf-16"),
    "empty.yaml": "",
    "syntax.yaml": "robot: [unclosed\n",
    "list.yaml": "- robot\n- objects\n",
    "duplicate_key.yaml": mug("time_step: 0.004\n", "time_step: 0.004\n  time_step: 0.002\n"),
    "duplicate_robot_key.yaml": mug("  base_frame: edan_mount\n", "  base_frame: edan_mount\n  base_frame: edan_link_0\n"),
    "time_step_huge.yaml": mug("time_step: 0.004", "time_step: 1e300"),
    "time_step_zero.yaml": mug("time_step: 0.004", "time_step: 0"),
    "time_step_negative.yaml": mug("time_step: 0.004", "time_step: -0.004"),
    "time_step_nan.yaml": mug("time_step: 0.004", "time_step: .nan"),
    "time_step_coarse.yaml": mug("time_step: 0.004", "time_step: 0.06"),
    "time_step_text.yaml": mug("time_step: 0.004", "time_step: fast"),
    "contact_bogus.yaml": mug("time_step: 0.004\n", "time_step: 0.004\n  contact_model: bogus\n"),
    "time_step_top_level.yaml": mug("plant_config:\n  time_step: 0.004\n", "time_step: 0.004\n"),
    "plant_approximation_bogus.yaml": mug("time_step: 0.004\n", "time_step: 0.004\n  discrete_contact_approximation: fast\n"),
    "plant_penetration_zero.yaml": mug("time_step: 0.004\n", "time_step: 0.004\n  penetration_allowance: 0\n"),
    "joystick_unknown_tag.yaml": mug("time_step: 0.004\n", "time_step: 0.004\njoystick: !Wiimote {}\n"),
    "joystick_missing_file.yaml": mug("time_step: 0.004\n", "time_step: 0.004\njoystick: !RecordedJoystick {file: nowhere.csv}\n"),
    "joystick_file_and_samples.yaml": mug(
        "time_step: 0.004\n", "time_step: 0.004\njoystick: !RecordedJoystick {file: nowhere.csv, times: [0.0], axes: [[0, 0, 0]]}\n"
    ),
    "joystick_short_axes.yaml": mug("time_step: 0.004\n", "time_step: 0.004\njoystick: !RecordedJoystick {times: [0.0], axes: [[0, 0]]}\n"),
    "joystick_times_back.yaml": mug(
        "time_step: 0.004\n", "time_step: 0.004\njoystick: !RecordedJoystick {times: [0.5, 0.0], axes: [[0, 0, 0], [0, 0, 0]]}\n"
    ),
    "driver_bad_url.yaml": mug("time_step: 0.004\n", "time_step: 0.004\ndriver: !TorqueLcm {lcm_url: 'udpx://1'}\n"),
    "joystick_browser.yaml": mug("time_step: 0.004\n", "time_step: 0.004\njoystick: !BrowserJoystick {}\n"),
    "joystick_external.yaml": mug("time_step: 0.004\n", "time_step: 0.004\njoystick: !ExternalJoystick {}\n"),
    "joystick_no_input.yaml": mug("time_step: 0.004\n", "time_step: 0.004\njoystick: !BrowserJoystick {keyboard: false, gamepad: false}\n"),
    "squeeze_negative.yaml": mug("hand_squeeze: [4.0, 2.0, 2.0]", "hand_squeeze: [-4.0, 2.0, 2.0]"),
    "squeeze_short.yaml": mug("hand_squeeze: [4.0, 2.0, 2.0]", "hand_squeeze: [4.0, 2.0]"),
    "far_mug.yaml": mug(MUG_XYZ, "xyz: [1.0e6, -0.42, 0.72]"),
    "far_table.yaml": mug("xyz: [1.25, -0.45, 0.0]", "xyz: [1.25, -0.45, 1.0e300]"),
    "nan_mug.yaml": mug(MUG_XYZ, "xyz: [.nan, -0.42, 0.72]"),
    "two_numbers.yaml": mug(MUG_XYZ, "xyz: [1.05, -0.42]"),
    "inf_angle.yaml": mug(MUG_XYZ + ", rpy_deg: [0, 0, 0]", MUG_XYZ + ", rpy_deg: [0, .inf, 0]"),
    "start_short.yaml": mug(MUG_START, "start_configuration: [-0.846, 0.847, 0.536, 0.106, 1.892, 0.12, -0.863]"),
    "start_inf.yaml": mug(MUG_START, "start_configuration: [-0.846, 0.847, .inf, 0.106, 1.892, 0.12, -0.863, 1.438]"),
    "start_in_walls.yaml": mug(MUG_START, START_IN_WALLS),
    "start_in_wheelchair.yaml": mug("virtual_walls: true", "virtual_walls: false").replace(MUG_START, START_IN_WHEELCHAIR),
    "unknown_field.yaml": MUG_TABLE + "colour: red\n",
    "unknown_robot_field.yaml": mug("robot:\n", "robot:\n  colour: red\n"),
    "unknown_object_field.yaml": mug("    fixed: true\n", "    fixed: true\n    colour: red\n"),
    "unknown_class.yaml": mug("object_class: mug", "object_class: teapot"),
    "duplicate_id.yaml": mug("- id: mug", "- id: table"),
    "missing_model.yaml": mug("edan/edan.urdf", "edan/nope.urdf"),
    "other_package.yaml": mug("package://sct_drake_models/edan/edan.urdf", "package://other_models/edan/edan.urdf"),
    "no_arm_joints.yaml": mug(
        "  arm_joints: [edan_joint_0, edan_joint_1, edan_joint_2, edan_joint_3, edan_joint_4, edan_joint_5, edan_joint_6, edan_joint_7]",
        "  arm_joints: []",
    ),
    "no_task.yaml": MUG_TABLE.split("  - id: mug")[0],
    # nesting, size and aliases beyond the YAML limits (sct_drake.scene.yaml_limits)
    "deep_lists.yaml": MUG_TABLE + "extra: " + "[" * 5000 + "]" * 5000 + "\n",
    "deep_maps.yaml": MUG_TABLE + "extra: " + "{a: " * 3000 + "1" + "}" * 3000 + "\n",
    "deep_65.yaml": MUG_TABLE + "extra: " + "[" * 64 + "]" * 64 + "\n",
    "deep_block.yaml": MUG_TABLE + "extra:\n" + "".join(" " * (2 * i) + "- \n" for i in range(100)),
    "deep_alias.yaml": MUG_TABLE + "_deep: &deep " + "[" * 40 + "]" * 40 + "\nextra: " + "[" * 30 + "*deep" + "]" * 30 + "\n",
    "huge.yaml": MUG_TABLE + "extra: [" + ", ".join(str(i) for i in range(1_000_000)) + "]\n",
    "over_size.yaml": MUG_TABLE + "# " + "x" * (256 * 1024) + "\n",
    "laughs.yaml": MUG_TABLE + "".join(f"_l{k}: &l{k} [" + ", ".join([f"*l{k - 1}" if k else "1"] * 10) + "]\n" for k in range(6)),
    # a scalar where a list belongs
    "arm_joints_string.yaml": mug(
        "  arm_joints: [edan_joint_0, edan_joint_1, edan_joint_2, edan_joint_3, edan_joint_4, edan_joint_5, edan_joint_6, edan_joint_7]",
        "  arm_joints: some_string",
    ),
    "hand_joints_string.yaml": mug("hand_joints: [edan_thumb_joint, edan_finger_a_joint, edan_finger_b_joint]", "hand_joints: edan_thumb_joint"),
    "start_number.yaml": mug(MUG_START, "start_configuration: 0.5"),
    "wrist_joints_string.yaml": mug("wrist_joints: [edan_joint_6, edan_joint_7]", "wrist_joints: edan_joint_6"),
    "objects_string.yaml": MUG_TABLE.split("objects:")[0] + "objects: mug\n",
    "rpy_number.yaml": mug(MUG_XYZ + ", rpy_deg: [0, 0, 0]", MUG_XYZ + ", rpy_deg: 90"),
    "filters_flat.yaml": mug("  mount_joints: [edan_joint_0]\n", "  mount_joints: [edan_joint_0]\n  collision_filters: [edan_link_6, edan_link_7]\n"),
    "obstacles_string.yaml": MUG_TABLE + "obstacles: forearm\n",
    "squeeze_string.yaml": mug("hand_squeeze: [4.0, 2.0, 2.0]", "hand_squeeze: '4.0'"),
    # orientations beyond +-1e4 degrees
    "rotated_mug.yaml": mug(MUG_XYZ + ", rpy_deg: [0, 0, 0]", MUG_XYZ + ", rpy_deg: [0, 0, 1e300]"),
    "rotated_table.yaml": mug("xyz: [1.25, -0.45, 0.0], rpy_deg: [0, 0, 0]", "xyz: [1.25, -0.45, 0.0], rpy_deg: [-2.0e4, 0, 0]"),
    "rotated_mount.yaml": mug(
        "  mount_joints: [edan_joint_0]\n", "  mount_joints: [edan_joint_0]\n  mount_pose: {xyz: [0, 0, 0], rpy_deg: [0, 1.0e5, 0]}\n"
    ),
    "rotated_obstacle.yaml": (DIAGRAMS_DIR / "mug_table_crossing.yaml")
    .read_text()
    .replace("{t: 11.0, xyz: [0.85, 0.20, 0.80], rpy_deg: [0, 0, 90]}", "{t: 11.0, xyz: [0.85, 0.20, 0.80], rpy_deg: [0, 0, 9.0e9]}"),
    # an object id that another model instance already has
    "id_is_the_robot.yaml": mug("- id: mug", "- id: edan"),
    "id_is_the_wheelchair.yaml": mug("- id: table", "- id: wheelchair"),
    "two_tasks.yaml": MUG_TABLE
    + (
        "  - id: mug2\n    object_class: mug\n    model: package://sct_drake_models/objects/mug.sdf\n"
        "    pose: {xyz: [0.95, -0.30, 0.72], rpy_deg: [0, 0, 0]}\n"
    ),
}

#: Joystick recordings for ``simulate mug_table --joystick``: name -> text (str) or bytes.
HEADER = "t,axis0,axis1,axis2,mode,abort\n"
RECORDINGS = {
    "binary.csv": b"\x00\xff\xfe\x01" * 64,
    "empty.csv": "",
    "header_only.csv": HEADER,
    "bad_header.csv": "time,x,y,z,mode,abort\n0,0,0,0,0,0\n",
    "short_row.csv": HEADER + "0.0,0.1,0.2\n",
    "long_row.csv": HEADER + "0.0,0.1,0.2,0.3,0,0,7\n",
    "text_cell.csv": HEADER + "0.0,left,0,0,0,0\n",
    "nan_time.csv": HEADER + "0.0,0,0,0,0,0\nnan,0,0,0,0,0\n",
    "time_back.csv": HEADER + "0.0,0,0,0,0,0\n0.5,0,0,0,0,0\n0.2,0,0,0,0,0\n",
    "time_repeated.csv": HEADER + "0.0,0,0,0,0,0\n0.0,0.1,0,0,0,0\n",
    "all_negative.csv": HEADER + "".join(f"{t:.2f},1,0,0,0,0\n" for t in (-3.0, -2.0, -1.0, -0.01)),
    "one_negative.csv": HEADER + "-0.5,0,1,0,0,0\n",
    "after_the_run.csv": HEADER + "".join(f"{50 + t:.1f},1,0,0,0,0\n" for t in range(5)),
    "after_ten_s.csv": HEADER + "10.0,0,0,1,0,0\n12.0,0,0,0,0,0\n",
}

#: Sweep output directories: name -> trials.csv text, or None for a trials.csv that is a directory.
SWEEP_DIRS = {
    "csv_is_dir": None,
    "not_a_sweep_csv": "a,b,c\n1,2,3\n",
    "no_failed_column": "trial_id,experiment,predicted_fail\ngood_00,mug,True\n",
    "column_twice": "trial_id,failed,predicted_fail,failed\ngood_00,True,False,True\n",
    "second_header": (
        "trial_id,experiment,predicted_fail,failed\ngood_00,mug,True,False\ntrial_id,failed,predicted_fail,experiment\ngood_01,True,False,mug\n"
    ),
    "other_experiment": "trial_id,experiment,sweep_seed,predicted_fail,failed\nx_k0,drawer-v,0,True,False\n",
    "other_seed": "trial_id,experiment,sweep_seed,predicted_fail,failed\ngood_00,mug,7,True,False\n",
}


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """The files of the table under one directory ``{tmp}``; a read-only file system for output paths."""
    root = tmp_path_factory.mktemp("bad_inputs")
    for name, content in {**SCENARIOS, **{f"rec_{k}": v for k, v in RECORDINGS.items()}}.items():
        target = root / name
        target.write_bytes(content) if isinstance(content, bytes) else target.write_text(content)
    (root / "dir.yaml").mkdir()
    (root / "a_dir").mkdir()
    (root / "a_file.txt").write_text("not a directory\n")
    (root / "demo_dir").mkdir()
    (root / "demo_dir" / "replay_sideboard.html").mkdir()  # demo's second replay would go here
    for name, text in SWEEP_DIRS.items():
        (root / name).mkdir()
        if text is None:
            (root / name / "trials.csv").mkdir()
        else:
            (root / name / "trials.csv").write_text(text)
    (root / "locked").mkdir()
    (root / "other_crossings.jsonl").write_text('{"trial": 0, "arrive_s": 9.0, "z": 0.8, "speed": 0.1, "y_start": -1.0, "recheck": true}\n')
    (root / "not_crossings.jsonl").write_text('{"trial_id": "good_00"}\n')
    (root / "metrics_is_dir" / "metrics.json").mkdir(parents=True)
    (root / "plot_is_dir" / "fig9_mug.png").mkdir(parents=True)
    return root


@pytest.fixture(scope="module")
def servers():
    """A TCP port something listens on (and says nothing), and a closed port."""
    listener, _ = silent_server()
    yield {"busy": listener.getsockname()[1], "closed": closed_port()}
    listener.close()


@pytest.fixture(scope="module")
def locked(files):
    """``{tmp}/locked`` held by a sweep lock of this process."""
    from sct_drake.experiments.outdir import OutLock

    with OutLock(files / "locked") as lock:
        yield lock


READ_ONLY = "/sys/sct_drake_bad_input"  # sysfs refuses new files, root or not

# (id, argv, what the one stderr line must contain). "{tmp}", "{busy}", "{closed}" are filled in.
CASES = [
    # --- no or unknown subcommand, unknown options
    ("no-subcommand", [], "the following arguments are required: command"),
    ("unknown-subcommand", ["fly"], "invalid choice: 'fly'"),
    ("unknown-option", ["demo", "--bogus"], "unrecognized arguments: --bogus"),
    ("check-without-scenario", ["check"], "the following arguments are required: scenario"),
    ("model-two-scenarios", ["model", "mug_table", "drawer_v"], "unrecognized arguments: drawer_v"),
    # --- demo
    ("demo-html-missing-dir", ["demo", "--html", "{tmp}/nowhere/replay.html"], "the directory '{tmp}/nowhere' does not exist"),
    ("demo-html-is-dir", ["demo", "--html", "{tmp}/a_dir"], "'{tmp}/a_dir' is a directory, not a file"),
    ("demo-html-read-only", ["demo", "--html", READ_ONLY + ".html"], "cannot be written"),
    ("demo-html-under-a-file", ["demo", "--html", "{tmp}/a_file.txt/replay.html"], "'{tmp}/a_file.txt' is not a directory"),
    ("demo-html-empty", ["demo", "--html", ""], "is a directory, not a file"),
    (
        "demo-second-replay-is-dir",
        ["demo", "--html", "{tmp}/demo_dir/replay.html"],
        "--html (the second replay) '{tmp}/demo_dir/replay_sideboard.html' is a directory",
    ),
    # --- model
    ("model-unknown-scenario", ["model", "kitchen"], "unknown scenario 'kitchen'"),
    ("model-duration-nan", ["model", "--duration", "nan"], "argument --duration: must be a finite number of seconds > 0, got nan"),
    ("model-duration-inf", ["model", "--duration", "inf"], "got inf"),
    ("model-duration-negative", ["model", "--duration", "-1"], "got -1"),
    ("model-duration-zero", ["model", "--duration", "0"], "got 0"),
    ("model-duration-text", ["model", "--duration", "long"], "invalid float value: 'long'"),
    # --- scenario files (through model: the scenario is loaded first)
    *[
        (f"model-{name.split('.')[0]}", ["model", f"{{tmp}}/{name}"], message)
        for name, message in [
            ("binary.yaml", "not a text file"),
            ("utf16.yaml", "not a text file"),
            ("empty.yaml", "the scenario is empty"),
            ("syntax.yaml", "malformed scenario"),
            ("list.yaml", "the document must be a mapping of its fields, got list"),
            ("duplicate_key.yaml", "line 23: duplicate key 'time_step'"),
            ("duplicate_robot_key.yaml", "duplicate key 'base_frame'"),
            ("time_step_huge.yaml", "field 'plant_config.time_step' must be in (0, 0.05] s, got 1e+300"),
            ("time_step_zero.yaml", "field 'plant_config.time_step' must be in (0, 0.05] s, got 0"),
            ("time_step_negative.yaml", "got -0.004"),
            ("time_step_nan.yaml", "field 'plant_config.time_step' must be in (0, 0.05] s, got nan"),
            ("time_step_coarse.yaml", "got 0.06"),
            ("time_step_text.yaml", "field 'plant_config.time_step' must be a number, got 'fast'"),
            ("contact_bogus.yaml", "unknown contact model 'bogus'"),
            ("time_step_top_level.yaml", "field 'time_step' is now 'plant_config.time_step'"),
            ("plant_approximation_bogus.yaml", "field 'plant_config.discrete_contact_approximation': unknown discrete contact approximation 'fast'"),
            ("plant_penetration_zero.yaml", "field 'plant_config.penetration_allowance' must be a positive number, got 0"),
            ("joystick_unknown_tag.yaml", "joystick"),
            ("joystick_missing_file.yaml", "field 'joystick.file': model file not found: nowhere.csv"),
            ("joystick_file_and_samples.yaml", "give a recording 'file' or inline 'times'/'axes', not both"),
            ("joystick_short_axes.yaml", "field 'joystick.axes[0]' has 2 values, expected 3"),
            ("joystick_times_back.yaml", "field 'joystick.times[1]' = 0 s does not increase"),
            ("joystick_no_input.yaml", "a !BrowserJoystick needs the keyboard, the gamepad or both"),
            ("squeeze_negative.yaml", "field 'robot.hand_squeeze[0]' must be >= 0"),
            ("squeeze_short.yaml", "field 'robot.hand_squeeze' has 2 values for 3 hand joints"),
            ("far_mug.yaml", "field 'objects[1].pose.xyz' lies 1e+06 m from the origin"),
            ("far_table.yaml", "field 'objects[0].pose.xyz' lies 1e+300 m from the origin (at most 100 m)"),
            ("nan_mug.yaml", "field 'objects[1].pose.xyz' must be 3 finite numbers"),
            ("two_numbers.yaml", "field 'objects[1].pose.xyz' must be 3 finite numbers"),
            ("inf_angle.yaml", "field 'objects[1].pose.rpy_deg' must be 3 finite numbers"),
            ("start_short.yaml", "field 'robot.start_configuration' has 7 values for 8 arm joints"),
            ("start_inf.yaml", "field 'robot.start_configuration' holds a value that is not finite"),
            ("unknown_field.yaml", "unknown field 'colour'"),
            ("unknown_robot_field.yaml", "unknown field 'colour'"),
            ("unknown_object_field.yaml", "unknown field 'colour'"),
            ("unknown_class.yaml", "unknown object class 'teapot'"),
            ("duplicate_id.yaml", "duplicate id 'table'"),
            ("missing_model.yaml", "model file not found: package://sct_drake_models/edan/nope.urdf"),
            ("other_package.yaml", "unknown package 'other_models' in 'package://other_models/edan/edan.urdf'"),
            ("no_arm_joints.yaml", "field 'robot.arm_joints' is empty"),
            ("dir.yaml", "{tmp}/dir.yaml: is a directory, not a scenario file"),
            ("deep_lists.yaml", "deep_lists.yaml: line 33: mappings and lists nested more than 64 levels deep"),
            ("deep_maps.yaml", "nested more than 64 levels deep (the limit of a YAML document, MAX_YAML_DEPTH)"),
            ("deep_65.yaml", "nested more than 64 levels deep"),
            ("deep_block.yaml", "nested more than 64 levels deep"),
            ("deep_alias.yaml", "nested more than 64 levels deep"),
            (
                "huge.yaml",
                f"huge.yaml: the YAML document is {len(SCENARIOS['huge.yaml']) / 2**20:.1f} MiB, more than the limit of 256 KiB (MAX_YAML_BYTES)",
            ),
            ("over_size.yaml", "more than the limit of 256 KiB (MAX_YAML_BYTES)"),
            ("laughs.yaml", "more than 20000 values (aliases expanded; the limit of a YAML document, MAX_YAML_NODES)"),
            ("arm_joints_string.yaml", "field 'robot.arm_joints' must be a list, got 'some_string'"),
            ("hand_joints_string.yaml", "field 'robot.hand_joints' must be a list, got 'edan_thumb_joint'"),
            ("start_number.yaml", "field 'robot.start_configuration' must be a list, got 0.5"),
            ("wrist_joints_string.yaml", "field 'robot.wrist_joints' must be a list, got 'edan_joint_6'"),
            ("objects_string.yaml", "field 'objects' must be a list, got 'mug'"),
            ("rpy_number.yaml", "field 'objects[1].pose.rpy_deg' must be a list, got 90"),
            ("filters_flat.yaml", "field 'robot.collision_filters[0]' must be a list, got 'edan_link_6'"),
            ("obstacles_string.yaml", "field 'obstacles' must be a list, got 'forearm'"),
            ("squeeze_string.yaml", "field 'robot.hand_squeeze' must be a list, got '4.0'"),
            ("rotated_mug.yaml", "field 'objects[1].pose.rpy_deg' holds an angle of 1e+300 degrees (at most 10000 in magnitude)"),
            ("rotated_table.yaml", "field 'objects[0].pose.rpy_deg' holds an angle of 2e+04 degrees"),
            ("rotated_mount.yaml", "field 'robot.mount_pose.rpy_deg' holds an angle of 1e+05 degrees"),
            ("rotated_obstacle.yaml", "field 'obstacles[0].waypoints[0].rpy_deg' holds an angle of 9e+09 degrees"),
            ("missing.yaml", "scenario file not found: {tmp}/missing.yaml"),
        ]
    ],
    (
        "simulate-browser-joystick",
        ["simulate", "{tmp}/joystick_browser.yaml"],
        "a !BrowserJoystick needs a person (sct-drake teleop) or --joystick FILE.csv",
    ),
    ("simulate-external-joystick", ["simulate", "{tmp}/joystick_external.yaml"], "a !ExternalJoystick needs a person"),
    ("sim-driver-bad-lcm-url", ["sim-driver", "mug_table", "--lcm-url", "foo://bar"], "unknown LCM provider 'foo' in 'foo://bar'"),
    ("run-lcm-url-without-scheme", ["run", "mug_table", "--lcm-url", "nourl"], "'nourl' is not an LCM URL"),
    ("simulate-lcm-log-alone", ["simulate", "mug_table", "--lcm-log", "{tmp}/x.lcmlog"], "--lcm-log needs --through-lcm"),
    ("setup-no-model", ["setup", "--out", "{tmp}/o.yaml"], "setup needs a MODEL and --out FILE.yaml"),
    ("setup-check-with-out", ["setup", "--check", "mug_table", "--out", "{tmp}/o.yaml"], "--check FILE.yaml takes no model, --out or --scene"),
    ("driver-bad-url", ["simulate", "{tmp}/driver_bad_url.yaml"], "field 'driver.lcm_url': unknown LCM provider 'udpx'"),
    # --- the same scenario mistakes through every subcommand that takes a scenario
    *[
        (f"{command}-{name.split('.')[0]}", [command, f"{{tmp}}/{name}"], message)
        for command in ("check", "simulate", "teleop", "diagram")
        for name, message in [
            ("binary.yaml", "not a text file"),
            ("duplicate_key.yaml", "duplicate key 'time_step'"),
            ("unknown_field.yaml", "unknown field 'colour'"),
            ("missing.yaml", "scenario file not found"),
        ]
    ],
    ("simulate-time-step-huge", ["simulate", "{tmp}/time_step_huge.yaml"], "field 'plant_config.time_step'"),
    ("check-squeeze-negative", ["check", "{tmp}/squeeze_negative.yaml"], "hand_squeeze[0]"),
    ("check-far-mug", ["check", "{tmp}/far_mug.yaml"], "lies 1e+06 m from the origin"),
    ("check-deep-lists", ["check", "{tmp}/deep_lists.yaml"], "nested more than 64 levels deep"),
    ("check-deep-maps", ["check", "{tmp}/deep_maps.yaml"], "nested more than 64 levels deep"),
    ("check-huge", ["check", "{tmp}/huge.yaml"], "more than the limit of 256 KiB (MAX_YAML_BYTES)"),
    ("check-arm-joints-string", ["check", "{tmp}/arm_joints_string.yaml"], "field 'robot.arm_joints' must be a list"),
    ("check-rotated-mug", ["check", "{tmp}/rotated_mug.yaml"], "holds an angle of 1e+300 degrees"),
    (
        "check-object-id-is-the-robot",
        ["check", "{tmp}/id_is_the_robot.yaml", "--task", "edan"],
        "field 'objects[1].id': 'edan' is already the name of a model instance of the scene",
    ),
    ("model-object-id-is-the-wheelchair", ["model", "{tmp}/id_is_the_wheelchair.yaml"], "field 'objects[0].id': 'wheelchair' is already"),
    ("simulate-deep-maps", ["simulate", "{tmp}/deep_maps.yaml"], "nested more than 64 levels deep"),
    ("simulate-rotated-mug", ["simulate", "{tmp}/rotated_mug.yaml"], "holds an angle of 1e+300 degrees"),
    ("teleop-huge", ["teleop", "{tmp}/huge.yaml"], "MAX_YAML_BYTES"),
    ("diagram-laughs", ["diagram", "{tmp}/laughs.yaml"], "MAX_YAML_NODES"),
    ("teleop-contact-bogus", ["teleop", "{tmp}/contact_bogus.yaml"], "unknown contact model 'bogus'"),
    # --- starts in collision, named by the pair
    (
        "check-start-in-walls",
        ["check", "{tmp}/start_in_walls.yaml"],
        "the robot starts in collision: virtual_walls::virtual_walls penetrates edan::edan_link_3 by 96.8 mm",
    ),
    (
        "check-start-in-wheelchair",
        ["check", "{tmp}/start_in_wheelchair.yaml"],
        "the robot starts in collision: wheelchair::wheelchair_base penetrates edan::edan_link_7 by 136.0 mm",
    ),
    ("model-start-in-walls", ["model", "{tmp}/start_in_walls.yaml"], "penetrates edan::edan_link_3 by 96.8 mm"),
    ("teleop-start-in-wheelchair", ["teleop", "{tmp}/start_in_wheelchair.yaml"], "wheelchair::wheelchair_base penetrates"),
    ("simulate-start-in-wheelchair", ["simulate", "{tmp}/start_in_wheelchair.yaml", "--json"], "wheelchair::wheelchair_base penetrates"),
    ("check-start-in-walls-json", ["check", "{tmp}/start_in_walls.yaml", "--json"], "allow_start_in_collision: true"),
    # --- check
    ("check-unknown-task", ["check", "mug_table", "--task", "nope"], "unknown task 'nope' (tasks: mug)"),
    ("check-empty-task", ["check", "mug_table", "--task", ""], "argument --task: must not be empty"),
    ("check-no-task", ["check", "{tmp}/no_task.yaml"], "0 tasks (none); choose one with --task"),
    ("check-two-tasks", ["check", "{tmp}/two_tasks.yaml"], "2 tasks (mug, mug2); choose one with --task"),
    ("check-seed-negative", ["check", "mug_table", "--seed", "-1"], "argument --seed: must be >= 0, got -1"),
    ("check-seed-float", ["check", "mug_table", "--seed", "1.5"], "argument --seed: invalid int value: '1.5'"),
    ("check-seed-text", ["check", "mug_table", "--seed", "lucky"], "invalid int value: 'lucky'"),
    ("check-samples-zero", ["check", "mug_table", "--samples", "0"], "argument --samples: must be >= 1, got 0"),
    ("check-samples-negative", ["check", "mug_table", "--samples", "-3"], "must be >= 1, got -3"),
    # --- simulate
    ("simulate-unknown-task", ["simulate", "mug_table", "--task", "nope"], "unknown task 'nope' (tasks: mug)"),
    ("simulate-empty-task", ["simulate", "mug_table", "--task", " "], "argument --task: must not be empty"),
    ("simulate-two-tasks", ["simulate", "{tmp}/two_tasks.yaml"], "choose one with --task"),
    ("simulate-start-in-walls", ["simulate", "{tmp}/start_in_walls.yaml"], "penetrates edan::edan_link_3 by 96.8 mm"),
    ("simulate-time-limit-nan", ["simulate", "mug_table", "--time-limit", "nan"], "argument --time-limit: must be a finite number"),
    ("simulate-time-limit-inf", ["simulate", "mug_table", "--time-limit", "inf"], "got inf"),
    ("simulate-time-limit-negative-inf", ["simulate", "mug_table", "--time-limit=-inf"], "got -inf"),
    ("simulate-time-limit-negative", ["simulate", "mug_table", "--time-limit", "-1"], "got -1"),
    ("simulate-time-limit-zero", ["simulate", "mug_table", "--time-limit", "0"], "got 0"),
    ("simulate-html-is-dir", ["simulate", "mug_table", "--html", "{tmp}/a_dir"], "argument --html: '{tmp}/a_dir' is a directory"),
    ("simulate-html-missing-dir", ["simulate", "mug_table", "--html", "{tmp}/nowhere/x.html"], "'{tmp}/nowhere' does not exist"),
    ("simulate-html-read-only", ["simulate", "mug_table", "--html", READ_ONLY + ".html"], "cannot be written"),
    *[
        (f"simulate-joystick-{name.split('.')[0]}", ["simulate", "mug_table", "--joystick", f"{{tmp}}/rec_{name}"], message)
        for name, message in [
            ("binary.csv", "not a text file"),
            ("empty.csv", "line 1: the header must be t,axis0,axis1,axis2,mode,abort"),
            ("header_only.csv", "no samples after the header"),
            ("bad_header.csv", "line 1: the header must be"),
            ("short_row.csv", "line 2: 3 fields, expected 6"),
            ("long_row.csv", "line 2: 7 fields, expected 6"),
            ("text_cell.csv", "line 2: a field is not a number"),
            ("nan_time.csv", "line 3: time nan is not finite"),
            ("time_back.csv", "line 4: time 0.2 s does not increase"),
            ("time_repeated.csv", "line 3: time 0 s does not increase"),
            ("missing.csv", "cannot read the joystick recording"),
        ]
    ],
    ("simulate-joystick-dir", ["simulate", "mug_table", "--joystick", "{tmp}/a_dir"], "cannot read the joystick recording"),
    (
        "simulate-joystick-all-negative",
        ["simulate", "mug_table", "--joystick", "{tmp}/rec_all_negative.csv"],
        "rec_all_negative.csv: every sample is at a negative time (the last at -0.01 s)",
    ),
    (
        "simulate-joystick-one-negative",
        ["simulate", "mug_table", "--joystick", "{tmp}/rec_one_negative.csv"],
        "rec_one_negative.csv: every sample is at a negative time",
    ),
    (
        "simulate-joystick-after-the-run",
        ["simulate", "mug_table", "--joystick", "{tmp}/rec_after_the_run.csv"],
        "rec_after_the_run.csv: the first sample is at 50 s, not before the run ends (--time-limit 40 s)",
    ),
    (
        "simulate-joystick-after-a-short-run",
        ["simulate", "mug_table", "--time-limit", "5", "--joystick", "{tmp}/rec_after_ten_s.csv"],
        "rec_after_ten_s.csv: the first sample is at 10 s, not before the run ends (--time-limit 5 s)",
    ),
    (
        "simulate-joystick-at-the-end",
        ["simulate", "mug_table", "--time-limit", "10", "--joystick", "{tmp}/rec_after_ten_s.csv"],
        "the first sample is at 10 s, not before the run ends (--time-limit 10 s)",
    ),
    # --- teleop
    ("teleop-port-too-big", ["teleop", "mug_table", "--port", "70000"], "argument --port: must be a port number in 0..65535, got 70000"),
    ("teleop-port-negative", ["teleop", "mug_table", "--port", "-1"], "got -1"),
    ("teleop-port-text", ["teleop", "mug_table", "--port", "http"], "invalid int value: 'http'"),
    ("teleop-port-busy", ["teleop", "mug_table", "--port", "{busy}"], "--port {busy}: cannot listen on this port"),
    ("teleop-duration-nan", ["teleop", "mug_table", "--duration", "nan"], "argument --duration: must be a finite number"),
    ("teleop-duration-zero", ["teleop", "mug_table", "--duration", "0"], "got 0"),
    ("teleop-duration-negative", ["teleop", "mug_table", "--duration", "-5"], "got -5"),
    ("teleop-record-is-dir", ["teleop", "mug_table", "--record", "{tmp}/a_dir"], "argument --record: '{tmp}/a_dir' is a directory"),
    ("teleop-record-missing-dir", ["teleop", "mug_table", "--record", "{tmp}/nowhere/j.csv"], "'{tmp}/nowhere' does not exist"),
    ("teleop-record-read-only", ["teleop", "mug_table", "--record", READ_ONLY + ".csv"], "cannot be written"),
    # --- diagram
    ("diagram-unknown-scenario", ["diagram", "kitchen"], "unknown scenario 'kitchen'"),
    ("diagram-out-is-dir", ["diagram", "mug_table", "--out", "{tmp}/a_dir"], "argument --out: '{tmp}/a_dir' is a directory"),
    ("diagram-out-missing-dir", ["diagram", "mug_table", "--out", "{tmp}/nowhere/d.svg"], "'{tmp}/nowhere' does not exist"),
    ("diagram-out-read-only", ["diagram", "mug_table", "--out", READ_ONLY + ".svg"], "cannot be written"),
    # --- bench
    ("bench-trials-zero", ["bench", "--trials", "0"], "argument --trials: must be >= 1, got 0"),
    ("bench-trials-negative", ["bench", "--trials", "-2"], "must be >= 1, got -2"),
    ("bench-trials-text", ["bench", "--trials", "all"], "invalid int value: 'all'"),
    ("bench-seed-negative", ["bench", "--seed", "-1"], "argument --seed: must be >= 0, got -1"),
    ("bench-samples-zero", ["bench", "--samples", "0"], "argument --samples: must be >= 1, got 0"),
    ("bench-unknown-task", ["bench", "--tasks", "mug", "teapot"], "invalid choice: 'teapot'"),
    # --- sweep
    ("sweep-unknown-experiment", ["sweep", "drawer-h"], "invalid choice: 'drawer-h'"),
    ("sweep-figure-from-missing", ["sweep", "mug", "--figure-from", "{tmp}/no_such.csv"], "--figure-from {tmp}/no_such.csv: cannot read it"),
    ("sweep-figure-from-other-experiment", ["sweep", "mug", "--figure-from", "{tmp}/other_experiment/trials.csv"], "not a mug trial log"),
    ("sweep-figure-from-empty", ["sweep", "mug", "--figure-from", ""], "argument --figure-from: must not be empty"),
    ("study-figures-from-not-a-report", ["study", "--figures-from", "{tmp}/a_file.txt"], "not a study report"),
    ("diagram-unknown-level", ["diagram", "mug_table", "--level", "plant"], "argument --level: invalid choice: 'plant'"),
    ("sweep-trials-zero", ["sweep", "mug", "--trials", "0"], "argument --trials: must be >= 1, got 0"),
    ("sweep-trials-huge", ["sweep", "mug", "--trials", "100000000000000000000"], "argument --trials: must be at most 100000"),
    ("bench-trials-huge", ["bench", "--trials", "1000001"], "must be at most 100000"),
    ("model-duration-huge", ["model", "--duration", "1e300"], "argument --duration: must be at most 86400 s"),
    ("simulate-time-limit-huge", ["simulate", "mug_table", "--time-limit", "1e9"], "argument --time-limit: must be at most 86400 s"),
    ("sweep-metrics-is-dir", ["sweep", "mug", "--out", "{tmp}/metrics_is_dir"], "metrics_is_dir/metrics.json is not a file"),
    ("sweep-plot-is-dir", ["sweep", "mug", "--out", "{tmp}/plot_is_dir"], "plot_is_dir/fig9_mug.png is not a file"),
    ("sweep-trials-text", ["sweep", "mug", "--trials", "many"], "invalid int value: 'many'"),
    ("sweep-workers-zero", ["sweep", "mug", "--workers", "0"], "argument --workers: must be >= 1, got 0"),
    ("sweep-seed-negative", ["sweep", "mug", "--seed", "-1"], "argument --seed: must be >= 0, got -1"),
    ("sweep-out-is-file", ["sweep", "mug", "--out", "{tmp}/a_file.txt"], "--out '{tmp}/a_file.txt' is a file, not a directory"),
    ("sweep-out-under-a-file", ["sweep", "mug", "--out", "{tmp}/a_file.txt/out"], "cannot create the directory"),
    ("sweep-out-read-only", ["sweep", "mug", "--out", READ_ONLY], "cannot create the directory"),
    ("sweep-out-locked", ["sweep", "mug", "--out", "{tmp}/locked"], "--out '{tmp}/locked' is in use by another sweep (pid {pid}"),
    ("sweep-csv-is-dir", ["sweep", "mug", "--out", "{tmp}/csv_is_dir"], "{tmp}/csv_is_dir/trials.csv: cannot read and append"),
    ("sweep-csv-not-a-sweep", ["sweep", "mug", "--out", "{tmp}/not_a_sweep_csv"], "not a sweep CSV (no 'trial_id' column"),
    ("sweep-csv-no-failed", ["sweep", "mug", "--out", "{tmp}/no_failed_column"], "not a sweep CSV (no 'failed' column"),
    ("sweep-csv-column-twice", ["sweep", "mug", "--out", "{tmp}/column_twice"], "column 'failed' named twice"),
    ("sweep-csv-second-header", ["sweep", "mug", "--out", "{tmp}/second_header"], "record 3 is a second header"),
    ("sweep-csv-other-experiment", ["sweep", "mug", "--out", "{tmp}/other_experiment"], "holds 'drawer-v' trials, not 'mug'"),
    ("sweep-csv-other-seed", ["sweep", "mug", "--out", "{tmp}/other_seed"], "was recorded with --seed 7, not 0"),
    ("sweep-scheduler-empty", ["sweep", "mug", "--scheduler", ""], "argument --scheduler: must not be empty"),
    ("sweep-scheduler-no-port", ["sweep", "mug", "--scheduler", "localhost", "--out", "{tmp}/sched"], "not an address of the form"),
    (
        "sweep-scheduler-refused",
        ["sweep", "mug", "--scheduler", "tcp://127.0.0.1:{closed}", "--out", "{tmp}/sched"],
        "connection refused (nothing listens on port {closed})",
    ),
    (
        "sweep-scheduler-unknown-host",
        ["sweep", "mug", "--scheduler", "tcp://no-such-host.invalid:8786", "--out", "{tmp}/sched"],
        "unknown host 'no-such-host.invalid'",
    ),
    (
        "sweep-scheduler-silent",
        ["sweep", "mug", "--scheduler", "tcp://127.0.0.1:{busy}", "--out", "{tmp}/sched"],
        "is not a Dask scheduler (it accepted the connection but sent no Dask handshake in time)",
    ),
    (
        "sweep-scheduler-inproc",
        ["sweep", "mug", "--scheduler", "inproc://x", "--out", "{tmp}/sched"],
        "--scheduler 'inproc://x': no Dask scheduler of this process listens there",
    ),
    (
        "sweep-scheduler-port-too-big",
        ["sweep", "mug", "--scheduler", "tcp://127.0.0.1:99999", "--out", "{tmp}/sched"],
        "--scheduler 'tcp://127.0.0.1:99999': port 99999 is not in 1..65535",
    ),
    ("sweep-scheduler-port-zero", ["sweep", "mug", "--scheduler", "127.0.0.1:0"], "--scheduler '127.0.0.1:0': port 0 is not in 1..65535"),
    ("sweep-scheduler-port-text", ["sweep", "mug", "--scheduler", "tcp://127.0.0.1:dask"], "the port 'dask' is not a number"),
    ("sweep-scheduler-no-host", ["sweep", "mug", "--scheduler", "tcp://:8786"], "--scheduler 'tcp://:8786': the host is empty"),
    ("sweep-scheduler-http", ["sweep", "mug", "--scheduler", "http://127.0.0.1:8786"], "unknown scheme 'http://'"),
    ("sweep-scheduler-ucx", ["sweep", "mug", "--scheduler", "ucx://127.0.0.1:8786"], "unknown scheme 'ucx://'"),
    ("sweep-scheduler-ipv6-unbracketed", ["sweep", "mug", "--scheduler", "tcp://::1:8786"], "an IPv6 host goes in brackets"),
    ("sweep-scheduler-ipv6-no-port", ["sweep", "mug", "--scheduler", "tcp://[::1]"], "not an address of the form"),
    (
        "sweep-scheduler-no-workers",
        ["sweep", "mug", "--scheduler", "{noworkers}", "--out", "{tmp}/sched"],
        "--scheduler: the Dask scheduler at '{noworkers}' has no workers after 1 s",
    ),
    ("study-scheduler-inproc", ["study", "--scheduler", "inproc://x", "--out", "{tmp}/study"], "--scheduler 'inproc://x': no Dask scheduler"),
    ("study-scheduler-port-too-big", ["study", "--scheduler", "tcp://127.0.0.1:70000", "--out", "{tmp}/study"], "port 70000 is not in 1..65535"),
    ("study-scheduler-no-workers", ["study", "--scheduler", "{noworkers}", "--out", "{tmp}/study"], "has no workers after 1 s"),
    # --- crossings
    ("crossings-trials-zero", ["crossings", "--trials", "0"], "argument --trials: must be >= 1, got 0"),
    ("crossings-seed-negative", ["crossings", "--seed", "-3"], "argument --seed: must be >= 0, got -3"),
    ("crossings-out-missing-dir", ["crossings", "--out", "{tmp}/no_such_dir/rows.jsonl"], "no_such_dir' does not exist"),
    ("crossings-out-is-dir", ["crossings", "--out", "{tmp}/a_dir"], "is a directory, not a file"),
    ("crossings-out-other-draws", ["crossings", "--out", "{tmp}/other_crossings.jsonl"], "line 1: trial 0 is another draw (another seed?)"),
    ("crossings-out-not-crossings", ["crossings", "--out", "{tmp}/not_crossings.jsonl"], "line 1: not a row of this command"),
]

#: Cases run as a real command in a process of their own.
SUBPROCESS_CASES = {
    "simulate-unknown-task",
    "check-start-in-walls",
    "model-binary",
    "model-duration-nan",
    "teleop-port-too-big",
    "demo-html-missing-dir",
    "sweep-out-locked",
    "simulate-joystick-nan_time",
    "bench-seed-negative",
    "diagram-out-is-dir",
    "check-seed-negative",
    "teleop-start-in-walls",
    "sweep-scheduler-silent",
    "simulate-start-in-walls",
    "check-deep-lists",
    "check-huge",
    "sweep-scheduler-inproc",
    "simulate-joystick-all-negative",
}
CASES.append(("teleop-start-in-walls", ["teleop", "{tmp}/start_in_walls.yaml", "--duration", "1"], "penetrates edan::edan_link_3"))

#: The subcommands, each of whose --help is written to a stdout that fails.
SUBCOMMANDS = ("demo", "model", "check", "simulate", "teleop", "diagram", "bench", "sweep", "crossings", "study", "reachability")
#: (id, argv, how stdout fails, what the one stderr line must contain).
OUTPUT_CASES = [
    (f"{command or 'sct-drake'}-help-{kind}", [command, "--help"] if command else ["--help"], kind, message)
    for command in ("", *SUBCOMMANDS)
    for kind, message in (
        ("full", "cannot write to stdout: No space left on device"),
        ("closed", "cannot write to stdout: the reading end was closed (a closed pipe)"),
    )
]

assert len({case[0] for case in CASES}) == len(CASES), "case ids must be unique"
assert SUBPROCESS_CASES <= {case[0] for case in CASES}


def fill(text: str, values: dict) -> str:
    for key, value in values.items():
        text = text.replace("{" + key + "}", str(value))
    return text


@pytest.fixture(scope="module")
def dask_without_workers():
    """The address of a Dask scheduler (in this process, on the loopback) that has no workers."""
    import dask.distributed as distributed

    with distributed.LocalCluster(n_workers=0, processes=False, host="127.0.0.1", protocol="tcp", dashboard_address=None) as cluster:
        yield cluster.scheduler_address


@pytest.fixture(scope="module")
def values(files, servers, locked, dask_without_workers):
    return {"tmp": files, "pid": os.getpid(), "noworkers": dask_without_workers, **servers}


class WorkStarted(AssertionError):
    """A bad input got past the checks: the command started its work."""


@pytest.fixture
def tripwires(monkeypatch):
    """The heavy entry points of every subcommand raise WorkStarted."""
    from sct_drake.apps import demo, diagram_command, simulation, teleop
    from sct_drake.experiments import runner
    from sct_drake.experiments.beyond import crossings
    from sct_drake.experiments.table1 import sweep
    from sct_drake.experiments.table2 import bench
    from sct_drake.planning import PlanningSubsystem
    from sct_drake.station import diagram

    def trip(name):
        def tripped(*args, **kwargs):
            raise WorkStarted(f"{name} ran: the bad input was not refused before the work")

        return tripped

    monkeypatch.setattr(simulation, "run_simulation", trip("run_simulation"))
    monkeypatch.setattr(demo, "run_demo", trip("run_demo"))
    monkeypatch.setattr(teleop, "run_teleop", trip("run_teleop"))
    monkeypatch.setattr(bench, "run_bench", trip("run_bench"))
    monkeypatch.setattr(crossings, "run_crossing", trip("a crossing"))
    monkeypatch.setattr(sweep, "default_specs", trip("drawing the sweep specs"))
    monkeypatch.setattr(sweep, "default_trial_function", trip("a sweep trial"))
    monkeypatch.setattr(PlanningSubsystem, "plan_from_start", trip("planning"))
    monkeypatch.setattr(diagram, "make_posture_hold_diagram", trip("the posture hold"))
    monkeypatch.setattr(diagram_command, "diagram_svg", trip("building the diagram"))
    monkeypatch.setattr(runner, "DASK_CONNECT_TIMEOUT_S", 1.5)  # the silent scheduler in-process: the real 10 s is a subprocess case
    monkeypatch.setattr(runner, "DASK_WORKER_WAIT_S", 1.0)  # the scheduler without workers: refused after 1 s, not 30


def assert_refused(status, out, err, message, seconds):
    lines = [line for line in err.splitlines() if line.strip()]
    assert "Traceback" not in err, err
    assert status == 2, (status, err)
    assert out == "", out
    assert len(lines) == 1, err
    assert lines[0].startswith("sct-drake") and ": error: " in lines[0], lines[0]
    assert message in lines[0], lines[0]
    assert seconds < MAX_SECONDS, seconds


IN_PROCESS = [case for case in CASES if case[0] not in SUBPROCESS_CASES]


@pytest.mark.slow
@pytest.mark.parametrize("case_id, argv, message", IN_PROCESS, ids=[case[0] for case in IN_PROCESS])
def test_bad_input_in_process(case_id, argv, message, values, tripwires):
    started = time.perf_counter()
    status, out, err = run_cli([fill(a, values) for a in argv])
    assert_refused(status, out, err, fill(message, values), time.perf_counter() - started)


@pytest.fixture(scope="module")
def subprocess_results(values):
    """Every subprocess case run at once, three at a time: id -> (status, stdout, stderr, seconds)."""

    def run(case):
        case_id, argv, _ = case
        started = time.perf_counter()
        done = subprocess.run([sys.executable, "-m", "sct_drake.cli", *[fill(a, values) for a in argv]], capture_output=True, text=True, timeout=120)
        return case_id, (done.returncode, done.stdout, done.stderr, time.perf_counter() - started)

    with cf.ThreadPoolExecutor(max_workers=3) as pool:
        return dict(pool.map(run, [case for case in CASES if case[0] in SUBPROCESS_CASES]))


SUBPROCESS = [case for case in CASES if case[0] in SUBPROCESS_CASES]


@pytest.mark.slow
@pytest.mark.parametrize("case_id, argv, message", SUBPROCESS, ids=[case[0] for case in SUBPROCESS])
def test_bad_input_as_a_command(case_id, argv, message, values, subprocess_results):
    status, out, err, seconds = subprocess_results[case_id]
    assert_refused(status, out, err, fill(message, values), seconds)


def test_the_table_covers_every_subcommand_with_at_least_130_cases():
    assert len(CASES) >= 130
    commands = {case[1][0] for case in CASES if case[1]}
    assert {"demo", "model", "check", "simulate", "teleop", "bench", "sweep", "diagram", "crossings", "study"} <= commands


class FailingStdout(io.TextIOBase):
    """A stdout on a full disk (``full``) or whose reader has gone (``closed``): every write fails."""

    def __init__(self, kind: str):
        self.kind = kind

    def writable(self):
        return True

    def write(self, text):
        if self.kind == "full":
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        raise BrokenPipeError(errno.EPIPE, os.strerror(errno.EPIPE))


@pytest.mark.parametrize("case_id, argv, kind, message", OUTPUT_CASES, ids=[case[0] for case in OUTPUT_CASES])
def test_output_to_a_failing_stdout_is_one_line(case_id, argv, kind, message, tripwires):
    err = io.StringIO()
    started = time.perf_counter()
    with contextlib.redirect_stdout(FailingStdout(kind)), contextlib.redirect_stderr(err):
        try:
            status = cli.main(argv)
        except SystemExit as exit_:
            status = exit_.code
    assert_refused(status, "", err.getvalue(), message, time.perf_counter() - started)


def _run_to(stdout, argv) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "sct_drake.cli", *argv], stdout=stdout, stderr=subprocess.PIPE, text=True, timeout=120)


def _closed_pipe() -> int:
    """The writing end of a pipe whose reading end is closed (as ``| head -c0`` leaves it)."""
    read, write = os.pipe()
    os.close(read)
    return write


def assert_one_error_line(done: subprocess.CompletedProcess, message: str) -> None:
    """Status 2, no traceback, one error line (the last) containing ``message``; the lines before
    it, if any, are the command's log."""
    lines = [line for line in done.stderr.splitlines() if line.strip()]
    assert "Traceback" not in done.stderr and "Exception ignored" not in done.stderr, done.stderr
    assert done.returncode == 2, (done.returncode, done.stderr)
    errors = [line for line in lines if ": error: " in line]
    assert len(errors) == 1 and lines[-1] == errors[0] and message in errors[0], done.stderr


@pytest.mark.slow
def test_check_json_to_a_full_device_or_a_closed_pipe_is_one_error_line_and_status_2():
    with open("/dev/full", "w") as full:
        assert_one_error_line(_run_to(full, ["check", "mug_table", "--json"]), "cannot write to stdout: No space left on device")
    pipe = _closed_pipe()
    try:
        assert_one_error_line(_run_to(pipe, ["check", "mug_table", "--json"]), "the reading end was closed (a closed pipe)")
    finally:
        os.close(pipe)


def test_help_to_a_full_device_is_exactly_one_line():
    with open("/dev/full", "w") as full:
        done = _run_to(full, ["check", "--help"])
    assert done.returncode == 2 and done.stderr == "sct-drake: error: cannot write to stdout: No space left on device\n", done


def _serial_run(specs, trial_function, workers, handle_result, handle_error, log):
    """sweep's run_local in this process, one trial after the other."""
    for spec in specs:
        handle_result(spec, trial_function(spec))


@pytest.mark.slow
def test_a_sweep_on_a_full_disk_keeps_its_rows_and_metrics_json_and_ends_in_one_line(tmp_path, monkeypatch):
    from sweep_fakes import fake_trial, make_specs

    from sct_drake.experiments.table1 import figures, sweep

    monkeypatch.setattr(sweep, "default_specs", lambda experiment, n, seed, **kwargs: make_specs(n, experiment))
    monkeypatch.setattr(sweep, "default_trial_function", lambda: fake_trial)
    monkeypatch.setattr(sweep, "run_local", _serial_run)

    def disk_full(rows, path):
        with open(path, "wb"):  # a figure cut off at 0 bytes
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(figures, "plot_fig9", disk_full)
    status, out, err = run_cli(["sweep", "mug", "--trials", "6", "--out", str(tmp_path)])
    lines = [line for line in err.splitlines() if line.strip()]
    assert status == 2 and out == "" and "Traceback" not in err, err
    assert [line for line in lines if ": error: " in line] == [lines[-1]], err
    assert lines[-1] == (
        f"sct-drake: error: cannot write the figure {tmp_path}/fig9_mug.png: No space left on device "
        f"(the 6 rows are kept in {tmp_path}/trials.csv; rerun the same command to write it; "
        f"{tmp_path}/metrics.json is written)"
    )
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["ran"] == 6 and metrics["plots"] == []
    with open(tmp_path / "trials.csv", newline="") as rows:
        assert len(list(csv.DictReader(rows))) == 6  # every row
    assert sorted(p.name for p in tmp_path.iterdir() if p.suffix == ".png" or "partial" in p.name) == []  # no cut-off figure
    # a rerun with room on the disk runs nothing and writes the figure
    monkeypatch.undo()
    monkeypatch.setattr(sweep, "default_specs", lambda experiment, n, seed, **kwargs: make_specs(n, experiment))
    monkeypatch.setattr(sweep, "default_trial_function", lambda: fake_trial)
    status, out, err = run_cli(["sweep", "mug", "--trials", "6", "--out", str(tmp_path), "--json"])
    assert status == 0, err
    assert json.loads(out)["ran"] == 0 and (tmp_path / "fig9_mug.png").stat().st_size > 0
    assert json.loads((tmp_path / "metrics.json").read_text())["plots"] == [str(tmp_path / "fig9_mug.png")]


def test_the_deep_and_the_huge_scenarios_are_refused_within_2_s(files):
    from sct_drake.scene.scenario import ScenarioError, load_scenario

    for name in ("deep_lists.yaml", "deep_maps.yaml", "huge.yaml", "laughs.yaml", "deep_alias.yaml"):
        started = time.perf_counter()
        with pytest.raises(ScenarioError, match="MAX_YAML"):
            load_scenario(str(files / name))
        assert time.perf_counter() - started < 2.0, name


def test_an_output_path_is_checked_by_trying_and_leaves_nothing_behind(tmp_path):
    from sct_drake.apps import arguments

    target = tmp_path / "replay.html"
    assert arguments.output_file(str(target)) == target and not target.exists()  # probed, then removed
    target.write_text("kept")
    arguments.check_output_file(target, "--html")
    assert target.read_text() == "kept"  # an existing file is opened for appending only
    assert arguments.check_output_directory(tmp_path / "new" / "out") == tmp_path / "new" / "out"
    assert list((tmp_path / "new" / "out").iterdir()) == []
