"""Smoke test of tools/stress_fmu_processes.py (the stress script of issue 10): ten
short FMU processes on the session's FMUs, none of them aborting."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("fmpy")

SCRIPT = Path(__file__).resolve().parents[1] / "tools" / "stress_fmu_processes.py"


def test_ten_stress_processes_on_the_built_fmus_do_not_abort(fmus, tmp_path):
    fmu_dir = next(iter(fmus.values())).path.parent
    out = tmp_path / "stress.json"
    proc = subprocess.run([sys.executable, str(SCRIPT), "--fmus", str(fmu_dir), "-n", "10",
                           "--no-progress", "--json", str(out)],
                          capture_output=True, text=True, timeout=300)
    assert out.is_file(), proc.stdout[-2000:] + proc.stderr[-2000:]
    summary = json.loads(out.read_text())
    assert summary["processes"] == 10
    assert summary["total"].get("abort", 0) == 0, proc.stdout[-3000:]
    # every case's bad parameter was reported, and every process exited 0
    assert summary["total"]["rejected"] == 10, proc.stdout[-3000:]
    assert summary["exit_codes"] == {"0": 10}, proc.stdout[-3000:]
    assert proc.returncode == 0
    assert "total" in proc.stdout and "abort" in proc.stdout
