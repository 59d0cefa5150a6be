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
