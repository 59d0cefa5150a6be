"""The package direction, read from the code: arm_msgs_py <- arm_sim <- arm_control <-
arm_bringup.  Every import of every module (at the top or inside a function) is an
arrow; one that points up the stack, or to a package its package.xml does not declare,
fails with the file and the line."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
ORDER = ["arm_msgs_py", "arm_sim", "arm_control", "arm_bringup"]


def _imports(path: Path):
    tree = ast.parse(path.read_text(), str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name.split(".")[0]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            yield node.lineno, node.module.split(".")[0]


def _modules(package: str):
    return sorted((ROOT / "src" / package / package).rglob("*.py"))


def test_every_package_of_the_order_is_there_and_nothing_else():
    assert sorted(p.name for p in (ROOT / "src").iterdir() if p.is_dir()) == sorted(ORDER)


@pytest.mark.parametrize("package", ORDER)
def test_no_import_points_up_the_stack(package):
    rank = ORDER.index(package)
    wrong = [
        f"{path.relative_to(ROOT)}:{line} imports {target}"
        for path in _modules(package)
        for line, target in _imports(path)
        if target in ORDER and ORDER.index(target) > rank
    ]
    assert not wrong, "\n".join(wrong)


@pytest.mark.parametrize("package", ORDER)
def test_every_arm_package_imported_is_declared_in_package_xml(package):
    xml = (ROOT / "src" / package / "package.xml").read_text()
    declared = set(re.findall(r"<exec_depend>(\w+)</exec_depend>", xml))
    used = {t for path in _modules(package) for _, t in _imports(path) if t in ORDER}
    assert used - {package} <= declared, (
        f"{package}/package.xml lacks {used - {package} - declared}"
    )


def test_a_wrong_arrow_is_found():
    """The check itself: an import of arm_control in arm_sim is an arrow up the stack."""
    probe = ROOT / "src" / "arm_sim" / "arm_sim" / "bringup.py"
    src = probe.read_text() + "\ndef _x():\n    from arm_control import composed\n"
    tree_targets = {t for _, t in _imports_of_text(src)}
    assert "arm_control" in tree_targets


def _imports_of_text(text: str):
    import tempfile

    with tempfile.NamedTemporaryFile("w", suffix=".py", delete=False) as fh:
        fh.write(text)
    try:
        yield from _imports(Path(fh.name))
    finally:
        Path(fh.name).unlink()


def test_the_installed_workspace_is_the_code_in_src():
    """The graph tests run what ros2 run starts (install/): rosgraph refuses to start a
    process while it differs from src/ (make test builds first), with the fix."""
    from rosgraph import stale_install

    assert stale_install() == [], "run `make build`: install/ is older than src/"


MAX_LINES = 400  # a file past this holds more than one concern: split it


def test_no_source_file_is_over_the_line_budget():
    long = {
        str(f.relative_to(ROOT)): n
        for f in sorted((ROOT / "src").rglob("*.py"))
        if (n := len(f.read_text().splitlines())) > MAX_LINES
    }
    assert not long, f"over {MAX_LINES} lines (split by concern): {long}"
