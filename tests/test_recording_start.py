"""The recorder's start rule (arm_sim.recording_start) and its parameters, pure; bringup
names the loop's topics."""

from __future__ import annotations

import pytest
import yaml

from arm_bringup.cli import parse_args
from arm_bringup.plan import Run
from arm_msgs_py import names
from arm_msgs_py.paramspec import ParamError
from arm_sim.recorder_params import RECORDER
from arm_sim.recording_start import RecordingStart

from rosgraph import FIXTURES


def test_joint_states_opens_once_every_topic_waited_for_has_a_publisher():
    start = RecordingStart([names.COMMANDS, names.SETPOINT])
    assert not start.open
    assert not start.matched(names.COMMANDS, 0)  # an unmatch, or no writer yet
    assert not start.matched(names.MARKERS, 1)  # not waited for
    assert not start.matched(names.COMMANDS, 1)
    assert start.describe() == names.SETPOINT
    assert start.matched(names.SETPOINT, 2)  # the last one: now
    assert start.open
    assert not start.matched(names.SETPOINT, 1)  # and only once
    assert not start.matched(names.COMMANDS, 0)  # a writer gone later does not close it


def test_nothing_to_wait_for_opens_at_once():
    assert RecordingStart([]).open
    assert RecordingStart([names.JOINT_STATES]).open  # never waits for itself


def _recorder(**values):
    return RECORDER.validate(values)


def test_the_recorder_refuses_waits_it_cannot_keep():
    assert _recorder(wait_for_publishers=[names.COMMANDS]).wait_for_publishers == (names.COMMANDS,)
    with pytest.raises(ParamError, match="not among the recorded topics"):
        _recorder(topics=[names.JOINT_STATES], wait_for_publishers=[names.COMMANDS])
    with pytest.raises(ParamError, match="must be recorded and not waited for"):
        _recorder(topics=[names.COMMANDS], wait_for_publishers=[names.COMMANDS])
    with pytest.raises(ParamError, match="must be recorded and not waited for"):
        _recorder(wait_for_publishers=[names.JOINT_STATES])


def _recorder_overrides(*argv):
    run = Run(parse_args([str(FIXTURES / "q5_obstacle_avoidance.yaml"), *argv]))
    try:
        return yaml.safe_load(run.override_file.read_text())["recorder"]["ros__parameters"]
    finally:
        run.tmp.cleanup()


@pytest.mark.parametrize("local", [["--separate"], [], ["--in-process"]])
def test_bringup_has_its_recorder_wait_for_the_loop_topics(tmp_path, local):
    p = _recorder_overrides("--record", str(tmp_path / "bag"), *local)
    assert p["wait_for_publishers"] == sorted([names.COMMANDS, names.TASK_ERRORS, names.SETPOINT])


def test_a_recording_without_joint_states_waits_for_nothing(tmp_path):
    extra = tmp_path / "topics.yaml"
    extra.write_text("recorder:\n  ros__parameters:\n    topics: [/arm/joint_commands]\n")
    p = _recorder_overrides("--record", str(tmp_path / "bag"), "--params", str(extra))
    assert p["wait_for_publishers"] == []
