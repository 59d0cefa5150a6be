"""The README and the guides: they render (balanced code fences), every relative link
and picture exists, the README stays an overview, and what it quotes is true."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from arm_control.controller import Controller

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md", ROOT / "CHANGELOG.md", *sorted((ROOT / "docs").glob("*.md"))]


@pytest.mark.parametrize("path", DOCS, ids=lambda p: p.name)
def test_fences_are_balanced_and_links_exist(path):
    text = path.read_text()
    lines = text.splitlines()
    fences = [ln for ln in lines if ln.lstrip().startswith("```")]
    assert len(fences) % 2 == 0, f"{path.name}: an unclosed code fence"
    inline = [ln for ln in lines if "```" in ln and not ln.lstrip().startswith("```")]
    assert not inline, f"{path.name}: a fence inside a line breaks CommonMark: {inline}"
    for link in re.findall(r"\]\(([^)#\s]+)", text):
        if not link.startswith(("http://", "https://")):
            assert (path.parent / link).exists(), f"{path.name}: {link} does not exist"


def test_the_readme_is_an_overview_with_the_two_commands_first():
    text = (ROOT / "README.md").read_text()
    assert len(text.splitlines()) <= 250
    first = text.index("```bash")
    assert "make demo" in text[first : first + 200] and "make test" in text[first : first + 300]


def test_the_rejection_the_readme_quotes_is_the_real_one():
    text = (ROOT / "README.md").read_text()
    quoted = re.search(r"Setting parameter failed: (.*?)\['joint', \.\.\.\]", text).group(1)
    ctrl = Controller.from_params({"task_stack": ["joint"]})
    with pytest.raises(ValueError) as exc:
        ctrl.reconfigure({"task_stack": ["orientation", "flying"]})
    assert str(exc.value).startswith(quoted), (quoted, str(exc.value))


PACKAGES = ("arm_msgs_py", "arm_sim", "arm_control", "arm_bringup")
NAMED = re.compile(r"`([^`\n]+)`")
DOTTED = re.compile(r"\b((?:" + "|".join(PACKAGES) + r")(?:\.\w+)+)")


def _console_scripts(package: str) -> set[str]:
    setup = (ROOT / "src" / package / "setup.py").read_text()
    return set(re.findall(r'"(\w+) = [\w.]+:\w+"', setup))


def _make_targets() -> set[str]:
    text = (ROOT / "Makefile").read_text()
    return set(re.findall(r"^([\w.-]+):", text, re.M)) | set(
        t for line in re.findall(r"^\.PHONY:(.*)$", text, re.M) for t in line.split()
    )


def _resolves(dotted: str) -> bool:
    """``arm_x.mod`` or ``arm_x.mod.Name[.attr]``: a module, then attributes of it."""
    import importlib

    parts = dotted.split(".")
    for cut in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:cut]))
        except ImportError:
            continue
        for name in parts[cut:]:
            if not hasattr(obj, name):
                return False
            obj = getattr(obj, name)
        return True
    return False


@pytest.mark.parametrize("path", DOCS, ids=lambda p: p.name)
def test_every_module_command_file_and_make_target_the_docs_name_exists(path):
    """What a reader would type or open: the modules and names in code spans, the
    `ros2 run` commands, the make targets and the repository's files."""
    text = path.read_text()
    problems = []
    spans = NAMED.findall(text)
    blocks = re.findall(r"```\w*\n(.*?)```", text, re.S)
    for span in spans:
        for dotted in DOTTED.findall(span):
            if not _resolves(dotted.rstrip(".")):
                problems.append(f"module or name {dotted!r}")
        m = re.fullmatch(r"((?:config|docs|tests|tools|bench|src)/[\w./-]+)", span.strip())
        if m and not any(c in m.group(1) for c in "*<>") and not (ROOT / m.group(1)).exists():
            problems.append(f"file {m.group(1)!r}")
    targets = _make_targets()
    for chunk in [*spans, *blocks]:
        for pkg, exe in re.findall(r"ros2 run (\w+) (\w+)", chunk):
            if pkg in PACKAGES and exe not in _console_scripts(pkg):
                problems.append(f"ros2 run {pkg} {exe}")
        for target in re.findall(r"(?<![\w-])make ([a-z][\w-]*)", chunk):
            if target not in targets:
                problems.append(f"make {target}")
    assert not problems, f"{path.name} names what does not exist: {sorted(set(problems))}"


def test_the_docs_check_finds_what_is_not_there(tmp_path, monkeypatch):
    bad = tmp_path / "bad.md"
    bad.write_text(
        "`arm_sim.nowhere` and `arm_sim.stepping.NoSuchCore`, `config/none.yaml`,\n"
        "`ros2 run arm_sim flying`, `make fly`; `arm_sim.stepping.SteppingCore` is there\n"
    )
    with pytest.raises(AssertionError) as exc:
        test_every_module_command_file_and_make_target_the_docs_name_exists(bad)
    for what in ("arm_sim.nowhere", "NoSuchCore", "config/none.yaml", "flying", "make fly"):
        assert what in str(exc.value), what
    assert "SteppingCore'" not in str(exc.value).replace("NoSuchCore'", "")


# how the product was made, not what it is: work rounds, tracker issues, the source
# document by its working name ("the seed": a random generator's seed is fine), and
# paths a clone does not have (a relative path that leaves the repository, /work, /tmp)
JARGON = re.compile(
    r"\brounds? \d+|\bissues? #?\d+|\bthe seed\b|\bseed's\b|\bseed (?:scenario|assignment|document|result)"
    r"|/work/|/tmp/\w",
    re.I,
)
RELATIVE = re.compile(r"(?<![\w.])((?:\.\./)+(?:[\w./-]*[\w/-])?)")
# the product's own files besides the guides: comments and docstrings a user reads
SPOKEN = [
    *DOCS,
    *sorted((ROOT / "config").rglob("*.yaml")),
    *sorted((ROOT / "src").rglob("*.py")),
    *sorted((ROOT / "src").rglob("package.xml")),
    ROOT / "Makefile",
    ROOT / "rosdep.yaml",
]


def _jargon(path: Path) -> list[str]:
    where = path.relative_to(ROOT) if path.is_relative_to(ROOT) else path.name
    found = []
    for k, line in enumerate(path.read_text().splitlines(), start=1):
        found += [f"{where}:{k}: {m.group(0)!r}" for m in JARGON.finditer(line)]
        for m in RELATIVE.finditer(line):
            target = (path.parent / m.group(1)).resolve()
            if not target.is_relative_to(ROOT):
                found.append(f"{where}:{k}: {m.group(1)!r} is outside the repository")
    return found


def test_the_docs_speak_of_the_product():
    problems = [p for path in SPOKEN for p in _jargon(path)]
    assert not problems, "\n".join(problems)


def test_the_jargon_check_finds_each_kind(tmp_path):
    bad = ROOT / "docs" / "_jargon_check.md"  # inside the repository, as a guide is
    bad.write_text(
        "Since round 8 it holds (issue 21); the seed's Q4, see ../../shared/seed.\n"
        "The rounded corner, a random seed: 4, and ../config/sweeps are fine.\n"
    )
    try:
        found = _jargon(bad)
    finally:
        bad.unlink()
    assert [f.split(": ", 1)[1] for f in found] == [
        "'round 8'", "'issue 21'", "'the seed'", "'../../shared/seed' is outside the repository"
    ], found  # fmt: skip
