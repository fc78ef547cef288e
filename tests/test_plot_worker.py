"""The command's output path made faster (issue 14): results.csv written column-wise
with the same bytes, and the figures drawn in a worker process
(:mod:`cosim.plot_worker`) with the same files and the same errors as in-process."""

from __future__ import annotations

import csv
import errno
import io
import math
import os
import signal
import sys
import threading
from concurrent.futures import ThreadPoolExecutor

import pytest
from click.testing import CliRunner

from cosim import cli, plot_worker, report
from cosim.units import FT


def _write_csv_value_by_value(path, columns):
    """results.csv as written before the column-wise writer: csv module, repr(v / f)."""
    names = list(columns)
    header, factors = zip(*(report.column_name(n) for n in names))
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(header)
        for row in zip(*(columns[n] for n in names)):
            w.writerow([repr(v / f) for v, f in zip(row, factors)])


EDGE_VALUES = [0.0, -0.0, 1.0, -1.5, 1e-300, 5e-324, -1.7976931348623157e308, math.inf,
               -math.inf, math.nan, 0.1 + 0.2, 123456789.123456789, 2.0 ** 53 + 1.0]


@pytest.mark.parametrize("mode", [0.0, 1])    # floats only; and a column of ints
def test_results_csv_has_the_bytes_of_the_value_by_value_writer(tmp_path, mode):
    n = len(EDGE_VALUES)
    columns = {"time": [0.0125 * i for i in range(n)],
               "receiver.east": EDGE_VALUES,                 # ft: divided by FT
               "receiver.heading": EDGE_VALUES[::-1],        # deg
               "guidance.mode": [mode + i for i in range(n)],  # nd: factor 1.0
               "guidance.gain": [x * 3.0 for x in EDGE_VALUES]}
    _write_csv_value_by_value(tmp_path / "old.csv", columns)
    report.write_csv(tmp_path / "new.csv", columns)
    new = (tmp_path / "new.csv").read_bytes()
    assert new == (tmp_path / "old.csv").read_bytes()
    assert repr(-11125.2 / FT) not in new.decode()      # a real check: the values differ
    assert new.decode().splitlines()[0].startswith("time_s,receiver_east_ft,")


def test_results_csv_of_an_empty_run_is_the_header(tmp_path):
    report.write_csv(tmp_path / "r.csv", {"time": [], "receiver.east": []})
    assert (tmp_path / "r.csv").read_text() == "time_s,receiver_east_ft\n"


def _columns(n=50):
    t = [0.5 * i for i in range(n)]
    cols = {"time": t}
    for who, k in (("receiver", 1.0), ("tanker", -1.0)):
        cols[f"{who}.east"] = [k * 100.0 * x for x in t]
        cols[f"{who}.north"] = [k * 10.0 * x * x for x in t]
        cols[f"{who}.heading"] = [0.01 * x for x in t]
    for name in ("rz_east", "rz_north", "heading_rate_cmd", "acceleration_cmd"):
        cols[f"guidance.{name}"] = [math.sin(x) for x in t]
    cols["guidance.gain"] = [2.0] * n       # not plotted: not sent to the worker
    return cols


@pytest.fixture(autouse=True)
def _one_thread():
    """:func:`plot_worker.start` forks only in a process of one thread (as
    ``rendezvous run`` is when it starts the worker).  A progress bar of an earlier test
    in this process may have left tqdm's monitor thread running, a Dask client of an
    earlier test (tests/test_sweep*.py: under xdist they may run first in this worker)
    distributed's offload thread, which lives as long as its process: stop both."""
    import tqdm
    monitor = getattr(tqdm.tqdm, "monitor", None)
    if monitor is not None:
        monitor.exit()          # sets its event and joins it
        tqdm.tqdm.monitor = None
    dask_utils = sys.modules.get("distributed.utils")
    offload = getattr(dask_utils, "_offload_executor", None)
    if offload is not None and offload._threads:
        # in its place a pool like it, whose thread starts when a Dask client next needs it
        offload.shutdown(wait=True)
        dask_utils._offload_executor = ThreadPoolExecutor(
            max_workers=1, thread_name_prefix="Dask-Offload")
    yield


def _worker():
    worker = plot_worker.start()
    # on Linux, in a process of one thread (as rendezvous run, as this suite) it forks
    assert worker is not None, [t.name for t in threading.enumerate()]
    return worker


def test_the_worker_draws_both_figures_whole(tmp_path):
    worker = _worker()
    try:
        worker.draw(tmp_path, _columns(), "t", 2.0, 2.0)
        worker.wait()
    finally:
        worker.close()
    for name in plot_worker.FIGURES:
        data = (tmp_path / name).read_bytes()
        assert data.startswith(b"\x89PNG") and data.endswith(b"IEND\xaeB`\x82")
    assert not list(tmp_path.glob(".*.tmp"))
    assert not worker._process.is_alive() and worker._process.exitcode == 0


def test_only_the_plotted_series_are_sent():
    assert set(report.PLOTTED) == {"time", "receiver.east", "receiver.north",
                                   "receiver.heading", "tanker.east", "tanker.north",
                                   "tanker.heading", "guidance.rz_east", "guidance.rz_north",
                                   "guidance.heading_rate_cmd", "guidance.acceleration_cmd"}


def test_an_os_error_of_the_worker_is_raised_as_that_os_error(tmp_path):
    worker = _worker()
    try:
        worker.draw(tmp_path / "gone", _columns(), "t", 2.0, 2.0)
        with pytest.raises(OSError) as info:
            worker.wait()
    finally:
        worker.close()
    assert info.value.errno == errno.ENOENT


def test_another_error_of_the_worker_is_a_figure_error_naming_it(tmp_path):
    cols = _columns()
    del cols["time"]
    worker = _worker()
    try:
        worker.draw(tmp_path, cols, "t", 2.0, 2.0)
        with pytest.raises(plot_worker.FigureError, match="KeyError: 'time'"):
            worker.wait()
    finally:
        worker.close()
    assert not list(tmp_path.glob(".*.tmp"))


def test_a_worker_that_dies_is_a_figure_error_with_its_exit_code(tmp_path):
    worker = _worker()
    try:
        os.kill(worker._process.pid, signal.SIGKILL)
        worker._process.join(10)
        worker.draw(tmp_path, _columns(), "t", 2.0, 2.0)
        with pytest.raises(plot_worker.FigureError, match=r"exit code -9"):
            worker.wait()
    finally:
        worker.close()


def test_close_ends_a_worker_that_waits_for_a_job_and_ignores_sigint():
    worker = _worker()
    os.kill(worker._process.pid, signal.SIGINT)     # a terminal's Ctrl-C: the command's
    worker._process.join(0.5)
    alive_after_sigint = worker._process.is_alive()
    worker.close()
    assert alive_after_sigint
    assert not worker._process.is_alive()


# The worker's start-up interrupted by SIGINT at each of its Python events in turn, from
# the fork on: a profile function, set in the child by an at-fork hook, counts the
# events (calls, returns, C calls) and at event ``point`` sends SIGINT to its own process
# (0: from the hook itself).  A calibrating start first finds the event of the
# worker's first signal.signal; the points cover every event up to a few past it.  Run
# in a process of its own (the hook cannot be removed), one thread, as rendezvous run.
_SIGINT_SWEEP = r"""
import _signal, json, os, select, signal, sys
from cosim import plot_worker

fired_r, fired_w = os.pipe()
point = None            # the event at which the worker sends itself SIGINT
calibrate = False       # report the event at which the worker calls signal.signal


def armed():
    if point is None and not calibrate:
        return
    n = 0

    def prof(frame, event, arg):
        nonlocal n
        n += 1
        if calibrate:
            if event == "c_call" and arg is _signal.signal:
                sys.setprofile(None)
                os.write(fired_w, str(n).encode())
        elif n >= point:
            sys.setprofile(None)
            os.write(fired_w, b"x")
            os.kill(os.getpid(), signal.SIGINT)
    if point == 0:
        os.write(fired_w, b"x")
        os.kill(os.getpid(), signal.SIGINT)
    else:
        sys.setprofile(prof)


os.register_at_fork(after_in_child=armed)


def started():
    worker = plot_worker.start()
    assert worker is not None
    assert select.select([fired_r], [], [], 30)[0], "the worker reached no signal point"
    return worker, os.read(fired_r, 64)


calibrate = True
worker, said = started()
worker.close()
events = int(said)
calibrate = False
outcomes = []
for point in range(events + 5):
    worker, _ = started()
    worker._process.join(0.02)          # a KeyboardInterrupt kills it within this
    alive = worker._process.is_alive()
    worker.close()
    outcomes.append((point, alive, worker._process.exitcode))
print(json.dumps({"events": events, "outcomes": outcomes}))
"""


def test_a_sigint_at_any_point_of_the_worker_start_up_leaves_it_running(tmp_path):
    """Ctrl-C right after a run starts: whenever it lands in the worker's start-up (the
    fork, multiprocessing's bootstrap, the worker's own set-up), the worker lives on,
    and close() ends it: by its SIGTERM (143: the worker's handler; -15: before the
    handler is set), or 0 when Python drops the handler's SystemExit (raised in a
    weakref callback of the import system: "Exception ignored in ... _get_module_lock")
    and the worker, its import done, finds the pipe closed.  A KeyboardInterrupt ends
    it with 1."""
    import json
    import subprocess
    import sys

    proc = subprocess.run([sys.executable, "-c", _SIGINT_SWEEP], capture_output=True,
                          text=True, timeout=300, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    swept = json.loads(proc.stdout)
    assert swept["events"] > 20          # the calibration found the worker's set-up
    assert len(swept["outcomes"]) == swept["events"] + 5
    killed = [(point, alive, code) for point, alive, code in swept["outcomes"]
              if not alive or code not in (143, -signal.SIGTERM, 0)]
    assert killed == [], proc.stderr[-2000:]
    assert "KeyboardInterrupt" not in proc.stderr


def test_a_failing_figure_fails_the_command_with_exit_3_after_results_csv(
        tmp_path, monkeypatch):
    def broken(*a, **kw):
        raise ValueError("no room for the legend")
    monkeypatch.setattr(report, "plot_controls", broken)   # in the worker too (forked)
    out = tmp_path / "out"
    res = CliRunner().invoke(cli.main, ["run", "fig2", "--engine", "reference", "--quiet",
                                        "--out", str(out)])
    assert res.exit_code == 3, res.output
    assert (f"could not draw the figures into {out}: ValueError: no room for the legend"
            in res.output)
    assert (out / "results.csv").stat().st_size > 1000
    assert (out / "trajectory.png").exists() and not (out / "controls.png").exists()
    assert not list(out.glob(".*.tmp"))


def test_the_figures_are_drawn_in_process_where_no_worker_can_start(tmp_path, monkeypatch):
    monkeypatch.setattr(plot_worker, "start", lambda: None)
    out = tmp_path / "out"
    res = CliRunner().invoke(cli.main, ["run", "fig2", "--engine", "reference", "--quiet",
                                        "--out", str(out)])
    assert res.exit_code == 0, res.output
    for name in plot_worker.FIGURES:
        assert (out / name).read_bytes().endswith(b"IEND\xaeB`\x82")


def test_the_in_process_figures_fail_the_command_the_same_way(tmp_path, monkeypatch):
    monkeypatch.setattr(plot_worker, "start", lambda: None)
    monkeypatch.setattr(report, "plot_trajectory",
                        lambda *a, **kw: io.StringIO().write(1))   # TypeError
    out = tmp_path / "out"
    res = CliRunner().invoke(cli.main, ["run", "fig2", "--engine", "reference", "--quiet",
                                        "--out", str(out)])
    assert res.exit_code == 3, res.output
    assert f"could not draw the figures into {out}: TypeError: " in res.output
