"""bringup's stop: SIGINT, then SIGTERM, then SIGKILL, and the summary says which node
needed more than SIGINT, and why."""

from __future__ import annotations

import signal
import subprocess
import sys

from arm_bringup.supervise import GRACE_S, signal_out

IGNORES_SIGINT = "import signal, time; signal.signal(signal.SIGINT, signal.SIG_IGN); time.sleep(60)"


def test_a_process_that_ignores_sigint_is_terminated_and_named():
    procs = {
        "stubborn": subprocess.Popen([sys.executable, "-c", IGNORES_SIGINT]),
        "polite": subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"]),
    }
    try:
        import time

        time.sleep(1.0)  # both have started (the handler is installed)
        escalated = signal_out(procs)
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.kill()
    assert procs["stubborn"].returncode == -signal.SIGTERM
    assert procs["polite"].returncode != 0 and "polite" not in escalated
    assert escalated == {"stubborn": f"SIGTERM: still running {GRACE_S:g} s after SIGINT"}
