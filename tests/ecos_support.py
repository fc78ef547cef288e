"""Test helpers over Ecos: a plain trajectory in the Ecos worker, and the ``ecos``
program (C++, no Python) on an exported SSP."""

from __future__ import annotations

import csv
import os
import shutil
import subprocess
import tempfile
from pathlib import Path
from typing import Sequence

from cosim.interop.ecos import executables, host_environment, run_worker
from cosim.interop.ssp import PARAMETER_SET
from cosim.master import MasterResult


def trajectory(case, ssp_path: str | Path, record: Sequence[str], record_every: int = 1,
               proxy: bool = False, logs: Path | None = None) -> MasterResult:
    """Step ``case``'s SSP in Ecos to ``case.stop_time`` and return the recorded
    variables (no stop condition), in a worker process pinned to one core."""
    result, _ = run_worker({"mode": "trajectory", "case": case,
                             "ssp": str(Path(ssp_path).resolve()), "record": list(record),
                             "record_every": record_every, "proxy": proxy}, keep=logs)
    return result


def csv_config(variables: Sequence[str]) -> str:
    """An Ecos CSV configuration (``--csvConfig``) that logs ``instance.variable``s.

    Ecos logs a listed variable name for every listed instance that has it."""
    by_instance: dict[str, list[str]] = {}
    for ref in variables:
        inst, var = ref.split(".", 1)
        by_instance.setdefault(inst, []).append(var)
    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             '<ecos:CsvConfig xmlns:ecos="http://github.com/Ecos-platform/ecos">',
             '  <ecos:components>']
    for inst, names in by_instance.items():
        lines.append(f'    <ecos:component name="{inst}">')
        lines += [f'      <ecos:variable name="{n}"/>' for n in names]
        lines.append('    </ecos:component>')
    lines += ['  </ecos:components>', '</ecos:CsvConfig>', '']
    return "\n".join(lines)


def run_program(ssp_path: str | Path, step: float, stop_time: float,
                variables: Sequence[str] = (), timeout: float = 600.0) -> tuple[subprocess.CompletedProcess, dict | None]:
    """Run the SSP with the ``ecos`` executable (a C++ program, not Python):
    ``ecos simulate --path SSP --stepSize h --stopTime T --parameterSet scenario
    --noParallel``, in a temporary folder, pinned to one core.

    Returns the completed process and the CSV columns it wrote ({"iterations",
    "time", "instance.variable": [...]}, values as Ecos printed them: 6 decimals),
    or None when it wrote none.  ``stop_time`` is passed as T + h/2: the program
    stops once ``t + h > T`` on its running-sum time."""
    ssp_path = Path(ssp_path).resolve()
    tmp = Path(tempfile.mkdtemp(prefix="rendezvous-ecos-"))
    try:
        exe = executables(tmp / "bin")["ecos"]
        cmd = [str(exe), "simulate", "--path", str(ssp_path), "--stepSize", repr(step),
               "--stopTime", repr(stop_time + step / 2), "--noParallel",
               "--parameterSet", PARAMETER_SET]
        if variables:
            (tmp / "csv.xml").write_text(csv_config(variables))
            cmd += ["--csvConfig", str(tmp / "csv.xml")]
        cpus = sorted(os.sched_getaffinity(0))
        proc = subprocess.run(cmd, cwd=tmp, env=host_environment(tmp, exe.parent),
                              capture_output=True, text=True, timeout=timeout,
                              preexec_fn=lambda: os.sched_setaffinity(0, {cpus[0]}))
        out = tmp / f"{ssp_path.stem}.csv"
        columns = _read_ecos_csv(out) if out.is_file() else None
        return proc, columns
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _read_ecos_csv(path: Path) -> dict:
    with open(path, newline="") as f:
        rows = list(csv.reader(f, skipinitialspace=True))
    header = [h.split("[", 1)[0].replace("::", ".", 1) for h in rows[0]]
    columns = {h: [] for h in header}
    for row in rows[1:]:
        for h, v in zip(header, row):
            columns[h].append(float(v))
    return columns
