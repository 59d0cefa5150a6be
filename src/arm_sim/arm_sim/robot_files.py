"""Where a robot's files are: ``package://`` URIs resolved as ROS resolves them.

``package://<package>/<path>`` is ``<prefix>/share/<package>/<path>`` for the first
prefix that has it: those of ``$AMENT_PREFIX_PATH`` (a ROS install, the workspace), then
the ``cmeel.prefix`` of every ``sys.path`` entry (where PyPI's robot packages, such as
example-robot-data with the Franka Panda and the UR arms, install their ``share/``).
Standard library only.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

__all__ = ["RobotFileError", "package_prefixes", "resolve"]

SCHEME = "package://"


class RobotFileError(ValueError):
    """A robot file that is not there; the message says where it was looked for."""


def package_prefixes() -> list[Path]:
    """The prefixes searched for ``share/<package>``, in order."""
    out = [Path(p) for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    out += [Path(p) / "cmeel.prefix" for p in sys.path if p and (Path(p) / "cmeel.prefix").is_dir()]
    return out


def resolve(uri: str | os.PathLike) -> Path:
    """The file a path or ``package://`` URI names (``file://`` too); RobotFileError if it
    is not there."""
    text = os.fspath(uri)
    if text.startswith("file://"):
        text = text[len("file://") :]
    if not text.startswith(SCHEME):
        path = Path(text).expanduser()
        if not path.is_file():
            raise RobotFileError(f"{text}: no such file")
        return path
    package, _, rest = text[len(SCHEME) :].partition("/")
    if not package or not rest:
        raise RobotFileError(f"{text}: expected package://<package>/<path>")
    prefixes = package_prefixes()
    for prefix in prefixes:
        path = prefix / "share" / package / rest
        if path.is_file():
            return path
    known = [p for p in prefixes if (p / "share" / package).is_dir()]
    where = (
        f"found the package in {[str(p) for p in known]} but not the file"
        if known
        else (
            f"no prefix has share/{package} (searched $AMENT_PREFIX_PATH and the Python "
            f"environment's cmeel.prefix: {[str(p) for p in prefixes]})"
        )
    )
    raise RobotFileError(f"{text}: {where}")
