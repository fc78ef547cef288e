#!/usr/bin/env python3
"""Stress test of the FMU binaries: many short host processes, counted by how they end.

Each child process is a minimal fmpy host (it imports fmpy and nothing of this
project): it reads an FMU's model description, instantiates it with a logger,
sets a bad parameter, initializes, makes two steps, reads an output, terminates,
frees the instance and exits normally, so the interpreter's and the FMU binary's
exit handlers run.  The children rotate through every FMU and a few bad parameters
each (JSBSimAircraft ``aircraft = 3``, ...), ``--workers`` at a time.

An *abort* is a child killed by a signal (negative exit code), exit code 134
(SIGABRT through a shell), or heap damage reported on stderr ("corrupted
double-linked list", "double free", ...) whatever the exit code.  These have
shown depending on the heap layout (e.g. the length of the venv's path), so run it
from the interpreters and install modes in question (``--python``).

    python tools/stress_fmu_processes.py                  # builds the FMUs into a temp dir
    python tools/stress_fmu_processes.py --fmus DIR -n 200 --python /tmp/abcd-efgh/bin/python

Exit status: 0 if every child exited 0 after its last call, 1 otherwise.
"""

from __future__ import annotations

import argparse
import collections
import json
import os
import subprocess
import sys
import tempfile
import time
import xml.etree.ElementTree as ET
import zipfile
from concurrent.futures import ThreadPoolExecutor, as_completed
from pathlib import Path

FMU_NAMES = ("PointMassAircraft", "WindField", "FlightPlan", "RendezvousGuidance",
             "JSBSimAircraft")

#: (FMU, label, bad parameters): each is rejected by the FMU (a logged error and a
#: non-OK exitInitializationMode or doStep), which is the path that crashed hosts.
CASES = [
    ("JSBSimAircraft", "aircraft = 3", {"aircraft": 3}),
    ("PointMassAircraft", "initial_airspeed = 1000", {"initial_airspeed": 1000.0}),
    ("WindField", "n_points = 40", {"n_points": 40}),
    ("JSBSimAircraft", "initial_airspeed = 260", {"aircraft": 1, "initial_airspeed": 260.0}),
    ("FlightPlan", "seg_1_duration = 0", {"n_segments": 1, "seg_1_duration": 0.0}),
    ("RendezvousGuidance", "kappa = 5000", {"kappa": 5000.0}),
    ("JSBSimAircraft", "737 trim fails at 20 km", {"aircraft": 2, "initial_altitude": 20000.0,
                                                  "initial_airspeed": 200.0, "airspeed_min": 150.0}),
    ("JSBSimAircraft", "bank_rate_max = 0", {"aircraft": 1, "bank_rate_max": 0.0}),
    ("PointMassAircraft", "turn_rate_tau = -1", {"turn_rate_tau": -1.0}),
    ("WindField", "breakpoints decreasing", {"n_points": 2, "east_bp_1": 5.0, "east_bp_2": 1.0}),
    ("RendezvousGuidance", "gain_min > gain_max", {"gain_min": 60.0}),
]

HEAP_DAMAGE = ("corrupted", "double free", "free(): invalid", "malloc(): ", "Segmentation fault",
               "Fatal Python error", "munmap_chunk")

#: The child process's script: fmpy replaying a list of FMI calls (nothing of this project).
CHILD = Path(__file__).resolve().with_name("fmpy_action_host.py")
#: Positions in the child's results of the calls whose non-OK status is the rejection.
REJECTING_CALLS = (3, 4, 5)     # exitInitializationMode, the first and the second doStep


def actions(fmu_dir: str, output: str, params: dict) -> list:
    """The child's FMI calls: instantiate with a logger, set up, enter Initialization
    Mode, set the bad parameters, exit it, two steps, read an output, terminate, free."""
    return [["load", "s", fmu_dir, fmu_dir], ["init", "s"], ["set", "s", params], ["exit", "s"],
            ["step", "s", 0.0, 0.0125], ["step", "s", 0.0125, 0.0125], ["get", "s", [output]],
            ["terminate", "s"], ["free", "s"]]


def fmu_table(fmu_dir: Path, unzip_root: Path) -> dict:
    """name -> (unzipped folder, its first Real output) of every FMU in fmu_dir."""
    dirs = {}
    for name in FMU_NAMES:
        path = fmu_dir / f"{name}.fmu"
        if not path.is_file():
            raise SystemExit(f"{path} does not exist (build the FMUs or leave out --fmus)")
        dest = unzip_root / name
        with zipfile.ZipFile(path) as zf:
            zf.extractall(dest)
        md = ET.parse(dest / "modelDescription.xml")   # fail early on a broken FMU
        output = next(v.get("name") for v in md.iter("ScalarVariable")
                      if v.get("causality") == "output" and v.find("Real") is not None)
        dirs[name] = (str(dest), output)
    return dirs


def run_one(python: str, fmu: tuple, params: dict, timeout: float) -> dict:
    t0 = time.perf_counter()
    try:
        proc = subprocess.run([python, str(CHILD)], capture_output=True, text=True,
                              input=json.dumps({"actions": actions(*fmu, params)}),
                              timeout=timeout)
        rc, out, err = proc.returncode, proc.stdout, proc.stderr
    except subprocess.TimeoutExpired:
        rc, out, err = "timeout", "", ""
    survived = out.strip().endswith("SURVIVED")
    rejected = None
    if survived:
        res = json.loads(out.strip().splitlines()[-2])
        statuses = [r["status"] for r in res["results"]]
        errors = sum(1 for status, _ in res["messages"] if status >= 3)
        rejected = errors > 0 and any(statuses[i] != "ok" for i in REJECTING_CALLS)
    damaged = [m for m in HEAP_DAMAGE if m in err]
    if rc == "timeout":
        kind = "timeout"
    elif (isinstance(rc, int) and (rc < 0 or rc == 134)) or damaged:
        kind = "abort"
    elif rc == 0 and survived:
        kind = "ok"
    else:
        kind = "failed"
    return {"kind": kind, "returncode": rc, "rejected": rejected, "damaged": damaged,
            "stderr": err[-800:], "seconds": time.perf_counter() - t0}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--fmus", type=Path, help="folder with the built FMUs (default: build "
                        "them into a temporary folder with fmus.build.build_fmus)")
    parser.add_argument("-n", type=int, default=500, help="number of processes (default 500)")
    parser.add_argument("--workers", type=int, default=2, help="processes at a time (default 2)")
    parser.add_argument("--python", default=sys.executable,
                        help="interpreter of the child processes (needs fmpy, and jsbsim for "
                             "JSBSimAircraft; default: this one)")
    parser.add_argument("--timeout", type=float, default=120.0, help="seconds per process")
    parser.add_argument("--json", type=Path, help="also write the counts and every non-ok "
                        "process to this file")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    args = parser.parse_args(argv)

    with tempfile.TemporaryDirectory(prefix="fmu_stress_") as tmp:
        tmp = Path(tmp)
        fmu_dir = args.fmus
        if fmu_dir is None:
            from fmus.build import build_fmus

            fmu_dir = tmp / "fmus"
            t0 = time.perf_counter()
            build_fmus(fmu_dir, FMU_NAMES)
            print(f"built the FMUs into a temporary folder in {time.perf_counter() - t0:.1f} s")
        dirs = fmu_table(fmu_dir, tmp / "unzipped")
        jobs = [CASES[i % len(CASES)] for i in range(args.n)]
        results = [None] * len(jobs)
        t0 = time.perf_counter()
        with ThreadPoolExecutor(max_workers=args.workers) as pool:
            futures = {pool.submit(run_one, args.python, dirs[fmu], params, args.timeout): i
                       for i, (fmu, label, params) in enumerate(jobs)}
            done = as_completed(futures)
            bar = None
            if not args.no_progress:
                from tqdm import tqdm

                bar = tqdm(total=len(jobs), unit="proc", desc="FMU processes", mininterval=0.5)
            aborts = 0
            for fut in done:
                i = futures[fut]
                results[i] = fut.result()
                aborts += results[i]["kind"] == "abort"
                if bar is not None:
                    bar.update(1)
                    bar.set_postfix(aborts=aborts)
            if bar is not None:
                bar.close()
        wall = time.perf_counter() - t0

    rows = collections.OrderedDict()
    for (fmu, label, _), res in zip(jobs, results):
        row = rows.setdefault((fmu, label), collections.Counter())
        row["runs"] += 1
        row[res["kind"]] += 1
        row["rejected"] += bool(res["rejected"])
        row["corrupted"] += any("corrupted" in m for m in res["damaged"])
    codes = collections.Counter(str(r["returncode"]) for r in results)
    cols = ("runs", "ok", "abort", "corrupted", "failed", "timeout", "rejected")
    head = f"{'FMU':<20} {'bad parameter':<24}" + "".join(f"{c:>10}" for c in cols)
    print(f"\n{len(results)} processes, {args.workers} at a time, {wall:.1f} s; python: "
          f"{args.python}")
    print(head)
    print("-" * len(head))
    total = collections.Counter()
    for (fmu, label), row in rows.items():
        total.update(row)
        print(f"{fmu:<20} {label:<24}" + "".join(f"{row[c]:>10}" for c in cols))
    print("-" * len(head))
    print(f"{'total':<45}" + "".join(f"{total[c]:>10}" for c in cols))
    print("exit codes: " + ", ".join(f"{c}: {n}" for c, n in sorted(codes.items())))
    print("(abort: killed by a signal, exit 134 or heap damage on stderr; corrupted: "
          "'corrupted' on stderr; rejected: the bad parameter was reported)")
    bad = [dict(r, fmu=j[0], case=j[1], index=i) for i, (j, r) in enumerate(zip(jobs, results))
           if r["kind"] != "ok"]
    for r in bad[:3]:
        print(f"\n#{r['index']} {r['fmu']} ({r['case']}): {r['kind']}, exit {r['returncode']}\n"
              f"{r['stderr'][-500:]}")
    if args.json:
        args.json.write_text(json.dumps({
            "processes": len(results), "workers": args.workers, "python": args.python,
            "seconds": wall, "total": dict(total), "exit_codes": dict(codes),
            "cases": [{"fmu": f, "case": c, **row} for (f, c), row in rows.items()],
            "not_ok": bad}, indent=1))
    return 0 if total["ok"] == total["runs"] else 1


if __name__ == "__main__":
    sys.exit(main())
