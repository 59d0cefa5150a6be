"""The soak's short version (make soak runs 30 minutes): real time at 1 kHz, recorded,
with the bridge and a client reading every topic, for 80 s.  Only what cannot depend on
the machine's speed is asserted: every node alive to the end, no descriptor leak, memory
within a bound, a valid bag."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tools"))

pytestmark = pytest.mark.ros


def test_a_short_soak(tmp_path, capsys):
    import soak

    result = soak.soak(minutes=80 / 60, every=20.0, bag=tmp_path / "bag")
    rows = result["rows"]
    assert result["alive_to_the_end"], result
    assert len(rows) >= 3, rows
    first, last = rows[0], rows[-1]
    assert set(first["rss_mib"]) == set(soak.NODES), first  # every node was there
    for node in soak.NODES:
        # no descriptor leak; memory within a bound (the simulator's latency window, 100k
        # samples, fills in the first 100 s: a few MiB)
        assert last["fds"][node] <= first["fds"][node] + 2, (node, first, last)
        assert last["rss_mib"][node] <= 1.25 * first["rss_mib"][node], (node, first, last)
    assert all(r["ticks"] > 0 for r in rows)  # it stepped in every interval
    assert (tmp_path / "bag" / "metadata.yaml").is_file()
    from arm_control.bagdata import read_bag

    assert read_bag(tmp_path / "bag").t.size > 10_000
