"""The test suite's domain: one that no other participant on this machine uses.  A
participant started on a domain makes the probe see it in use, and free again once it
has gone (tests/rosgraph.domain_in_use)."""

from __future__ import annotations

import os
import subprocess
import sys
import time

import pytest

from rosgraph import domain_id, domain_in_use

pytestmark = pytest.mark.ros

PARTICIPANT = (
    "import rclpy, sys, time; rclpy.init(); n = rclpy.create_node('stray'); "
    "print('up', flush=True); sys.stdin.read()"
)


def _until(pred, timeout: float) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if pred():
            return True
        time.sleep(0.1)
    return pred()


def test_a_domain_with_a_participant_is_in_use_and_free_once_it_has_gone():
    # a free domain above the suite's range (1-200): never this run's
    other = next((d for d in range(201, 233) if not domain_in_use(d)), None)
    assert other is not None, "every domain from 201 to 232 is in use on this machine"
    env = dict(os.environ, ROS_DOMAIN_ID=str(other), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    proc = subprocess.Popen(
        [sys.executable, "-c", PARTICIPANT], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
        env=env, text=True,
    )  # fmt: skip
    try:
        assert proc.stdout.readline().strip() == "up"
        assert _until(lambda: domain_in_use(other), 30.0)
        assert domain_id() != other  # this run's domain was chosen once, before
    finally:
        proc.stdin.close()
        proc.wait(timeout=30)
    assert _until(lambda: not domain_in_use(other), 30.0)
