"""analyze: metrics and plots from a bag; clear errors for what is not a bag."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from arm_control.analyze import main as analyze_main
from arm_control.analyze import plot_run
from arm_control.offline import run_scenario

FIXTURES = Path(__file__).resolve().parent / "fixtures"  # the tests' own scenarios
SCENARIOS = Path(__file__).resolve().parents[1] / "config" / "scenarios"


@pytest.mark.ros
def test_analyze_a_recorded_q5_run(q5_bag, tmp_path, capsys):
    out = tmp_path / "analysis"
    assert analyze_main([str(q5_bag), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "obstacle > operational > posture" in printed and "kept" in printed
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["obstacles"]["inside_safety_distance"] is False
    assert metrics["obstacles"]["min_distance_m"] > metrics["obstacles"]["safety_distance_m"]
    assert metrics["tasks"]["operational"]["final_error"] < 5e-3
    for name in ("torques", "task_errors", "operational", "path", "clearance"):
        png = out / f"{name}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name


@pytest.mark.parametrize(
    ("scenario", "plots"),
    [
        ("q2_joint_space", {"joint", "torques", "task_errors"}),
        ("q3_operational_space", {"operational", "torques", "task_errors"}),
        ("q4_task_hierarchy", {"orientation", "hierarchy", "torques", "task_errors"}),
        (
            "q5_obstacle_avoidance",
            {"operational", "hierarchy", "path", "clearance", "torques", "task_errors"},
        ),
        (
            "redundant_7link",
            {
                "operational",
                "hierarchy",
                "path",
                "clearance",
                "torques",
                "task_errors",
                "joint_limits",
            },
        ),
    ],
)
def test_plots_for_each_scenario_from_an_offline_run(tmp_path, scenario, plots, monkeypatch):
    """Each plot is drawn from the run's own data: the torques are the applied torques,
    a desired-and-actual panel draws the setpoint and the coordinate computed from the
    joint angles (angles in degrees), and every axis says its quantity and unit."""
    import math

    import numpy as np

    from arm_control import plots as figures

    drawn = {}
    save = figures._save

    def spy(fig, path):
        drawn[path.stem] = [
            (ax.get_title(), ax.get_xlabel(), ax.get_ylabel(), {ln.get_label(): np.asarray(ln.get_ydata(), float) for ln in ax.get_lines()})
            for ax in fig.axes
        ]  # fmt: skip
        return save(fig, path)

    monkeypatch.setattr(figures, "_save", spy)
    data = run_scenario(FIXTURES / f"{scenario}.yaml", duration=1.0)
    paths = plot_run(data, tmp_path)
    assert {p.stem for p in paths} == plots
    assert all(p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for p in paths)
    for name, axes in drawn.items():
        assert axes[0][0], name  # a title
        for _, _, ylabel, _ in axes:
            assert "[" in ylabel and "]" in ylabel, (name, ylabel)  # a unit
    for j, (label, y) in enumerate(sorted(drawn["torques"][0][3].items())):
        np.testing.assert_array_equal(y, data.tau[:, j], err_msg=label)
    tracked = {"joint": "joint", "operational": "operational", "orientation": "orientation"}
    for stem in plots & set(tracked):
        for _, _, ylabel, lines in drawn[stem]:
            coord = ylabel.split()[0]
            scale = 180.0 / math.pi if ylabel.endswith("[deg]") else 1.0
            np.testing.assert_allclose(lines["desired"], data.setpoint[coord][:, 0] * scale)
            if coord.startswith("joint"):
                actual = data.q[:, int(coord[5:]) - 1]
            else:
                actual = data.ee[:, ("theta", "x", "y").index(coord)]
            np.testing.assert_allclose(lines["actual"], actual * scale, atol=1e-9)


def test_analyze_says_clearly_what_is_wrong(tmp_path, capsys):
    assert analyze_main([str(tmp_path / "nope")]) == 2
    assert "no such bag" in capsys.readouterr().err
    (tmp_path / "empty").mkdir()
    assert analyze_main([str(tmp_path / "empty")]) == 2
    assert "not a bag" in capsys.readouterr().err
    (tmp_path / "junk").mkdir()
    (tmp_path / "junk" / "junk.mcap").write_bytes(b"not an mcap file")
    assert analyze_main([str(tmp_path / "junk")]) == 2
    assert "cannot read" in capsys.readouterr().err


def test_analyze_a_bag_without_joint_states(tmp_path, capsys):
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_JAZZY)
    bag = tmp_path / "clock_only"
    with Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conn = w.add_connection("/clock", "rosgraph_msgs/msg/Clock", typestore=ts)
        Clock = ts.types["rosgraph_msgs/msg/Clock"]
        Time = ts.types["builtin_interfaces/msg/Time"]
        w.write(
            conn,
            1,
            ts.serialize_cdr(Clock(clock=Time(sec=0, nanosec=1)), "rosgraph_msgs/msg/Clock"),
        )
    assert analyze_main([str(bag)]) == 2
    assert "/joint_states" in capsys.readouterr().err


@pytest.mark.ros
def test_a_hand_recorded_run_with_a_stack_switch_is_analysed_per_segment(tmp_path, ros_node):
    """Nodes and recorder started by hand (no scenario files for the recorder): the bag
    describes itself through /arm/configuration, and a stack switched mid-run splits the
    analysis into two segments, each with its own stack and metrics."""
    import numpy as np
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    from arm_control.bagdata import read_bag
    from arm_control.metrics import compute_metrics, format_table

    from rosgraph import recorder, ros2, scenario_node, stop_all, wait_for_clock

    scen = FIXTURES / "q4_task_hierarchy.yaml"
    bag = tmp_path / "bag"
    # every topic, no scenario_files, the loop's topics waited for: as the README does
    rec = recorder(
        tmp_path, bag, None, wait_for="[/arm/joint_commands, /arm/task_errors, /arm/setpoint]"
    )
    ctrl = scenario_node("arm_control", "controller", tmp_path, scen)
    traj = scenario_node("arm_control", "trajectory", tmp_path, scen)
    sim = scenario_node(
        "arm_sim", "simulator", tmp_path, scen,
        "wait_for_subscribers:=3", "mode:=realtime",
    )  # fmt: skip
    try:
        assert sim.wait_for("starting", 60), sim.text()
        ok = ros2("param", "set", "/controller", "task_stack", "[posture]")
        assert ok.returncode == 0 and "Set parameter successful" in ok.stdout, ok.stdout + ok.stderr
        assert ctrl.wait_for("task stack: posture")
        # two more seconds with the new stack, however long the CLI took (on a loaded
        # core, seconds): the run ends on that event, not at a fixed time
        assert wait_for_clock(ros_node, 2.0, timeout=120, after=True), sim.text()
    finally:
        codes = stop_all(sim, ctrl, traj, rec)
    assert codes == [0, 0, 0, 0]
    data = read_bag(bag)
    assert data.configured_by == "/arm/configuration"
    assert data.params["simulator"]["arm.link_lengths"] == [1.0, 1.0, 1.0]
    segs = data.stack_segments()
    assert [s.task_stack for s in segs] == [("orientation", "posture"), ("posture",)]
    # the switch, read independently: the first task-errors message with the new stack
    switch = None
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        conns = [c for c in reader.connections if c.topic == "/arm/task_errors"]
        rows = []
        for conn, _, raw in reader.messages(connections=conns):
            msg = reader.deserialize(raw, conn.msgtype)
            t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
            rows.append((t, [n.split("/")[0] for n in msg.name], np.array(msg.position)))
    rows.sort(key=lambda r: r[0])
    switch = next(t for t, tasks, _ in rows if tasks == ["posture"] * 3)
    assert 0.0 < switch < data.t[-1] - 1.0 and segs[1].start == pytest.approx(switch, abs=1e-9)
    metrics = compute_metrics(data)
    first, second = metrics["segments"]
    assert first["task_stack"] == ["orientation", "posture"] and second["task_stack"] == ["posture"]
    assert set(first["tasks"]) == {"orientation", "posture"} and set(second["tasks"]) == {"posture"}
    assert second["start_s"] == pytest.approx(switch, abs=1e-9)
    # over the states the bag holds (on a loaded machine the recorder can miss a few)
    held = {int(round(t * 1e9)) for t in data.t}
    posture = np.array(
        [
            np.linalg.norm(e)
            for t, _, e in rows
            if t >= switch - 1e-12 and int(round(t * 1e9)) in held
        ]
    )
    assert second["tasks"]["posture"]["rms_error"] == pytest.approx(
        float(np.sqrt(np.mean(posture**2))), rel=1e-9
    )
    assert "segment 2:" in format_table(metrics)
    # the plots of a bringup bag, from the bag alone
    paths = plot_run(data, tmp_path / "plots")
    assert {p.stem for p in paths} == {"torques", "task_errors", "orientation", "hierarchy"}


def _drawn(monkeypatch):
    """Every figure plot_run saves, by name, before it is closed."""
    from arm_control import plots as figures

    figs = {}
    save = figures._save

    def spy(fig, path):
        fig.canvas.draw()
        figs[path.stem] = {
            "titles": [ax.get_title() for ax in fig.axes],
            "texts": [t.get_text() for ax in fig.axes for t in ax.texts],
            "lines": [{ln.get_label(): ln for ln in ax.get_lines()} for ax in fig.axes],
            "ylabels": [ax.get_ylabel() for ax in fig.axes],
        }
        return save(fig, path)

    monkeypatch.setattr(figures, "_save", spy)
    return figs


def test_after_a_switch_each_level_names_the_task_of_each_stretch(tmp_path, monkeypatch):
    """A stack switched at 0.5 s: each panel of hierarchy.png names what its level held
    in each stretch, draws each task only where it ran, and the switch line carries the
    new stack."""
    import numpy as np

    from arm_control.rundata import Segment

    figs = _drawn(monkeypatch)
    data = run_scenario(FIXTURES / "q4_task_hierarchy.yaml", duration=1.0)
    first = data.params["controller"]
    second = {**first, "task_stack": ["posture", "orientation"]}
    data.segments = [
        Segment(0.0, ("orientation", "posture"), first),
        Segment(0.5, ("posture", "orientation"), second),
    ]
    plot_run(data, tmp_path)
    h = figs["hierarchy"]
    assert h["titles"] == [
        "level 1: orientation to 0.5 s, posture from 0.5 s (dashed: reference)",
        "level 2: posture to 0.5 s, orientation from 0.5 s (dashed: reference)",
    ]
    assert "posture > orientation" in h["texts"]  # the switch line, labelled
    theta = h["lines"][0]["orientation: theta"].get_ydata()
    after = data.t >= 0.5 - 1e-12
    assert np.isnan(theta[after]).all() and np.isfinite(theta[~after]).all()
    assert h["ylabels"] == ["[deg]", "[deg]"]


def test_angle_errors_are_in_degrees_in_the_table_as_in_the_plots(tmp_path, monkeypatch):
    """One angle unit for a reader: the table's posture row is in deg, the degrees of
    the JSON's rad, as task_errors.png draws it; a mixed task gets a row per unit."""
    import math

    import numpy as np

    from arm_control.metrics import compute_metrics, format_table

    figs = _drawn(monkeypatch)
    data = run_scenario(FIXTURES / "q4_task_hierarchy.yaml", duration=1.0)
    plot_run(data, tmp_path)
    m = compute_metrics(data)["tasks"]["posture"]
    assert m["unit"] == "rad" and m["parts"]["deg"]["final_error"] == pytest.approx(
        math.degrees(m["final_error"]), rel=1e-12
    )
    row = next(
        ln for ln in format_table(compute_metrics(data)).splitlines() if ln.startswith("posture ")
    )
    assert row.split()[1] == "deg" and float(row.split()[4]) == pytest.approx(
        math.degrees(m["final_error"]), rel=1e-3
    )
    k = figs["task_errors"]["titles"].index("posture: X_des - X")
    assert figs["task_errors"]["ylabels"][k] == "error [deg]"
    drawn = np.array([ln.get_ydata()[-1] for ln in figs["task_errors"]["lines"][k].values()])
    assert np.linalg.norm(drawn) == pytest.approx(m["parts"]["deg"]["final_error"], rel=1e-9)
    q3 = compute_metrics(run_scenario(FIXTURES / "q3_operational_space.yaml", duration=0.3))
    parts = q3["tasks"]["operational"]["parts"]  # theta, x, y
    assert set(parts) == {"m", "deg"}
    table = format_table(q3).splitlines()
    i = next(k for k, ln in enumerate(table) if ln.startswith("operational "))
    assert table[i].split()[1] == "m" and table[i + 1].split()[0] == "deg"


def test_no_label_leaves_the_image(tmp_path, monkeypatch):
    """Every title, label and legend of every plot of a four-link run past an obstacle is
    inside its PNG (the path plot's legend beside the plane once pushed its y label off),
    and each level of its hierarchy is drawn in its own unit."""
    import struct

    import yaml

    from arm_control import plots as figures

    needed, ylabels, save = {}, {}, figures._save

    def spy(fig, path):
        fig.tight_layout()
        fig.set_dpi(figures.DPI)
        box = fig.get_tightbbox(fig.canvas.get_renderer())  # every artist, in inches
        needed[path.stem] = (box.width * figures.DPI, box.height * figures.DPI)
        ylabels[path.stem] = [ax.get_ylabel() for ax in fig.axes]
        return save(fig, path)

    monkeypatch.setattr(figures, "_save", spy)
    doc = yaml.safe_load((SCENARIOS / "q5_obstacle_avoidance.yaml").read_text())
    common = doc["/**"]["ros__parameters"]
    common["arm"] = {
        "link_lengths": [0.8, 0.8, 0.7, 0.7], "link_masses": [1.0, 0.8, 0.6, 0.4],
        "com_fractions": [0.5] * 4, "link_inertias": [0.05, 0.04, 0.025, 0.016], "gravity": 9.81,
    }  # fmt: skip
    for name in ("viscous", "coulomb", "static"):
        common["friction"][name] = common["friction"][name] + [common["friction"][name][-1]]
    common["torque_limits"] = [150.0, 80.0, 40.0, 20.0]
    common["initial_positions"] = [-0.7, 1.0, 0.5, 0.3]
    scen = tmp_path / "four.yaml"
    scen.write_text(yaml.safe_dump(doc))
    paths = plot_run(run_scenario(scen, duration=0.5), tmp_path / "plots")
    assert "path" in {p.stem for p in paths}
    # the barrier's level is its distances [m], the posture's the joint angles [deg]
    assert ylabels["hierarchy"] == ["[m]", "[m]", "[deg]"]
    for p in paths:
        width, height = struct.unpack(">II", p.read_bytes()[16:24])  # the PNG's IHDR
        w, h = needed[p.stem]
        assert width >= w - 1 and height >= h - 1, (p.stem, (width, height), (w, h))
