"""The user-facing documents: the README stays a short entry point whose quick start
works on a fresh clone, and every relative link in README.md and docs/ points at a file
that exists."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
README = REPO / "README.md"
DOCS = sorted((REPO / "docs").glob("*.md"))
MAX_README_LINES = 400


def _blocks(text: str, language: str) -> list[str]:
    return re.findall(rf"```{language}\n(.*?)```", text, flags=re.S)


def test_the_readme_is_short():
    lines = README.read_text(encoding="utf-8").count("\n")
    assert lines <= MAX_README_LINES, f"README.md has {lines} lines (at most {MAX_README_LINES})"


def test_the_quick_start_goes_from_a_clone_to_the_tests():
    text = README.read_text(encoding="utf-8")
    section = text.split("\n## Quick start\n", 1)[1].split("\n## ", 1)[0]
    (block,) = _blocks(section, "sh")
    steps = ["git clone ", "cd rendezvous-fmi", "python3 -m venv .venv", ". .venv/bin/activate",
             "pip install .", "rendezvous run", 'pip install ".[test]"', "pytest"]
    at = [block.find(step) for step in steps]
    assert -1 not in at, dict(zip(steps, at))
    assert at == sorted(at), "the quick start's steps are out of order"


def test_the_quick_starts_venv_is_ignored_by_git():
    ignored = (REPO / ".gitignore").read_text(encoding="utf-8").split("\n")
    assert ".venv/" in ignored, ".venv/ is not in .gitignore"


@pytest.mark.parametrize("doc", [README, *DOCS], ids=lambda p: p.name)
def test_relative_links_point_at_files(doc):
    text = doc.read_text(encoding="utf-8")
    for target in re.findall(r"\]\(([^)#:\s]+)(?:#[^)]*)?\)", text):
        assert (doc.parent / target).exists(), f"{doc.name} links to {target}, which is missing"
