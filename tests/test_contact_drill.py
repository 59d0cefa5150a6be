"""The contact drill through the graph (config/drills/q5_lose_barrier.yaml): Q5 in the
MuJoCo engine, the stack loses its barrier at 1.5 s (bringup.set_parameters); the arm
hits the wall, stops and leans on it; the bag has the contact force, the markers the
contact points and arrows, /diagnostics the contact ticks."""

from __future__ import annotations

import json
import subprocess

import numpy as np
import pytest
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from arm_bringup.cli import parse_args
from arm_bringup.plan import Run
from arm_control.bagdata import read_bag
from arm_control.metrics import clearances, compute_metrics, run_obstacles
from arm_control.offline import run_scenario
from arm_msgs_py import names
from arm_msgs_py.paramspec import ParamError

from rosgraph import FIXTURES, ROOT, bringup

DRILL = ROOT / "config" / "drills" / "q5_lose_barrier.yaml"
FOXGLOVE = ROOT / "tools" / "foxglove-check"


def _path_titles(data, out, monkeypatch) -> list[str]:
    """The title of path.png of a run, as plot_run draws it."""
    from arm_control import plots

    titles, save = [], plots._save

    def spy(fig, path):
        if path.stem == "path":
            titles.extend(ax.get_title() for ax in fig.axes)
        return save(fig, path)

    monkeypatch.setattr(plots, "_save", spy)
    plots.plot_run(data, out)
    return titles


def test_the_path_plot_says_whether_the_arm_kept_out_of_the_band(tmp_path, monkeypatch):
    """Offline (no contact forces), the drill's path is titled with the time it entered
    the safety band, and Q5's with how close it came while it kept out."""
    drill = run_scenario(FIXTURES / "q5_obstacle_avoidance.yaml", params=[DRILL], duration=3.0)
    ee, links = clearances(drill, run_obstacles(drill))
    closest = np.minimum(ee, links.min(axis=1))
    entered = drill.t[np.flatnonzero(closest < 0.1)[0]]
    assert entered > 1.5
    titles = _path_titles(drill, tmp_path / "drill", monkeypatch)
    assert titles == [f"end-effector path: inside the safety band from {entered:.2f} s"]
    q5 = run_scenario(FIXTURES / "q5_obstacle_avoidance.yaml")
    ee, links = clearances(q5, run_obstacles(q5))
    assert _path_titles(q5, tmp_path / "q5", monkeypatch) == [
        f"end-effector path around the obstacle (closest {np.minimum(ee, links.min(axis=1)).min():.3f} m)"
    ]


@pytest.mark.ros
def test_the_drill_hits_the_wall_stops_and_leans_on_it(tmp_path, monkeypatch):
    bag = tmp_path / "drill"
    res = bringup(
        "q5_obstacle_avoidance", "--separate", "--params", str(DRILL), "--record", str(bag)
    )
    assert res.returncode == 0, res.stdout + res.stderr
    assert "controller task_stack := ['operational', 'posture']: set" in res.stderr
    run = read_bag(bag)
    # the stack switch lands on the tick of 1.5 s (the simulator holds it till it is made)
    segs = run.stack_segments()
    assert [s.task_stack for s in segs] == [
        ("obstacle", "operational", "posture"),
        ("operational", "posture"),
    ]
    assert 1.5 <= segs[1].start < 1.5 + 1e-3, segs[1].start
    # and the offline loop, with the same overlay, is the same run: every state to 1e-9
    offline = run_scenario(FIXTURES / "q5_obstacle_avoidance.yaml", params=[DRILL])
    assert offline.t.size == run.t.size
    np.testing.assert_allclose(run.q, offline.q, atol=1e-9)
    np.testing.assert_allclose(run.qd, offline.qd, atol=1e-9)
    # (without the switch the run is another: the change is what the two agree on)
    unswitched = run_scenario(FIXTURES / "q5_obstacle_avoidance.yaml")
    assert np.abs(unswitched.q - run.q).max() > 1e-3
    # before it: no contact; after: the wall stops the arm, which leans on it to the end
    f = np.hypot(*run.contact_force.T)
    assert np.all(f[run.t < segs[1].start] == 0.0)
    assert np.all(f[run.t > run.t[-1] - 1.0] > 5.0)
    # no link crosses the wall, and the surfaces sink into each other by at most 5 mm
    _, links = clearances(run, run_obstacles(run))
    assert links.min() >= 0.04 + 0.01 - 5e-3, links.min()
    m = compute_metrics(run)["obstacles"]["contact"]
    assert m["first_contact_s"] > segs[1].start and m["peak_force_N"] > 5.0
    # the path plot says what happened: the first contact, at its time
    titles = _path_titles(run, tmp_path / "plots", monkeypatch)
    assert titles == [f"end-effector path: contact at {m['first_contact_s']:.2f} s"]
    # the markers drew the contacts, and /diagnostics counted them
    namespaces, contact_ticks = set(), 0
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        wanted = [c for c in reader.connections if c.topic in (names.MARKERS, names.DIAGNOSTICS)]
        for conn, _, raw in reader.messages(connections=wanted):
            msg = reader.deserialize(raw, conn.msgtype)
            if conn.topic == names.MARKERS:
                namespaces |= {mk.ns for mk in msg.markers if len(mk.points) or mk.action == 2}
                continue
            for st in msg.status:
                for kv in st.values:
                    if kv.key == "contact_ticks":
                        contact_ticks = max(contact_ticks, int(kv.value))
    assert {"contacts", "contact_forces"} <= namespaces
    assert contact_ticks > 1000
    # Foxglove's own parsers decode every contact message (as its plot reads them)
    res = subprocess.run(
        ["node", str(FOXGLOVE / "decode.mjs"), str(next(bag.glob("*.mcap")))],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=FOXGLOVE,
    )
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr
    ch = json.loads(res.stdout)["channels"][names.CONTACT_FORCE]
    assert ch["messages"] > 1000 and ch["decoded"] == ch["messages"], ch


@pytest.mark.parametrize(
    "entry, message",
    [
        ("1.5 controler task_stack [joint]", "'controler' is not a node of this run"),
        ("1.5 controller task_stak [joint]", "no parameter 'task_stak'.*task_stack"),
        ("1.5 simulator engine native", "engine is read-only.*scenario instead"),
        ("1.5 controller task_stack [jump]", "jump"),
        ("soon controller task_stack [joint]", "expected 'T NODE NAME VALUE'"),
        ("1.5 controller", "expected 'T NODE NAME VALUE'"),
        ("-1 controller task_stack [joint]", "finite and >= 0"),
        ("0 controller task_stack [joint]", "must be > 0 s.*in the scenario"),
    ],
)
def test_bad_parameter_changes_are_refused_before_anything_starts(tmp_path, entry, message):
    extra = tmp_path / "changes.yaml"
    extra.write_text(f'bringup:\n  ros__parameters:\n    set_parameters: ["{entry}"]\n')
    args = parse_args([str(FIXTURES / "q5_obstacle_avoidance.yaml"), "--params", str(extra)])
    with pytest.raises(ParamError, match=message):
        Run(args)
