"""Ctrl-C at random moments of real ``rendezvous run`` processes.

Starts ``rendezvous run SCENARIO`` N times (one process per trial), sends each one
SIGINT after a random delay drawn uniformly between 0 and the duration of an
uninterrupted run of the same command (measured first), and prints for every trial:
the exit status, where the interrupt landed (the ``error`` of ``summary.json``),
whether ``results.csv`` is complete up to the interruption (it parses, every row has
the header's columns, times go up by one communication step from 0, and its last
time is the summary's ``sim_time_s``), whether ``summary.json`` says the run was
interrupted (``ending`` and ``error``), and whether stderr holds a traceback or
click's "Aborted!".  A SIGINT in the first few tens of milliseconds lands in the
interpreter's own start-up, before any of rendezvous's code runs (before Python
installs its handler the signal ends the process; during the site import, with an
editable install, Python prints a KeyboardInterrupt traceback): such a trial is
marked as such and counts as failed.  A SIGINT sent once the run has written its
outputs and decided its exit status (Python's shutdown, the last tenth of a second)
is ignored by design, so that exit status and summary.json agree: such a trial
(exit 0 or 1 with the matching ``ending``, nothing on stderr) is shown and drawn
again.  A trial whose process ended before its signal was sent is
drawn again.  The last line counts the trials that passed every check.

    python tools/sigint_run.py --count 30 --seed 1

Exit status 0 if every trial passed, 1 otherwise.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def _sigint_default():
    # the child gets Python's KeyboardInterrupt handler even when this script was
    # started with SIGINT ignored (a background job, nohup)
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def command(args, out: Path) -> list:
    exe = shutil.which("rendezvous") or str(Path(sys.executable).with_name("rendezvous"))
    return [exe, "run", args.scenario, "--quiet", "--fmus", str(args.fmus), "--out", str(out)]


def check_csv(path: Path, summary: dict, step: float) -> str:
    """"" if results.csv is complete up to the interruption, else what is wrong."""
    if not path.is_file():
        return "no results.csv"
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    if not rows or rows[0][:1] != ["time_s"]:
        return "no header"
    header, data = rows[0], rows[1:]
    bad = [i for i, r in enumerate(data) if len(r) != len(header)]
    if bad:
        return f"row {bad[0] + 1} has {len(data[bad[0]])} of {len(header)} fields"
    try:
        times = [float(r[0]) for r in data]
        [float(x) for r in data for x in r]
    except ValueError as exc:
        return f"unparseable value ({exc})"
    for i, t in enumerate(times):
        if abs(t - i * step) > 1e-9 * max(1.0, t):
            return f"row {i + 1}: time {t} s, expected {i * step} s"
    sim = summary.get("sim_time_s")
    if data and sim is not None and abs(times[-1] - sim) > 1e-9 * max(1.0, sim):
        return f"last time {times[-1]} s but summary sim_time_s {sim} s"
    if not data and sim:
        return f"no rows but summary sim_time_s {sim} s"
    return ""


def trial(args, out: Path, delay: float):
    """(returncode, stderr, ended_before_signal)"""
    proc = subprocess.Popen(command(args, out), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, preexec_fn=_sigint_default)
    try:
        proc.wait(timeout=delay)
        early = True
    except subprocess.TimeoutExpired:
        early = False
        proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=600)
    return proc.returncode, err.decode("utf-8", "replace"), early


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--count", type=int, default=30, help="interrupted runs (default 30)")
    ap.add_argument("--seed", type=int, default=1, help="random seed of the delays")
    ap.add_argument("--scenario", default="fig2", help="scenario to run (default fig2)")
    ap.add_argument("--step", type=float, default=0.0125,
                    help="the scenario's communication step, s (default 0.0125, fig2's)")
    ap.add_argument("--fmus", type=Path, default=Path("fmus"),
                    help="folder of the built FMUs (default fmus)")
    ap.add_argument("--keep", type=Path, help="keep the trials' output folders here")
    args = ap.parse_args(argv)
    rng = random.Random(args.seed)
    work = Path(tempfile.mkdtemp(prefix="sigint_run_")) if args.keep is None else args.keep
    work.mkdir(parents=True, exist_ok=True)

    t0 = time.perf_counter()
    probe = subprocess.run(command(args, work / "uninterrupted"), capture_output=True)
    duration = time.perf_counter() - t0
    print(f"uninterrupted run: exit {probe.returncode}, {duration:.2f} s wall; "
          f"load {os.getloadavg()[0]:.2f}; delays uniform in [0, {duration:.2f}] s")
    print(f"{'#':>3} {'delay s':>8} {'exit':>5}  {'csv':<8} {'summary':<12} {'stderr':<8} where")
    passed = 0
    starts = 0
    lates = 0
    done = 0
    redrawn = 0
    while done < args.count:
        delay = rng.uniform(0.0, duration)
        out = work / f"trial_{done + 1:02d}"
        shutil.rmtree(out, ignore_errors=True)
        code, err, early = trial(args, out, delay)
        if early:
            redrawn += 1
            continue
        summary = {}
        try:
            summary = json.loads((out / "summary.json").read_text())
        except (OSError, ValueError) as exc:
            summary_state = f"missing ({type(exc).__name__})"
        else:
            ok = summary.get("ending") == "interrupted" and \
                str(summary.get("error", "")).startswith("interrupted")
            summary_state = "interrupted" if ok else f"ending={summary.get('ending')!r}"
        csv_problem = check_csv(out / "results.csv", summary, args.step) if summary else \
            "not checked"
        rows = None
        if (out / "results.csv").is_file():
            rows = (out / "results.csv").read_bytes().count(b"\n") - 1
        late = code in (0, 1) and summary.get("ending") == (
            "rendezvous" if code == 0 else "stop time") and not err.strip()
        if late:    # sent once the run had written its outputs and decided its exit
            lates += 1
            print(f"  - {delay:8.3f} {code:>5}  ignored: sent after the run had written its "
                  f"outputs and decided its exit (ending {summary['ending']!r}); drawn again")
            continue
        dirty = "Traceback" in err or "Aborted" in err or "KeyboardInterrupt" in err
        done += 1
        startup = not out.exists() and (code == -signal.SIGINT and not err.strip() or
                                        (dirty and "cosim" not in err))
        good = code == 130 and not csv_problem and summary_state == "interrupted" and not dirty
        passed += good
        where = summary.get("error") or (err.strip().splitlines() or ["-"])[-1]
        csv_state = "complete" if not csv_problem else "BAD"
        if startup:
            starts += 1
            where = ("killed by SIGINT itself" if not err.strip() else
                     "KeyboardInterrupt") + " in the interpreter's start-up, before any " \
                "rendezvous code ran (a shell shows " + \
                f"{128 + signal.SIGINT if code < 0 else code})"
        print(f"{done:>3} {delay:8.3f} {code:>5}  {csv_state:<8} {summary_state:<12} "
              f"{'TRACEBACK' if dirty else 'clean':<8} {where} ({rows} rows)"
              + (f" -- {csv_problem}" if csv_problem else ""))
    print(f"{passed} of {args.count} interrupted runs exited 130 with a complete results.csv "
          f"and a summary.json saying interrupted ({redrawn} delays redrawn: the run had "
          f"ended; {lates} sent after its ending was decided); {starts} landed in the "
          f"interpreter's start-up; outputs in {work}")
    if args.keep is None:
        shutil.rmtree(work, ignore_errors=True)
    return 0 if passed == args.count else 1


if __name__ == "__main__":
    sys.exit(main())
