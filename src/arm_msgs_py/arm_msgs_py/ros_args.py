"""A process's ROS arguments, checked before rcl reads them (pure: PyYAML only).

rcl refuses a params file it cannot open or parse with ``RCLError: failed to
initialize rcl: Couldn't parse params file`` and a traceback, naming neither the
file nor the fault.  Every executable of the product checks its ``--params-file``
arguments first and says which file and why, exiting with status 2 (a usage
error), before rcl starts.
"""

from __future__ import annotations

from collections.abc import Sequence

__all__ = ["namespace_of", "params_file_problems", "params_files"]


def _option_values(args: Sequence[str], options: tuple[str, ...]) -> list[str]:
    """The value after each of ``options`` among the ROS arguments of ``args`` (those
    after each ``--ros-args``, up to its ``--``), in order; "" for one with none."""
    out: list[str] = []
    inside = False
    args = list(args)
    for i, a in enumerate(args):
        if a == "--ros-args":
            inside = True
        elif a == "--":
            inside = False
        elif inside and a in options:
            out.append(args[i + 1] if i + 1 < len(args) else "")
    return out


def params_files(args: Sequence[str]) -> list[str]:
    """The ``--params-file`` paths among the ROS arguments of ``args``."""
    return _option_values(args, ("--params-file",))


def namespace_of(args: Sequence[str]) -> str:
    """The namespace ``-r __ns:=NS`` (``--remap``) of the ROS arguments of ``args`` puts
    the node in (the last one; ``/`` without)."""
    ns = "/"
    for rule in _option_values(args, ("-r", "--remap")):
        if rule.startswith("__ns:="):
            ns = rule[len("__ns:=") :] or "/"
    return ns


def params_file_problems(args: Sequence[str]) -> list[str]:
    """One line per ``--params-file`` of ``args`` that rcl would refuse: missing,
    unreadable, not YAML, or not sections of ``ros__parameters``; and, in a namespace,
    node sections that would silently apply to no node (rcl matches a section to the
    node's full name: ``simulator`` is ``/simulator``, never ``/left/simulator``)."""
    import yaml

    ns = namespace_of(args)
    problems = []
    for path in params_files(args):
        if not path:
            problems.append("--params-file: a path must follow it")
            continue
        try:
            with open(path) as fh:
                doc = yaml.safe_load(fh)
        except FileNotFoundError:
            problems.append(f"--params-file {path}: no such file")
            continue
        except OSError as exc:
            problems.append(f"--params-file {path}: cannot be read ({exc.strerror})")
            continue
        except yaml.YAMLError as exc:
            where = getattr(exc, "problem_mark", None)
            line = f" (line {where.line + 1})" if where is not None else ""
            problems.append(f"--params-file {path}: not valid YAML{line}: {exc}")
            continue
        if not isinstance(doc, dict) or not doc:
            problems.append(
                f"--params-file {path}: expected sections 'NODE: ros__parameters: ...' "
                f"(or '/**:'), got {type(doc).__name__}"
            )
            continue
        bad = [str(k) for k, v in doc.items() if not _has_parameters(v)]
        if bad:
            problems.append(
                f"--params-file {path}: section(s) {bad} have no 'ros__parameters:' mapping "
                "(the form is 'NODE: ros__parameters: NAME: VALUE')"
            )
        bare = sorted(str(k) for k in doc if ns != "/" and not str(k).startswith(("/", "*")))
        if bare:
            problems.append(
                f"--params-file {path}: section(s) {bare} name nodes of the root namespace, "
                f"and this node runs in {ns} (-r __ns:={ns}), so rcl would give it none of "
                f"their parameters: name them {ns}/{bare[0]} (or /**/{bare[0]}, any "
                "namespace), as bringup --namespace does"
            )
    return problems


def _has_parameters(section) -> bool:
    """A node's section (``ros__parameters``), or a namespace holding node sections."""
    if not isinstance(section, dict):
        return False
    if "ros__parameters" in section:
        return isinstance(section["ros__parameters"], (dict, type(None)))
    return bool(section) and all(_has_parameters(v) for v in section.values())
