"""The compile cache cannot go stale: an edit to an arm_sim kernel that an arm_control
kernel inlines is seen by the next run, and the same sources share one cache wherever
they are installed (arm_sim.jit).  What a kernel module depends on is read from its
imports: a new kernel module needs no list."""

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
from arm_control.tasks import obstacle_rows as rows
segs = np.array([[0.0, 0.0, 2.0, 0.0]])
P = np.array([[0.0, 0.5], [1.0, 0.5]])
out = np.zeros((1, 1 + 4))
rows.obstacle_rows(segs, False, False, 0.1, P, np.zeros(1), 1.0, 2.0, out)
stats = rows.obstacle_rows.stats
print(json.dumps({"err": out[0, 1 + kernels.ERR], "hits": sum(stats.cache_hits.values()),
                  "misses": sum(stats.cache_misses.values())}))
"""


def copy_packages(dest: Path) -> Path:
    for pkg in ("arm_msgs_py", "arm_sim", "arm_control"):
        shutil.copytree(SRC / pkg / pkg, dest / pkg, ignore=shutil.ignore_patterns("__pycache__"))
    return dest


def probe(pkgs: Path, cache: Path, code: str = PROBE) -> dict:
    env = {**os.environ, "PYTHONPATH": str(pkgs), "ARM_KERNEL_CACHE": str(cache)}
    res = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300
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
    kernels = pkgs / "arm_sim" / "kernels" / "geometry.py"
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


# a new kernel package, as a user adds one: a kernel module, a module of constants and a
# package __init__ that re-exports the kernel; another module inlines both through them
NEW_PACKAGE = {
    "kpkg/__init__.py": "from kpkg.base import scaled\n",
    "kpkg/consts.py": "FACTOR = 2.0\n",
    "kpkg/base.py": (
        "from arm_sim import jit\nfrom arm_sim.jit import njit\n\njit.register(__file__)\n\n\n"
        "@njit\ndef scaled(x):\n    return 3.0 * x\n"
    ),
    "kpkg/user.py": (
        "from arm_sim import jit\nfrom arm_sim.jit import njit\nfrom kpkg import scaled\n"
        "from kpkg.consts import FACTOR\n\njit.register(__file__)\n\n\n"
        "@njit\ndef twice(x):\n    return FACTOR * scaled(x)\n"
    ),
}
NEW_PROBE = """
import json
from kpkg import user
value = user.twice(1.0)
stats = user.twice.stats
print(json.dumps({"value": value, "hits": sum(stats.cache_hits.values()),
                  "misses": sum(stats.cache_misses.values())}))
"""


def test_a_new_kernel_modules_dependencies_come_from_its_imports(tmp_path):
    pkgs = copy_packages(tmp_path / "pkgs")
    for name, text in NEW_PACKAGE.items():
        (pkgs / name).parent.mkdir(exist_ok=True)
        (pkgs / name).write_text(text)
    cache = tmp_path / "cache"
    assert probe(pkgs, cache, NEW_PROBE) == {"value": 6.0, "hits": 0, "misses": 1}
    assert probe(pkgs, cache, NEW_PROBE) == {"value": 6.0, "hits": 1, "misses": 0}
    # the inlined kernel, reached through the package's __init__
    base = pkgs / "kpkg" / "base.py"
    base.write_text(base.read_text().replace("3.0 * x", "5.0 * x"))
    assert probe(pkgs, cache, NEW_PROBE) == {"value": 10.0, "hits": 0, "misses": 1}
    # a constant numba froze into the machine code
    (pkgs / "kpkg" / "consts.py").write_text("FACTOR = 4.0\n")
    assert probe(pkgs, cache, NEW_PROBE) == {"value": 20.0, "hits": 0, "misses": 1}
