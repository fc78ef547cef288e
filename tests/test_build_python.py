"""A Python older than the project supports is refused in one line, before anything
of the project runs: ``rendezvous`` (the command line), ``import cosim`` and the FMU
build (``import fmus``)."""

from __future__ import annotations

import glob
import re
import subprocess
from pathlib import Path

import pytest

import fmus

CHECKOUT = Path(__file__).resolve().parents[1]


def _old_pythons():
    found = []
    for exe in sorted(glob.glob("/root/.pyenv/versions/3.*/bin/python3")):
        version = tuple(int(x) for x in Path(exe).parents[1].name.split(".")[:2])
        if (3, 6) <= version < fmus.MIN_PYTHON:
            found.append(exe)
    return found


def test_the_minimum_is_pyprojects():
    text = (CHECKOUT / "pyproject.toml").read_text()
    wanted = re.search(r'requires-python\s*=\s*">=(\d+)\.(\d+)"', text)
    assert tuple(int(x) for x in wanted.groups()) == fmus.MIN_PYTHON


@pytest.mark.parametrize("python", _old_pythons(), ids=lambda p: Path(p).parents[1].name)
@pytest.mark.parametrize("module", ["cosim.cli", "fmus.build"])
def test_an_old_python_is_refused_in_one_line(tmp_path, python, module):
    version = Path(python).parents[1].name
    proc = subprocess.run([python, "-c", f"import {module}"], capture_output=True, text=True,
                          cwd=tmp_path, env={"PYTHONPATH": str(CHECKOUT)}, timeout=60)
    assert proc.returncode == 1
    assert proc.stderr.strip().splitlines() == [
        f"rendezvous-fmi needs Python 3.11 or newer; this is Python {version} ({python})"]

