"""Campaigns: the file schema and its draws, the local pool and Dask, cases.csv and
resuming, failing cases, the report and its reproducible worst cases."""

from __future__ import annotations

import csv
import json
import math
import os
import signal
import statistics
import subprocess
import sys
import textwrap
import tomllib
from pathlib import Path

import pytest
from click.testing import CliRunner

from cosim import cli, report, scenario, system
from cosim.campaigns import campaign, store, sweep
from cosim.campaigns import pool as local_pool
from cosim.campaigns import runner as case_runner
from cosim.campaigns import report as sweep_report
from cosim.campaigns.campaign import CampaignError
from fmu_support import sigint_default, wait_for_a_case_row

# A short campaign whose cases run ~30 s of simulated time each.  The rendezvous rule
# is loosened (|closure rate| < 300 ft/s for 2 s anywhere) so that some cases meet it
# within that time and some do not.
MIX = """
name = "mix"
base = "fig2"
seed = 3
samples = 3
[set]
"simulation.stop_time_s" = 30.0
"rendezvous.range_max_ft" = 1e7
"rendezvous.closure_fps" = 300.0
"rendezvous.hold_s" = 2.0
[vary]
"receiver.heading_deg" = { uniform = [0.0, 360.0] }
"receiver.airspeed_fps" = { uniform = [600.0, 800.0] }
"tanker.maneuver[0].turn_rate_dps" = { grid = [1.0, -1.0] }
"""


def write(tmp_path: Path, text: str, name: str = "camp.toml") -> Path:
    p = tmp_path / name
    p.write_text(textwrap.dedent(text))
    return p


#: cases.csv fields that differ from one run of the same case to the next
TIMING_FIELDS = ("wall_time_s", "real_time_factor", "cpu_time_s", "worker")


def without_timing(rows: dict) -> dict:
    return {i: {k: v for k, v in r.items() if k not in TIMING_FIELDS}
            for i, r in rows.items()}


@pytest.fixture(scope="module")
def fmu_dir(fmus, tmp_path_factory):
    """The session's FMUs (conftest), stamped with the sources' fingerprint: not built again."""
    from fmu_support import prebuilt_fmu_dir

    return prebuilt_fmu_dir(fmus, tmp_path_factory.mktemp("sweep") / "fmus")


@pytest.fixture(scope="module")
def mix_reference(fmu_dir, tmp_path_factory):
    """The MIX campaign run once on the local pool: (campaign, rows)."""
    d = tmp_path_factory.mktemp("mix")
    camp = campaign.load(write(d, MIX))
    out = sweep.sweep(camp, d / "out", workers=2, fmu_dir=fmu_dir, progress=False)
    assert out.ran == camp.n_cases == 6 and not out.interrupted
    return camp, out.rows


# --- the campaign file ---------------------------------------------------------------
def test_the_same_file_gives_the_same_cases_and_the_seed_changes_them(tmp_path):
    a = campaign.load(write(tmp_path, MIX))
    b = campaign.load(write(tmp_path, MIX, "again.toml"))
    assert [c.scenario for c in a.cases()] == [c.scenario for c in b.cases()]
    assert [c.inputs for c in a.cases()] == [c.inputs for c in b.cases()]
    other = campaign.load(write(tmp_path, MIX.replace("seed = 3", "seed = 4"), "s4.toml"))
    assert all(x.inputs["receiver.heading_deg"] != y.inputs["receiver.heading_deg"]
               for x, y in zip(a.cases(), other.cases()))
    # the same cases in a fresh interpreter (no state carried between processes)
    code = ("import json; from cosim.campaigns import campaign; c = campaign.load(%r); "
            "print(json.dumps([s.inputs for s in c.cases()]))" % str(tmp_path / "camp.toml"))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert json.loads(out.stdout) == [c.inputs for c in a.cases()]


def test_more_samples_keep_the_cases_and_a_new_key_keeps_the_other_draws(tmp_path):
    a = campaign.load(write(tmp_path, MIX))
    more = campaign.load(write(tmp_path, MIX.replace("samples = 3", "samples = 5"), "m.toml"))
    assert more.n_cases == 10
    assert [c.scenario for c in more.cases()[:6]] == [c.scenario for c in a.cases()]
    assert more.fingerprint() == a.fingerprint()
    added = campaign.load(write(tmp_path, MIX + '"guidance.kappa" = { uniform = [0.5, 2.0] }\n',
                                "k.toml"))
    for x, y in zip(a.cases(), added.cases()):
        assert {k: v for k, v in y.inputs.items() if k != "guidance.kappa"} == x.inputs
        assert y.scenario["guidance"]["kappa"] == y.inputs["guidance.kappa"]
    assert added.fingerprint() != a.fingerprint()


def _draws(tmp_path, spec: str, n: int = 2000, name="d.toml") -> list:
    camp = campaign.load(write(tmp_path, f"""
        base = "fig2"
        seed = 11
        samples = {n}
        [vary]
        "guidance.kappa" = {spec}
        """, name))
    return [c.inputs["guidance.kappa"] for c in camp.cases()]


def test_uniform_draws_cover_the_interval_evenly(tmp_path):
    xs = _draws(tmp_path, "{ uniform = [0.5, 2.5] }")
    assert all(0.5 <= x <= 2.5 for x in xs)
    assert statistics.fmean(xs) == pytest.approx(1.5, abs=0.05)
    assert statistics.pstdev(xs) == pytest.approx(2.0 / math.sqrt(12), rel=0.05)
    quarters = [sum(0.5 + q * 0.5 <= x < 1.0 + q * 0.5 for x in xs) for q in range(4)]
    assert all(400 <= n <= 600 for n in quarters), quarters


def test_normal_draws_have_the_mean_and_deviation_and_respect_truncation(tmp_path):
    xs = _draws(tmp_path, "{ normal = [1.0, 0.2] }")
    assert statistics.fmean(xs) == pytest.approx(1.0, abs=0.02)
    assert statistics.pstdev(xs) == pytest.approx(0.2, rel=0.06)
    cut = _draws(tmp_path, "{ normal = [1.0, 0.5], low = 0.8, high = 1.5 }", name="t.toml")
    assert min(cut) >= 0.8 and max(cut) <= 1.5
    assert min(cut) < 0.82 and max(cut) > 1.48
    # truncated to [0.8, 1.5] around a mean of 1.0, more mass lies above the mean
    assert sum(x > 1.0 for x in cut) > sum(x < 1.0 for x in cut)


def test_choice_draws_only_the_listed_values_in_their_weights(tmp_path):
    xs = _draws(tmp_path, "{ choice = [0.5, 1.0, 2.0], weights = [1.0, 3.0, 0.0] }")
    assert set(xs) == {0.5, 1.0}
    assert xs.count(1.0) / len(xs) == pytest.approx(0.75, abs=0.03)
    even = _draws(tmp_path, "{ choice = [0.5, 1.0] }", name="e.toml")
    assert even.count(0.5) / len(even) == pytest.approx(0.5, abs=0.03)


def test_grid_keys_make_the_cartesian_product_each_point_drawn_samples_times(tmp_path):
    camp = campaign.load(write(tmp_path, """
        base = "fig2"
        samples = 3
        [vary]
        "guidance.kappa" = { grid = [0.5, 1.0, 2.0] }
        "tanker.maneuver[0].turn_rate_dps" = { grid = [1.0, -1.0] }
        "receiver.heading_deg" = { uniform = [0.0, 360.0] }
        """))
    cases = camp.cases()
    assert camp.n_cases == len(cases) == 18
    points = [(c.inputs["guidance.kappa"], c.inputs["tanker.maneuver[0].turn_rate_dps"])
              for c in cases]
    assert sorted(set(points)) == sorted((k, r) for k in (0.5, 1.0, 2.0) for r in (1.0, -1.0))
    assert all(points.count(p) == 3 for p in set(points))
    assert len({c.inputs["receiver.heading_deg"] for c in cases}) == 18
    assert cases[0].scenario["tanker"]["maneuver"][0]["turn_rate_dps"] == 1.0
    only_grid = write(tmp_path, 'base = "fig2"\nsamples = 2\n[vary]\n'
                                '"guidance.kappa" = { grid = [0.5, 1.0] }\n', "g.toml")
    with pytest.raises(CampaignError, match="samples"):
        campaign.load(only_grid)


def test_polar_start_and_wind_scale_become_scenario_keys(tmp_path):
    camp = campaign.load(write(tmp_path, """
        base = "fig2"
        [set]
        "tanker.north_ft" = 1000.0
        "tanker.east_ft" = -2000.0
        "receiver.range_nmi" = 10.0
        "receiver.bearing_deg" = 90.0
        "wind.scale_nd" = 0.5
        "wind.uniform_north_fps" = 8.0
        """))
    sc = camp.case(0).scenario
    assert sc["receiver"]["north_ft"] == pytest.approx(1000.0, abs=1e-6)
    assert sc["receiver"]["east_ft"] == pytest.approx(-2000.0 + 10 * 1852 / 0.3048)
    assert camp.case(0).start_east_ft == pytest.approx(10 * 1852 / 0.3048)
    base = tomllib.loads(scenario.resolve("fig2").read_text())
    assert sc["wind"]["north_fps"] == [0.5 * v for v in base["wind"]["north_fps"]]
    assert sc["wind"]["east_ft"] == base["wind"]["east_ft"]
    assert sc["wind"]["uniform_north_fps"] == 4.0
    scenario.parse(sc)   # a valid scenario


@pytest.mark.parametrize("vary, message", [
    ('"receiver.headng_deg" = { uniform = [0.0, 1.0] }', "did you mean 'heading_deg'"),
    ('"reciever.north_ft" = { uniform = [0.0, 1.0] }', "did you mean 'receiver'"),
    ('"tanker.maneuver[3].turn_rate_dps" = { uniform = [0.0, 1.0] }', "index 3"),
    ('"guidance.kappa" = { uniform = [2.0, 1.0] }', "low must not exceed high"),
    ('"guidance.kappa" = { normal = [1.0, -1.0] }', "standard deviation"),
    ('"guidance.kappa" = { gaussian = [1.0, 1.0] }', "unknown distribution field 'gaussian'"),
    ('"guidance.kappa" = { choice = [1.0, 2.0], weights = [1.0] }', "one per choice"),
    ('"receiver.range_nmi" = { uniform = [5.0, 40.0] }', "go together"),
])
def test_invalid_campaigns_name_the_key(tmp_path, vary, message):
    p = write(tmp_path, f'base = "fig2"\nsamples = 2\n[vary]\n{vary}\n')
    with pytest.raises(CampaignError, match=message.replace("[", r"\[")):
        campaign.load(p)


def test_scenario_files_written_out_read_back_identically():
    data = tomllib.loads(scenario.resolve("table2_square").read_text())
    data["name"] = 'quote " and, comma'
    data["guidance"] = {"kappa": 1e-05, "gain_max": 123456789.125}
    assert tomllib.loads(sweep_report.dump_toml(data, "a header\nof two lines")) == data


# --- running: reuse, the pool, Dask ----------------------------------------------------
LINKED = MIX.replace('"simulation.stop_time_s" = 30.0',
                     '"simulation.stop_time_s" = 30.0\n"datalink.latency_s" = 0.5')


def test_a_worker_builds_a_new_master_when_a_case_adds_a_link(fmu_dir, tmp_path):
    plain = campaign.load(write(tmp_path, MIX)).case(0)
    linked = campaign.load(write(tmp_path, LINKED, "linked.toml")).case(0)
    bundle = case_runner.fmu_bundle(fmu_dir)
    runner, fresh = case_runner.CaseRunner(bundle), case_runner.CaseRunner(bundle)
    try:
        rows = [runner.run(s.index, s.scenario) for s in (plain, linked, plain)]
        assert runner.masters_built == 3 and all(r["error"] is None for r in rows)
        alone = fresh.run(linked.index, linked.scenario)
    finally:
        runner.close()
        fresh.close()
    strip = lambda r: {k: v for k, v in r.items() if k not in TIMING_FIELDS}  # noqa: E731
    assert strip(rows[1]) == strip(alone)
    assert strip(rows[0]) == strip(rows[2]) and strip(rows[0]) != strip(rows[1])


def test_a_worker_reuses_one_master_and_each_case_gets_its_own_parameters(fmu_dir, tmp_path):
    camp = campaign.load(write(tmp_path, MIX))
    a, b = camp.case(0), camp.case(3)
    runner = case_runner.CaseRunner(case_runner.fmu_bundle(fmu_dir))
    try:
        rows = [runner.run(s.index, s.scenario) for s in (a, b, a)]
        master = runner.master
        assert runner.masters_built == 1 and runner.cases_run == 3
        extracted = sorted(p.name for p in runner.dir.iterdir() if p.is_dir())
        assert extracted == sorted(system.FMU_NAMES + (system.LINK_FMU,))
    finally:
        runner.close()
    assert not runner.dir.exists()
    assert master is not None
    strip = lambda r: {k: v for k, v in r.items() if k not in TIMING_FIELDS}  # noqa: E731
    assert strip(rows[0]) == strip(rows[2])
    assert rows[0]["final_distance_ft"] != rows[1]["final_distance_ft"]
    for spec, row in ((a, rows[0]), (b, rows[1])):
        fresh = system.simulate_fmus(scenario.parse(spec.scenario).case, fmu_dir)
        assert row["final_distance_ft"] == fresh.final["distance"] / 0.3048
        assert row["min_distance_ft"] == fresh.final["min_distance"] / 0.3048
        assert row["steps"] == fresh.steps and row["time_s"] == fresh.time


def test_local_pool_rows_hold_inputs_and_summary_fields(mix_reference):
    camp, rows = mix_reference
    assert sorted(rows) == list(range(6))
    statuses = {sweep_report.status(r) for r in rows.values()}
    assert statuses == {"rendezvous", "no rendezvous"}
    for i, r in rows.items():
        spec = camp.case(i)
        for k, v in spec.inputs.items():
            assert r[k] == v
        assert r["start_north_of_tanker_ft"] == 15000.0
        assert r["scenario"] == f"mix case {i}" and r["plant"] == "point-mass"
        assert r["error"] is None
        assert (r["time_s"] is not None) == r["rendezvous"]
    workers = {r["worker"] for r in rows.values()}
    assert 1 <= len(workers) <= 2   # two processes ran all six cases


class _InThisProcess:
    """A third executor (cosim.campaigns.executor): every case in this process, in
    order, on one CaseRunner."""

    def __init__(self, bundle):
        self.runner = case_runner.CaseRunner(bundle)

    def run(self, specs, on_row):
        try:
            for spec in specs:
                on_row(self.runner.run(spec.index, spec.scenario))
        finally:
            self.runner.close()


def test_another_executor_runs_the_sweep_unchanged(mix_reference, fmu_dir, tmp_path):
    camp, local_rows = mix_reference
    out = sweep.sweep(camp, tmp_path / "own", fmu_dir=fmu_dir, progress=False,
                      executor=_InThisProcess)
    assert out.ran == 6
    assert without_timing(out.rows) == without_timing(local_rows)
    import os
    assert {r["worker"].rsplit(":", 1)[1] for r in out.rows.values()} == {str(os.getpid())}


def test_dask_local_cluster_gives_the_local_pool_results(mix_reference, fmu_dir, tmp_path,
                                                         monkeypatch):
    from distributed import LocalCluster
    camp, local_rows = mix_reference
    scratch = tmp_path / "tmp"
    scratch.mkdir()
    monkeypatch.setenv("TMPDIR", str(scratch))   # the worker processes' temp folders
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None, local_directory=str(tmp_path / "dask")) as lc:
        assert lc.scheduler_address.startswith("tcp://127.0.0.1:")
        out = sweep.sweep(camp, tmp_path / "dask_out", scheduler=lc.scheduler_address,
                          fmu_dir=fmu_dir, progress=False)
        dask_workers = {w.pid for w in lc.workers.values() if hasattr(w, "pid")}
    assert out.ran == 6
    assert without_timing(out.rows) == without_timing(local_rows)
    pids = {int(r["worker"].rsplit(":", 1)[1]) for r in out.rows.values()}
    assert pids <= dask_workers or not dask_workers
    assert list(scratch.glob("rendezvous-sweep-*")) == []   # extracted FMUs removed


# --- nothing lost ---------------------------------------------------------------------------
def test_resume_runs_only_the_missing_cases(mix_reference, fmu_dir, tmp_path):
    camp, reference_rows = mix_reference
    out_dir = tmp_path / "out"
    first = sweep.sweep(camp, out_dir, workers=2, fmu_dir=fmu_dir, progress=False,
                        max_cases=2)
    assert first.ran == 2 and sorted(first.rows) == [0, 1]
    # a torn last line, as after a kill during a write: dropped, its case run again
    with open(out_dir / "cases.csv", "a") as fh:
        fh.write("2,123.0,45")
    second = sweep.sweep(camp, out_dir, workers=2, fmu_dir=fmu_dir, progress=False)
    assert (second.ran, second.skipped) == (4, 2)
    assert without_timing(second.rows) == without_timing(reference_rows)
    with open(out_dir / "cases.csv") as fh:
        lines = list(csv.reader(fh))
    assert [int(r[0]) for r in lines[1:]].count(2) == 1 and len(lines) == 7
    third = sweep.sweep(camp, out_dir, workers=2, fmu_dir=fmu_dir, progress=False)
    assert (third.ran, third.skipped) == (0, 6)
    other = campaign.load(write(tmp_path, MIX.replace("seed = 3", "seed = 5")))
    with pytest.raises(CampaignError, match="another campaign"):
        sweep.sweep(other, out_dir, fmu_dir=fmu_dir, progress=False)
    held = sweep._lock(out_dir)   # as while another sweep runs on the folder
    try:
        with pytest.raises(CampaignError, match="another sweep is running"):
            sweep.sweep(camp, out_dir, fmu_dir=fmu_dir, progress=False)
    finally:
        held.close()


def test_ctrl_c_keeps_finished_cases_and_the_same_command_resumes(fmu_dir, tmp_path):
    camp_file = write(tmp_path, MIX.replace("samples = 3", "samples = 4").replace(
        "stop_time_s\" = 30.0", "stop_time_s\" = 150.0"))
    out_dir = tmp_path / "out"
    cmd = [sys.executable, "-m", "cosim.cli", "sweep", str(camp_file), "--out", str(out_dir),
           "--fmus", str(fmu_dir), "--workers", "2", "--quiet"]
    env = dict(os.environ, TMPDIR=str(tmp_path))
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=env, preexec_fn=sigint_default)
    csv_path = out_dir / "cases.csv"
    wait_for_a_case_row(proc, csv_path, 90)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, out + err
    done = len(csv_path.read_text().splitlines()) - 1
    assert 1 <= done < 8
    assert "resume" in err
    assert list(tmp_path.glob("rendezvous-sweep-*")) == []   # worker folders removed
    res = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=120)
    assert res.returncode in (0, 1), res.stdout + res.stderr
    assert f"ran {8 - done} case(s)" in res.stdout
    assert f"{done} were already in" in res.stdout
    rows = store.CasesFile(csv_path, store.columns(campaign.load(camp_file))).read()
    assert sorted(rows) == list(range(8))


def test_invalid_cases_and_a_dead_worker_become_rows(fmu_dir, tmp_path):
    camp = campaign.load(write(tmp_path, MIX + '"receiver.turn_rate_max_dps" = '
                                               '{ choice = [2.0, -1.0] }\n'))
    specs = camp.cases()
    invalid = {s.index for s in specs if s.inputs["receiver.turn_rate_max_dps"] < 0}
    assert invalid and len(invalid) < len(specs)
    rows = {}
    pool = local_pool.LocalPool(case_runner.fmu_bundle(fmu_dir), 2)
    killed = []

    def on_row(row):
        rows[row["case"]] = row
        if not killed:   # kill the other worker while it runs its case
            for w in pool.workers:
                if w.spec is not None and w.spec.index not in invalid:
                    os.kill(w.proc.pid, signal.SIGKILL)
                    killed.append(w.spec.index)
                    break

    pool.run(specs, on_row)
    assert sorted(rows) == [s.index for s in specs]
    for i in invalid - set(killed):
        assert rows[i]["error"].startswith("invalid scenario: 'receiver.turn_rate_max_dps'")
        assert rows[i]["rendezvous"] is False
    assert len(killed) == 1
    assert "worker process died (exit code -9)" in rows[killed[0]]["error"]
    fine = [i for i in rows if i not in invalid and i not in killed]
    assert fine and all(rows[i]["error"] is None for i in fine)


# --- the command and its report -----------------------------------------------------------
def test_sweep_command_reports_and_its_worst_cases_reproduce_with_run(fmu_dir, tmp_path,
                                                                       mix_reference):
    camp_file = write(tmp_path, MIX)
    out_dir = tmp_path / "out"
    res = CliRunner().invoke(cli.main, ["sweep", str(camp_file), "--out", str(out_dir),
                                        "--fmus", str(fmu_dir), "--worst", "6"],
                             catch_exceptions=False)
    assert res.exit_code == 1, res.output   # some cases reach no rendezvous
    _, ref_rows = mix_reference
    n_ok = sum(r["rendezvous"] for r in ref_rows.values())
    assert f"rendezvous: {n_ok} of 6 ({100 * n_ok / 6:.1f}%)" in res.output
    assert f"rendezvous {n_ok}/6, failed {6 - n_ok}" in res.output   # the progress bar
    assert "time to rendezvous, s: p5" in res.output
    for f in ("cases.csv", "map.png", "histograms.png", "summary.json", "campaign.json"):
        assert (out_dir / f).stat().st_size > 0, f
    assert (out_dir / "map.png").read_bytes()[:4] == b"\x89PNG"
    summary = json.loads((out_dir / "summary.json").read_text())
    assert summary["success_rate"] == pytest.approx(n_ok / 6)
    worst = sorted((out_dir / "worst").glob("case_*.toml"))
    assert len(worst) == 6
    assert sorted(Path(w["file"]) for w in summary["worst"]) == worst
    rows = store.CasesFile(out_dir / "cases.csv", store.columns(campaign.load(camp_file))).read()
    first_failure = [r for r in sorted(rows.values(), key=lambda r: -r["final_distance_ft"])
                     if not r["rendezvous"]][0]
    assert summary["worst"][0]["case"] == first_failure["case"]
    assert [w["result"] for w in summary["worst"]] == sorted(
        (sweep_report.status(r) for r in rows.values()), key=lambda s: s == "rendezvous")
    failure = summary["worst"][0]
    success = next(w for w in summary["worst"] if w["result"] == "rendezvous")
    for entry in (failure, success):
        row = rows[entry["case"]]
        run_out = tmp_path / f"run_{entry['case']}"
        r = CliRunner().invoke(cli.main, ["run", entry["file"], "--quiet", "--fmus",
                                          str(fmu_dir), "--out", str(run_out)],
                               catch_exceptions=False)
        assert r.exit_code == (0 if row["rendezvous"] else 1), r.output
        s = json.loads((run_out / "summary.json").read_text())
        for k in report.SUMMARY_FIELDS:
            if k not in TIMING_FIELDS:
                assert s[k] == row[k], k


def test_invalid_campaign_exits_2_naming_the_key(tmp_path):
    p = write(tmp_path, 'base = "fig2"\nsamples = 2\n[vary]\n'
                        '"receiver.airspeed_fp" = { uniform = [600.0, 800.0] }\n')
    res = CliRunner().invoke(cli.main, ["sweep", str(p), "--out", str(tmp_path / "o")])
    assert res.exit_code == 2
    assert "receiver.airspeed_fp" in res.output and "airspeed_fps" in res.output


def test_shipped_envelope_campaign_spans_the_required_envelope():
    camp = campaign.load("envelope")
    cases = camp.cases()
    assert len(cases) >= 500
    rng = [math.hypot(c.start_north_ft, c.start_east_ft) / campaign.NMI_FT for c in cases]
    assert 5.0 <= min(rng) < 6.0 and 39.0 < max(rng) <= 40.0
    bearings = [math.degrees(math.atan2(c.start_east_ft, c.start_north_ft)) % 360 for c in cases]
    assert all(any(s * 30 <= b < (s + 1) * 30 for b in bearings) for s in range(12))
    headings = [c.inputs["receiver.heading_deg"] for c in cases]
    assert all(any(s * 30 <= h < (s + 1) * 30 for h in headings) for s in range(12))
    speeds = [c.scenario["receiver"]["airspeed_fps"] for c in cases]
    assert 600 <= min(speeds) < 610 and 790 < max(speeds) <= 800
    scales = [c.inputs["wind.scale_nd"] for c in cases]
    assert min(scales) < 0.1 and max(scales) > 1.4
    turns = [c.scenario["tanker"]["maneuver"][0]["turn_rate_dps"] for c in cases]
    assert turns.count(1.0) == turns.count(-1.0) == len(cases) // 2
    for c in cases[:20]:
        scenario.parse(c.scenario)


def test_a_failing_case_row_has_the_failing_instances_own_message(fmu_dir, monkeypatch):
    """A case whose guidance rejects a parameter, run on a worker's reused master (the
    instances reset, not rebuilt): its row names the instance and carries the
    instance's own explanation, not only the status."""
    real = system.components
    bad = {"on": False}

    def components(case, fmu_dir_, **kw):
        comps = real(case, fmu_dir_, **kw)
        if bad["on"]:
            comps[0].parameters["accel_max"] = 0.0
        return comps

    monkeypatch.setattr(system, "components", components)
    base = tomllib.loads((Path(scenario.SCENARIO_DIR) / "fig2.toml").read_text())
    base["simulation"]["stop_time_s"] = 2.0
    runner = case_runner.CaseRunner(case_runner.fmu_bundle(fmu_dir))
    try:
        assert runner.run(0, base)["error"] is None
        bad["on"] = True
        row = runner.run(1, base)
        assert runner.masters_built == 1          # the failing case ran on reset instances
        bad["on"] = False
        after = runner.run(2, base)
    finally:
        runner.close()
    assert row["error"].startswith("FMU instance 'guidance' failed")
    assert "accel_max = 0.0" in row["error"]     # the guidance's own words
    assert "\n" not in row["error"]
    assert after["error"] is None and runner.masters_built == 2
