"""Adversarial sweeps (issue 13, items 2 and 5): far starts, campaigns of millions of
cases, a killed parent, damaged ``cases.csv`` and ``campaign.json``, rows that do not
belong.  Every failure is exit 2 or 3 with one ``error:`` line saying what to fix, no
traceback, and no finished row lost."""

from __future__ import annotations

import csv
import hashlib
import itertools
import json
import math
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from click.testing import CliRunner

from cosim import cli
from cosim.campaigns import campaign, report, store, sweep
from cosim.campaigns.campaign import CampaignError
from cosim.campaigns.runner import SCRATCH_PREFIX
from fmus import scratch
from fmu_support import wait_for_a_case_row
from campaign_support import heading_campaign
from cli_support import one_error_line

# cases of 1 s simulated time: a worker's start (extracting the FMUs) costs more
QUICK = heading_campaign("quick", samples=4, stop_time_s=1.0, seed=11)
# cases of 150 s simulated time (about a second of wall time each)
SLOW = heading_campaign("quick", samples=6, stop_time_s=150.0, seed=11)


@pytest.fixture(scope="module")
def fmu_dir(fmus, tmp_path_factory):
    """The session's FMUs (conftest), stamped with the sources' fingerprint: not built again."""
    from fmu_support import prebuilt_fmu_dir

    return prebuilt_fmu_dir(fmus, tmp_path_factory.mktemp("adversarial") / "fmus")


def write(tmp_path: Path, text: str, name: str = "camp.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def run(*args):
    """``rendezvous ARGS`` in this process: (exit code, stdout + stderr); an escaped
    exception fails the test."""
    res = CliRunner().invoke(cli.main, [str(a) for a in args], catch_exceptions=True)
    if res.exception is not None and not isinstance(res.exception, SystemExit):
        raise res.exception
    return res.exit_code, res.output


def command(camp_file: Path, out_dir: Path, fmu_dir: Path, *extra) -> list[str]:
    return [sys.executable, "-m", "cosim.cli", "sweep", str(camp_file), "--out", str(out_dir),
            "--fmus", str(fmu_dir), *map(str, extra)]


def csv_rows(path: Path) -> list[list[str]]:
    with open(path, newline="") as fh:
        return list(csv.reader(fh))


# --- far starts: the map spans the data, a case far away is a clean row -----------------

def test_map_rings_are_few_and_round_whatever_the_starts():
    assert report.ring_radii(report.map_extent([5.0, 17.0, 39.2])) == [10.0, 20.0, 30.0, 40.0]
    # a start 1e300 nmi away beyond starts within 40 nmi: the map stays at 40 nmi
    assert report.map_extent([5.0, 39.2, 1e300, math.inf, math.nan]) == 39.2
    # a campaign whose starts are all far: rings at a round step, a bounded number
    for extent in (1e300, 6e303, 0.3, 7.0, 1234.5):
        rings = report.ring_radii(report.map_extent([extent / 3, extent]))
        assert 2 <= len(rings) <= report.MAX_RINGS + 1, (extent, rings)
        assert rings[-1] >= extent and rings[-2] < extent
    # neighbouring starts a factor 20 apart are both on the map
    assert report.map_extent([1.0, 20.0]) == 20.0
    assert report.map_extent([]) == report.OUTLIER_FLOOR_NMI


def test_a_start_1e300_nmi_away_is_a_row_and_the_report_is_drawn(fmu_dir, tmp_path):
    """Receiver starts 1e300 nmi (6e303 ft), ~1e308 ft and beyond the largest float from
    the tanker, beside one 10 nmi away: each is a row (a result or an error), and the
    report (which drew a ring every 10 nmi out to the farthest start) is written."""
    far = 1e308 / campaign.NMI_FT
    camp_file = write(tmp_path, f"""name = "far"
base = "fig2"
[set]
"simulation.stop_time_s" = 2.0
"receiver.bearing_deg" = 30.0
[vary]
"receiver.range_nmi" = {{ grid = [1e300, {far!r}, 1e305, 10.0] }}
""")
    out_dir = tmp_path / "out"
    res = subprocess.run(command(camp_file, out_dir, fmu_dir, "--workers", 1, "--quiet"),
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 1, res.stdout + res.stderr     # none reaches rendezvous
    assert "Traceback" not in res.stdout + res.stderr
    rows = {int(r[0]): dict(zip(csv_rows(out_dir / "cases.csv")[0], r))
            for r in csv_rows(out_dir / "cases.csv")[1:]}
    assert sorted(rows) == [0, 1, 2, 3]
    assert float(rows[0]["start_north_of_tanker_ft"]) == pytest.approx(
        1e300 * campaign.NMI_FT * math.cos(math.radians(30.0)))
    assert rows[2]["start_north_of_tanker_ft"] == "inf"
    assert rows[2]["error"].startswith("invalid scenario: 'receiver.north_ft' = inf")
    assert rows[3]["error"] == "" and float(rows[3]["sim_time_s"]) == 2.0
    assert (out_dir / "map.png").read_bytes()[:4] == b"\x89PNG"
    summary = json.loads((out_dir / "summary.json").read_text())
    assert summary["done"] == 4 and summary["rendezvous"] == 0


# --- campaigns of millions of cases: made one at a time ---------------------------------

#: sha256 over (index, inputs, scenario, start north, start east) of every case of the
#: shipped envelope campaign, taken with the eager expansion (``[campaign.case(i) for i in
#: range(n_cases)]``, commit 9a7b800) before the cases were made lazily
ENVELOPE_DIGEST = "7bfb9cbb85f7b84fa3e877bf9de08d28ff9a7190dcd421287337a2af39fef059"


def _digest(specs) -> str:
    h = hashlib.sha256()
    for s in specs:
        h.update(json.dumps([s.index, s.inputs, s.scenario, repr(s.start_north_ft),
                             repr(s.start_east_ft)], sort_keys=True).encode())
    return h.hexdigest()


def _reference_inputs(camp: campaign.Campaign) -> list[dict]:
    """The envelope's varied inputs by the rule written in campaign.py's docstring,
    drawn eagerly: case i is grid point i % n_grid of sample i // n_grid, each random
    key drawn from random.Random(f"{seed}/{i}/{key}")."""
    grid = [d for d in camp.vary if d.kind == "grid"]
    assert [d.kind for d in camp.vary if d not in grid] == ["uniform"] * 5
    n_grid = len(grid[0].values)
    out = []
    for i in range(camp.samples * n_grid):
        inputs = {}
        for d in camp.vary:
            if d.kind == "grid":
                inputs[d.key] = d.values[i % n_grid]
            else:
                u = random.Random(f"{camp.seed}/{i}/{d.key}").random()
                inputs[d.key] = d.a + (d.b - d.a) * u
        out.append(inputs)
    return out


def test_the_lazy_expansion_gives_the_envelopes_cases_bit_for_bit():
    camp = campaign.load("envelope")
    lazy = list(camp.iter_cases())
    assert [s.index for s in lazy] == list(range(camp.n_cases)) == list(range(500))
    assert [s.inputs for s in lazy] == _reference_inputs(camp)
    assert _digest(lazy) == ENVELOPE_DIGEST
    done = {0, 3, 499}
    assert [s.index for s in camp.iter_cases(done=done)] == \
        [i for i in range(500) if i not in done]


def test_ten_million_cases_are_made_only_as_taken(tmp_path):
    camp = campaign.load(write(tmp_path, QUICK.replace("samples = 4", "samples = 10000000")))
    assert camp.n_cases == 10 ** 7
    first = list(itertools.islice(camp.iter_cases(done={1}), 3))
    assert [s.index for s in first] == [0, 2, 3]
    assert first[1].inputs == camp.case(2).inputs


def test_max_cases_on_a_ten_million_case_campaign_runs_at_once(fmu_dir, tmp_path):
    """Before, every case was made before the first ran (~1,000 s and tens of GB for
    10^7); the wrapper reports the largest resident size of the sweep's processes."""
    camp_file = write(tmp_path, QUICK.replace("samples = 4", "samples = 10000000"))
    out_dir = tmp_path / "out"
    wrapper = ("import resource, subprocess, sys; r = subprocess.run(sys.argv[1:]); "
               "print('maxrss_kb', resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss); "
               "sys.exit(r.returncode)")
    res = subprocess.run([sys.executable, "-c", wrapper,
                          *command(camp_file, out_dir, fmu_dir, "--workers", 1,
                                   "--max-cases", 3)],
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 1, res.stdout + res.stderr    # 1 s: no rendezvous
    assert "campaign quick: 10000000 cases" in res.stdout
    assert "9999997 case(s) not run yet (--max-cases)" in res.stdout
    assert "3/10000000" in res.stderr                          # the progress bar's total
    assert [r[0] for r in csv_rows(out_dir / "cases.csv")[1:]] == ["0", "1", "2"]
    maxrss_mb = int(res.stdout.split("maxrss_kb")[1].split()[0]) / 1024
    assert maxrss_mb < 600, maxrss_mb


def test_dask_gets_a_bounded_window_of_cases(tmp_path, monkeypatch):
    """run_dask submits a few cases per worker thread and the next as one finishes,
    never the whole campaign (the task is replaced by a stand-in: no FMU needed)."""
    from distributed import Client, LocalCluster

    from cosim.campaigns import dask_executor

    camp = campaign.load(write(tmp_path, QUICK.replace("samples = 4", "samples = 10000000")))
    taken, rows = [0], []

    def specs():
        for s in itertools.islice(camp.iter_cases(), 300):
            taken[0] += 1
            yield s
    lead = []

    def on_row(row):
        rows.append(row["case"])
        lead.append(taken[0] - len(rows))
    monkeypatch.setattr(dask_executor, "_dask_case",
                        lambda index, scenario, bundle_id, bundle: {"case": index})
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                      dashboard_address=None) as lc, Client(lc) as client:
        dask_executor.run_dask(None, {"x": b"fmu"}, specs(), on_row, client=client)
    assert sorted(rows) == list(range(300))
    assert max(lead) <= 64     # the window: max(64, 4 per worker thread)


# --- a killed parent: quiet workers, no folder left ----------------------------------------

def _children(pid: int) -> list[int]:
    try:
        text = Path(f"/proc/{pid}/task/{pid}/children").read_text()
    except OSError:
        return []
    return [int(c) for c in text.split()]


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state not in ("Z", "X")


def _start_and_wait_for_a_row(cmd, env, tmp_path, out_dir, **kw):
    err = open(tmp_path / "stderr.txt", "w")
    proc = subprocess.Popen(cmd, stdout=err, stderr=err, env=env, **kw)
    wait_for_a_case_row(proc, out_dir / "cases.csv", 120)
    assert proc.poll() is None, (tmp_path / "stderr.txt").read_text()
    children = _children(proc.pid)   # the two workers and multiprocessing's resource tracker
    workers = [c for c in children
               if b"spawn_main" in Path(f"/proc/{c}/cmdline").read_bytes()]
    assert len(workers) == 2, children
    return proc, children, err


def test_kill_9_of_the_parent_leaves_quiet_workers_and_no_folder(fmu_dir, tmp_path):
    scratch_dir = tmp_path / "tmp"
    scratch_dir.mkdir()
    out_dir = tmp_path / "out"
    env = dict(os.environ, TMPDIR=str(scratch_dir))
    cmd = command(write(tmp_path, SLOW), out_dir, fmu_dir, "--workers", 2, "--quiet")
    proc, children, err = _start_and_wait_for_a_row(cmd, env, tmp_path, out_dir)
    assert list(scratch_dir.glob("rendezvous-sweep-*"))     # the workers' FMUs
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    deadline = time.monotonic() + 30                         # mid-case: they notice
    while time.monotonic() < deadline and any(map(_alive, children)):
        time.sleep(0.05)
    err.close()
    assert not any(map(_alive, children))
    text = (tmp_path / "stderr.txt").read_text()
    assert "Traceback" not in text and "BrokenPipeError" not in text, text
    assert list(scratch_dir.glob("rendezvous-sweep-*")) == []
    # the rows written before the kill are whole, and the same command resumes
    done = len(csv_rows(out_dir / "cases.csv")) - 1
    assert done >= 1
    res = subprocess.run(cmd + ["--max-cases", "1"], capture_output=True, text=True,
                         env=env, timeout=300)
    assert res.returncode in (0, 1), res.stdout + res.stderr
    assert f"ran 1 case(s) in" in res.stdout and f"{done} were already in" in res.stdout
    cases = [int(r[0]) for r in csv_rows(out_dir / "cases.csv")[1:]]
    assert sorted(cases) == list(range(done + 1))   # whole rows, none twice


def test_the_folder_of_a_killed_sweep_is_removed_by_the_next(fmu_dir, tmp_path):
    """kill -9 of the whole process group (parent and workers): nobody is left to clean,
    so the next sweep removes the folder; a folder a live process holds is kept."""
    scratch_dir = tmp_path / "tmp"
    scratch_dir.mkdir()
    out_dir = tmp_path / "out"
    env = dict(os.environ, TMPDIR=str(scratch_dir))
    cmd = command(write(tmp_path, SLOW), out_dir, fmu_dir, "--workers", 2, "--quiet")
    proc, _, err = _start_and_wait_for_a_row(cmd, env, tmp_path, out_dir,
                                             start_new_session=True)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)
    err.close()
    left = list(scratch_dir.glob("rendezvous-sweep-*"))
    assert len(left) == 1 and left[0].name.startswith(f"{SCRATCH_PREFIX}{proc.pid}-")
    # a folder in use (its maker is dead, a live process holds it), and one of an
    # earlier version, a day old
    in_use = scratch_dir / f"{SCRATCH_PREFIX}{proc.pid}-held"
    in_use.mkdir()
    held_code = ("import sys, time; from fmus import scratch; "
                 "h = scratch.Folder.join(sys.argv[1]); print(h.path, flush=True); "
                 "time.sleep(600)")
    holder = subprocess.Popen([sys.executable, "-c", held_code, str(in_use)],
                              stdout=subprocess.PIPE, text=True, env=env)
    try:
        assert holder.stdout.readline().strip() == str(in_use)
        legacy = scratch_dir / "rendezvous-sweep-legacy"
        (legacy / "w1").mkdir(parents=True)
        old = time.time() - scratch.OLD_STYLE_AGE_S - 60
        os.utime(legacy, (old, old))
        young = scratch_dir / "rendezvous-sweep-young"
        young.mkdir()
        res = subprocess.run(cmd + ["--max-cases", "1"], capture_output=True, text=True,
                             env=env, timeout=300)
        assert res.returncode in (0, 1), res.stdout + res.stderr
        assert "ran 1 case(s)" in res.stdout
        assert sorted(p.name for p in scratch_dir.glob("rendezvous-sweep-*")) == \
            sorted([in_use.name, young.name])
    finally:
        holder.kill()
        holder.wait()
    assert scratch.remove_stale(SCRATCH_PREFIX, scratch_dir) == [str(in_use)]   # holder gone


# --- cases.csv: repaired without losing a row, or refused with what to do -----------------

def _fake_rows(camp, indices, **over) -> list[dict]:
    rows = []
    for i in indices:
        spec = camp.case(i)
        row = dict.fromkeys(store.columns(camp))
        row.update(spec.inputs, case=i, scenario=spec.scenario["name"], plant="point-mass",
                   rendezvous=False, sim_time_s=1.0, final_distance_ft=1000.0 + i,
                   start_north_of_tanker_ft=spec.start_north_ft,
                   start_east_of_tanker_ft=spec.start_east_ft, wall_time_s=0.1, worker="w:1")
        row.update(over)
        rows.append(row)
    return rows


def _write_cases(path: Path, camp, rows) -> str:
    f = store.CasesFile(path, store.columns(camp))
    with f.open() as fh:
        for r in rows:
            f.append(fh, r)
    return path.read_text()


def test_a_torn_header_alone_is_written_again_and_the_folder_stays_usable(fmu_dir, tmp_path):
    """Killed while writing the header: the first rerun used to append rows to the torn
    line, and the second refused the folder ("other columns")."""
    camp_file = write(tmp_path, QUICK)
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    header = ",".join(store.columns(campaign.load(camp_file)))
    (out_dir / "cases.csv").write_text(header[:17])
    for max_cases, done in ((2, 2), (5, 4)):
        code, out = run("sweep", camp_file, "--out", out_dir, "--fmus", fmu_dir,
                        "--workers", 1, "--quiet", "--max-cases", max_cases)
        assert code in (0, 1) and "Traceback" not in out, out
        lines = csv_rows(out_dir / "cases.csv")
        assert ",".join(lines[0]) == header
        assert [r[0] for r in lines[1:]] == [str(i) for i in range(done)]


def test_rows_appended_to_a_torn_header_are_recovered(tmp_path):
    """A folder left by an earlier version: rows appended after a torn header, the first
    merged into it.  Every row is recovered; the file as it was is kept beside it."""
    camp = campaign.load(write(tmp_path, QUICK))
    path = tmp_path / "cases.csv"
    good = _write_cases(path, camp, _fake_rows(camp, range(4)))
    head, rest = good.split("\n", 1)
    damaged = head[:23] + rest
    path.write_text(damaged)
    f = store.CasesFile(path, store.columns(camp))
    rows = f.read()
    assert sorted(rows) == [0, 1, 2, 3]
    assert path.read_text() == good
    assert (tmp_path / "cases.csv.before-repair").read_text() == damaged
    assert len(f.notes) == 1 and "the header written again" in f.notes[0]


def test_a_duplicated_row_is_kept_once_and_the_file_compacted(tmp_path):
    camp = campaign.load(write(tmp_path, QUICK))
    path = tmp_path / "cases.csv"
    rows = _fake_rows(camp, range(3))
    good = _write_cases(path, camp, rows)
    # case 1 again, run on another worker in another time: the same case
    _write_cases(path, camp, _fake_rows(camp, [1], wall_time_s=0.3, worker="w:2"))
    f = store.CasesFile(path, store.columns(camp))
    assert sorted(f.read()) == [0, 1, 2]
    assert path.read_text() == good
    assert f.notes == [f"{path}: 1 duplicated row(s) (the same case with the same result) "
                       f"kept once"]


def test_two_different_rows_of_one_case_are_refused_naming_them(fmu_dir, tmp_path):
    camp_file = write(tmp_path, QUICK)
    camp = campaign.load(camp_file)
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    path = out_dir / "cases.csv"
    _write_cases(path, camp, _fake_rows(camp, range(3)))
    before = _write_cases(path, camp, _fake_rows(camp, [1], final_distance_ft=5.0))
    code, out = run("sweep", camp_file, "--out", out_dir, "--fmus", fmu_dir, "--quiet")
    assert code == 2, out
    line = one_error_line(out)
    assert (f"{path} has two different rows for case 1 (lines 3 and 5, differing in "
            f"final_distance_ft); delete the wrong line") in line
    assert path.read_text() == before                       # nothing lost


@pytest.mark.parametrize("content", [
    b"\x00\x01\x02\x1b[2J\x7f" * 300,          # control bytes that are valid UTF-8
    b"\x89PNG\r\n\x1a\n" + bytes(range(256)),   # not UTF-8
    b"PK\x03\x04" + b"\x00" * 64,              # a zip
])
def test_a_binary_cases_file_exits_2_and_is_left_alone(fmu_dir, tmp_path, content):
    camp_file = write(tmp_path, QUICK)
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    (out_dir / "cases.csv").write_bytes(content)
    code, out = run("sweep", camp_file, "--out", out_dir, "--fmus", fmu_dir, "--quiet")
    assert code == 2, out
    line = one_error_line(out)
    assert f"{out_dir / 'cases.csv'} is not" in line and "use another --out" in line
    assert line.isprintable()                          # no raw control bytes echoed
    assert (out_dir / "cases.csv").read_bytes() == content


def test_binary_lines_among_the_rows_are_dropped_and_the_rows_kept(tmp_path):
    camp = campaign.load(write(tmp_path, QUICK))
    path = tmp_path / "cases.csv"
    good = _write_cases(path, camp, _fake_rows(camp, range(3)))
    head, *body = good.splitlines(keepends=True)
    damaged = head + body[0] + "\x00\x1b\x7f,,\n" + "x" * 200000 + "\n" + "".join(body[1:])
    path.write_text(damaged)
    f = store.CasesFile(path, store.columns(camp))
    assert sorted(f.read()) == [0, 1, 2]
    assert path.read_text() == good
    assert "2 damaged line(s) dropped (line 3, 4); their cases run again" in f.notes[0]
    assert (tmp_path / "cases.csv.before-repair").read_text() == damaged


def test_rows_beyond_a_lowered_samples_are_kept_and_left_out(fmu_dir, tmp_path):
    camp_file = write(tmp_path, QUICK)
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    camp = campaign.load(camp_file)
    full = _write_cases(out_dir / "cases.csv", camp, _fake_rows(camp, range(4)))
    fewer = write(tmp_path, QUICK.replace("samples = 4", "samples = 2"), "fewer.toml")
    code, out = run("sweep", fewer, "--out", out_dir, "--fmus", fmu_dir, "--quiet")
    assert code == 1 and "Traceback" not in out, out   # the fake rows have no rendezvous
    assert (f"warning: {out_dir / 'cases.csv'} holds 2 row(s) of cases beyond this "
            f"campaign's 2 (case 2 to 3; was 'samples' lowered?)") in out
    assert "campaign quick: 2 of 2 cases done" in out
    assert json.loads((out_dir / "summary.json").read_text())["done"] == 2
    assert (out_dir / "cases.csv").read_text() == full     # kept for a later, larger run
    code, out = run("sweep", camp_file, "--out", out_dir, "--fmus", fmu_dir, "--quiet")
    assert code == 1 and "ran 0 case(s)" in out and "4 were already in" in out, out


def test_a_full_disk_mid_sweep_exits_3_keeping_the_finished_rows(fmu_dir, tmp_path,
                                                                 monkeypatch):
    import errno

    camp_file = write(tmp_path, QUICK)
    out_dir = tmp_path / "out"
    real = store.CasesFile.append
    appended = []

    def append(self, fh, row):
        if appended:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        appended.append(row["case"])
        real(self, fh, row)
    monkeypatch.setattr(store.CasesFile, "append", append)
    code, out = run("sweep", camp_file, "--out", out_dir, "--fmus", fmu_dir, "--workers", 1,
                    "--quiet")
    assert code == 3, out
    assert one_error_line(out) == (
        f"error: cannot write {out_dir / 'cases.csv'}: No space left on device; the 1 "
        f"case(s) finished before are in it: make room (or give another --out) and run the "
        f"same command again")
    assert [r[0] for r in csv_rows(out_dir / "cases.csv")[1:]] == ["0"]
    monkeypatch.setattr(store.CasesFile, "append", real)
    monkeypatch.setattr(report, "plot_map", lambda *a, **k: (_ for _ in ()).throw(
        OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))))
    code, out = run("sweep", camp_file, "--out", out_dir, "--fmus", fmu_dir, "--workers", 1,
                    "--quiet")
    assert code == 3, out
    assert one_error_line(out).startswith(f"error: cannot write the report into {out_dir} "
                                          f"(No space left on device); cases.csv holds the 4")
    assert sorted(int(r[0]) for r in csv_rows(out_dir / "cases.csv")[1:]) == [0, 1, 2, 3]


def test_things_in_the_way_in_the_results_folder_give_one_line(fmu_dir, tmp_path):
    camp_file = write(tmp_path, QUICK)
    lock_dir = tmp_path / "a"
    (lock_dir / ".sweep.lock").mkdir(parents=True)
    code, out = run("sweep", camp_file, "--out", lock_dir, "--fmus", fmu_dir, "--quiet")
    assert code == 2, out
    assert f"cannot use {lock_dir / '.sweep.lock'} (Is a directory)" in one_error_line(out)
    worst_file = tmp_path / "b"
    worst_file.mkdir()
    (worst_file / "worst").write_text("a file where the worst cases go")
    code, out = run("sweep", camp_file, "--out", worst_file, "--fmus", fmu_dir, "--quiet",
                    "--workers", 1)
    assert code == 3, out
    assert f"({worst_file / 'worst'}: File exists)" in one_error_line(out)
    assert len(csv_rows(worst_file / "cases.csv")) == 5     # the four cases are kept


# --- campaign.json and the campaign file ------------------------------------------------------

def test_campaign_json_is_written_only_when_new_or_changed(tmp_path):
    camp = campaign.load(write(tmp_path, QUICK))
    out_dir = tmp_path / "out"
    sweep.sweep(camp, out_dir, progress=False, max_cases=0)   # runs nothing
    meta = out_dir / "campaign.json"
    first = meta.stat()
    assert json.loads(meta.read_text())["cases"] == 4
    time.sleep(0.01)
    sweep.sweep(camp, out_dir, progress=False, max_cases=0)
    again = meta.stat()
    assert (again.st_ino, again.st_mtime_ns) == (first.st_ino, first.st_mtime_ns)
    more = campaign.load(write(tmp_path, QUICK.replace("samples = 4", "samples = 6"), "m.toml"))
    sweep.sweep(more, out_dir, progress=False, max_cases=0)
    changed = meta.stat()
    assert changed.st_ino != first.st_ino                   # a new file renamed into place
    assert json.loads(meta.read_text())["cases"] == 6
    assert sorted(p.name for p in out_dir.iterdir()) == [".sweep.lock", "campaign.json",
                                                          "cases.csv"]


@pytest.mark.parametrize("name", ["env\x1b[2Jelope", "line\nbreak", "bidi\u202eoverride"])
def test_control_characters_in_the_campaign_name_exit_2_naming_the_key(tmp_path, name):
    camp_file = write(tmp_path, QUICK.replace('name = "quick"', f"name = {json.dumps(name)}"))
    with pytest.raises(CampaignError, match="'name' = .* must not contain control characters"):
        campaign.load(camp_file)
    code, out = run("sweep", camp_file, "--out", tmp_path / "o")
    assert code == 2
    line = one_error_line(out)
    assert line.startswith("error: 'name' = ") and line.isprintable()
    assert not (tmp_path / "o").exists()
