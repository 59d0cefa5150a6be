"""Fill the compile cache of the numeric core: ``python -m arm_control.warm_cache``.

The kernels are compiled by numba on first use and cached on disk under a key
of their sources (:mod:`arm_sim.jit`: the tests and the installed nodes share
it, and an edited kernel is compiled afresh); ``make build`` runs this once so
that no node and no test pays the compile time.  It builds every assignment scenario's simulator
and controller and runs each one's per-tick path (the nodes' warm-up) and a
short offline run, then prints how long that took: the first-run compile time
in a fresh build, a fraction of a second with a warm cache.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from arm_control.offline import NODES, run_scenario
from arm_sim.scenario import check_scenario, load_scenario

__all__ = ["main"]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="warm_cache", description=__doc__.split("\n\n")[0])
    parser.add_argument("scenarios", nargs="+", help="scenario files to warm the kernels with")
    args = parser.parse_args(argv)
    t0 = time.perf_counter()
    for path in args.scenarios:
        scen = load_scenario(Path(path))
        built = check_scenario(scen, required=NODES)
        built["simulator"].physics.warm_up()
        built["controller"].controller.warm_up()
        run_scenario(scen, duration=0.01)
    print(f"warm_cache: compile cache ready in {time.perf_counter() - t0:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
