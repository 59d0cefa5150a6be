"""``ros2 run arm_sim bringup``: the former name of ``ros2 run arm_bringup bringup``.

Kept for one release: it says so once and runs ``arm_bringup bringup`` with the same
arguments (found in the ament index, as ``ros2 run`` finds it: arm_sim never imports
the package above it).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

__all__ = ["main"]


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    for prefix in filter(None, os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep)):
        path = Path(prefix, "lib", "arm_bringup", "bringup")
        if path.is_file() and os.access(path, os.X_OK):
            print(
                "bringup: 'ros2 run arm_sim bringup' is now 'ros2 run arm_bringup bringup' "
                "(this alias goes in the next release)",
                file=sys.stderr,
            )
            sys.stderr.flush()
            os.execv(str(path), [str(path), *argv])
    print(
        "bringup: arm_bringup is not in the ament index (AMENT_PREFIX_PATH): is the "
        "workspace built and its environment active (source .venv/bin/activate)?",
        file=sys.stderr,
    )
    return 2


if __name__ == "__main__":
    raise SystemExit(main())
