"""The compile cache cannot go stale: an edit to an arm_sim kernel that an arm_control
kernel inlines is seen by the next run, and the same sources share one cache wherever
they are installed (arm_sim.jit)."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src"

# obstacle_rows (arm_control) inlines closest_point (arm_sim): the end effector at
# (1, 0.5) above a wall on y = 0 from x = 0 to 2, barrier distance 0.1 -> d_b - d = -0.4
PROBE = """
import json
import numpy as np
from arm_control import kernels
segs = np.array([[0.0, 0.0, 2.0, 0.0]])
P = np.array([[0.0, 0.5], [1.0, 0.5]])
out = np.zeros((1, 1 + 4))
kernels.obstacle_rows(segs, False, False, 0.1, P, np.zeros(1), 1.0, 2.0, out)
stats = kernels.obstacle_rows.stats
print(json.dumps({"err": out[0, 1 + kernels.ERR], "hits": sum(stats.cache_hits.values()),
                  "misses": sum(stats.cache_misses.values())}))
"""


def copy_packages(dest: Path) -> Path:
    for pkg in ("arm_msgs_py", "arm_sim", "arm_control"):
        shutil.copytree(SRC / pkg / pkg, dest / pkg, ignore=shutil.ignore_patterns("__pycache__"))
    return dest


def probe(pkgs: Path, cache: Path) -> dict:
    env = {**os.environ, "PYTHONPATH": str(pkgs), "ARM_KERNEL_CACHE": str(cache)}
    res = subprocess.run(
        [sys.executable, "-c", PROBE], env=env, capture_output=True, text=True, timeout=300
    )
    assert res.returncode == 0, res.stderr
    return json.loads(res.stdout.strip().splitlines()[-1])


def test_an_edited_inlined_kernel_is_recompiled(tmp_path):
    pkgs = copy_packages(tmp_path / "pkgs")
    cache = tmp_path / "cache"
    first = probe(pkgs, cache)
    assert first["err"] == -0.4 and first["misses"] == 1  # compiled
    again = probe(pkgs, cache)
    assert again["err"] == -0.4 and again["hits"] == 1 and again["misses"] == 0  # cached
    # move the closest point of every segment interior 0.2 m up: the distance shrinks
    kernels = pkgs / "arm_sim" / "kernels.py"
    text = kernels.read_text()
    old = "return seg[0] + s * ax, seg[1] + s * ay, False"
    assert text.count(old) == 1
    kernels.write_text(text.replace(old, "return seg[0] + s * ax, seg[1] + s * ay + 0.2, False"))
    edited = probe(pkgs, cache)
    assert edited["misses"] == 1 and edited["hits"] == 0  # compiled afresh
    assert abs(edited["err"] - (-0.2)) < 1e-12  # and it runs the edit


def test_the_same_sources_share_one_cache_wherever_they_are(tmp_path):
    cache = tmp_path / "cache"
    a = probe(copy_packages(tmp_path / "a"), cache)
    b = probe(copy_packages(tmp_path / "b"), cache)  # another place, as install/ is
    assert a["misses"] == 1 and b["hits"] == 1 and b["misses"] == 0
    assert a["err"] == b["err"]
