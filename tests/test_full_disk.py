"""A disk that fills up during a recording (a small tmpfs: needs root, as the multi-host
tests do): the recorder says so once and stops writing, the graph runs to its end,
bringup reports the failed recording, and --recover makes a valid bag of every chunk
that reached the disk."""

from __future__ import annotations

import os
import subprocess

import numpy as np
import pytest

from arm_control.bagdata import read_bag

from rosgraph import bringup, ros2

pytestmark = [
    pytest.mark.ros,
    pytest.mark.skipif(os.geteuid() != 0, reason="mounting a tmpfs needs root"),
]


@pytest.fixture
def small_disk(tmp_path):
    mount = tmp_path / "small"
    mount.mkdir()
    # 1.5 MiB: the q5 bag is about 2.4 MiB, so the disk fills during the run
    subprocess.run(["mount", "-t", "tmpfs", "-o", "size=1536k", "tmpfs", str(mount)], check=True)
    try:
        yield mount
    finally:
        subprocess.run(["umount", "-l", str(mount)], check=False)


def test_a_full_disk_stops_the_recording_not_the_graph(small_disk, tmp_path):
    bag = small_disk / "bag"
    res = bringup("q5_obstacle_avoidance", "--separate", "--record", str(bag))
    out = res.stdout + res.stderr
    # the graph ran to its end; the summary says the recording failed
    assert "s (reached)" in out, out[-4000:]
    assert "recording  FAILED" in out, out[-4000:]
    assert res.returncode != 0
    # bringup --quiet keeps the nodes' logs out: the recorder's own words are in stderr
    # when they are errors (rclpy logs errors to stderr)
    said = [line for line in out.splitlines() if "recording stopped at sim time" in line]
    assert len(said) == 1, said
    assert "No space left on device" in said[0] and "--recover" in said[0]
    # every chunk that reached the disk becomes a valid bag
    recovered = tmp_path / "recovered"
    rec = ros2("run", "arm_sim", "recorder", "--recover", str(bag), "--out", str(recovered))
    assert rec.returncode == 0, rec.stdout + rec.stderr
    run = read_bag(recovered)
    assert run.t.size > 500 and np.isfinite(run.q).all()
    assert run.t[-1] < 5.9  # it stops where the disk filled, well before the end
