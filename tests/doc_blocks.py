"""The fenced code blocks of the project's markdown documents, for the tests that run
them (tests/test_docs.py lists which test runs each python block)."""

from __future__ import annotations

import re
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def blocks(document: str | Path, language: str) -> list[str]:
    """The ``language`` code blocks of ``document`` (a path, or relative to the
    repository), in order."""
    path = document if isinstance(document, Path) else REPO / document
    return re.findall(rf"```{language}\n(.*?)```", path.read_text(encoding="utf-8"), flags=re.S)
