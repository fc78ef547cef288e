"""The ``rendezvous`` command line: outputs, exit codes, errors, determinism."""

import csv
import json
import shutil

import pytest
from click.testing import CliRunner

from fmu_support import interrupt_once_simulated, sigint_default

from cosim import cli, system


@pytest.fixture(scope="module")
def fmu_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("cli_fmus")
    system.ensure_fmus(out)
    return out


def invoke(*args):
    return CliRunner().invoke(cli.main, [str(a) for a in args], catch_exceptions=False)


def test_run_writes_all_outputs_and_exits_0_on_rendezvous(fmu_dir, tmp_path):
    out = tmp_path / "fig2"
    res = invoke("run", "--quiet", "--fmus", fmu_dir, "--out", out)
    assert res.exit_code == 0, res.output
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary) == {"scenario", "plant", "rendezvous", "time_s", "sim_time_s",
                            "final_distance_ft", "final_heading_error_deg",
                            "final_airspeed_error_fps", "min_distance_ft", "steps",
                            "wall_time_s", "real_time_factor", "error", "ending"}
    assert summary["scenario"] == "Fig. 2" and summary["rendezvous"] is True
    assert summary["ending"] == "rendezvous"
    assert summary["error"] is None and summary["final_distance_ft"] < 19.0
    with open(out / "results.csv") as fh:
        header = next(csv.reader(fh))
    assert header[0] == "time_s"
    units = ("_ft", "_fps", "_deg", "_dps", "_fps2", "_s", "_nd")
    assert all(h.endswith(units) for h in header), header
    assert "receiver_north_ft" in header and "guidance_heading_rate_cmd_dps" in header
    for png in ("trajectory.png", "controls.png"):
        assert (out / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "rendezvous" in res.output and "final distance, ft" in res.output


def test_same_scenario_gives_a_byte_identical_results_file(fmu_dir, tmp_path):
    scen = tmp_path / "short.toml"
    text = (system.Path(cli.scenario_mod.SCENARIO_DIR) / "fig2.toml").read_text()
    scen.write_text(text.replace("stop_time_s = 2000.0", "stop_time_s = 40.0"))
    a = invoke("run", scen, "--quiet", "--fmus", fmu_dir, "--out", tmp_path / "a")
    b = invoke("run", scen, "--quiet", "--fmus", fmu_dir, "--out", tmp_path / "b")
    assert a.exit_code == b.exit_code == 1      # stop time reached without rendezvous
    assert (tmp_path / "a/results.csv").read_bytes() == (tmp_path / "b/results.csv").read_bytes()
    summary = json.loads((tmp_path / "a/summary.json").read_text())
    assert summary["rendezvous"] is False and summary["ending"] == "stop time"


@pytest.mark.parametrize("edit, message", [
    (("heading_deg = 90.0", "heading_dg = 90.0"), "unknown key 'receiver.heading_dg'; did you mean 'heading_deg'"),
    (("airspeed_fps = 750.0", "airspeed_fps = 900.0"), "'receiver.airspeed_fps' = 900.0 is out of range: must be in [600, 800]"),
    (("step_s = 0.0125", "step_s = -1"), "'simulation.step_s' = -1 is out of range"),
    (("north_fps = [40.0, -40.0,", "north_fps = [40.0,"), "'wind.north_fps' has 6 entries but 'wind.east_ft' has 7"),
    (('plant = "point-mass"', 'plant = "rigid"'), "'simulation.plant' = 'rigid' is not allowed"),
])
def test_invalid_scenario_exits_2_naming_key_value_and_range(tmp_path, edit, message):
    text = (system.Path(cli.scenario_mod.SCENARIO_DIR) / "fig2.toml").read_text()
    assert edit[0] in text
    scen = tmp_path / "bad.toml"
    scen.write_text(text.replace(edit[0], edit[1], 1))
    res = CliRunner().invoke(cli.main, ["run", str(scen), "--quiet"])
    assert res.exit_code == 2
    assert message in res.output


def test_unknown_scenario_name_suggests_a_shipped_one():
    res = CliRunner().invoke(cli.main, ["run", "table2_sqare", "--quiet"])
    assert res.exit_code == 2 and "did you mean 'table2_square'" in res.output


def test_a_folder_named_like_a_shipped_scenario_or_campaign_does_not_hide_it(tmp_path,
                                                                             monkeypatch):
    # `rendezvous run fig2 --out fig2` leaves a folder fig2; the next `run fig2` in the same
    # place must still mean the shipped scenario, and `sweep envelope` the shipped campaign.
    from cosim import scenario
    from cosim.campaigns import campaign
    monkeypatch.chdir(tmp_path)
    (tmp_path / "fig2").mkdir()
    (tmp_path / "envelope").mkdir()
    assert scenario.resolve("fig2") == scenario.SCENARIO_DIR / "fig2.toml"
    assert campaign.resolve("envelope") == campaign.CAMPAIGN_DIR / "envelope.toml"
    # A path to the folder is still the folder, and says so.
    assert scenario.resolve("./fig2").resolve() == tmp_path / "fig2"
    res = CliRunner().invoke(cli.main, ["run", "./fig2", "--quiet"])
    assert res.exit_code == 2 and "is a folder, not a scenario file" in res.output
    res = CliRunner().invoke(cli.main, ["sweep", "envelop"])
    assert res.exit_code == 2 and "did you mean 'envelope'" in res.output


def test_fmu_failure_exits_3_with_log_and_partial_results(fmu_dir, tmp_path, monkeypatch):
    real = system.components

    def broken(case, fmu_dir_, **kw):      # an FMU that rejects its parameters
        comps = real(case, fmu_dir_, **kw)
        comps[0].parameters["accel_max"] = 0.0
        return comps

    monkeypatch.setattr(system, "components", broken)
    out = tmp_path / "fail"
    res = invoke("run", "--quiet", "--fmus", fmu_dir, "--out", out)
    assert res.exit_code == 3
    summary = json.loads((out / "summary.json").read_text())
    assert "guidance" in summary["error"] and "accel_max = 0.0" in summary["error"]
    assert summary["ending"] == "FMU failure"
    assert (out / "results.csv").read_text().count("\n") == 2     # header + t = 0


def test_ctrl_c_writes_partial_results(fmu_dir, tmp_path, monkeypatch):
    def interrupt(self, t, rng):
        if t >= 10.0:
            raise KeyboardInterrupt
    monkeypatch.setattr(cli._Progress, "__call__", interrupt)
    out = tmp_path / "int"
    res = invoke("run", "--fmus", fmu_dir, "--out", out)
    assert res.exit_code == 130
    summary = json.loads((out / "summary.json").read_text())
    assert summary["error"].startswith("interrupted") and summary["sim_time_s"] == 10.0
    assert summary["ending"] == "interrupted"
    rows = (out / "results.csv").read_text().splitlines()
    assert len(rows) == 1 + 801


def test_missing_or_stale_fmus_are_built(tmp_path):
    from fmus import build
    every = len(build.FMU_SPECS) * len(build.FMI_VERSIONS)   # a stale folder: all rebuilt
    d = tmp_path / "f"
    assert len(system.ensure_fmus(d)) == every >= 4
    assert system.ensure_fmus(d) == []
    (d / "WindField.fmu").unlink()
    assert [p.name for p in system.ensure_fmus(d)] == ["WindField.fmu"]
    (d / build.FINGERPRINT_FILE).write_text("old\n")
    assert len(system.ensure_fmus(d)) == every


def test_bench_prints_every_figure_with_the_load(fmu_dir, tmp_path):
    """On a 5 s case: in-process and FMU timings, FMI cost, identical results, 6-DOF,
    the whole command, and the load average beside them."""
    text = (system.Path(cli.scenario_mod.SCENARIO_DIR) / "fig2.toml").read_text()
    assert "stop_time_s = 2000.0" in text
    short = tmp_path / "short.toml"
    short.write_text(text.replace("stop_time_s = 2000.0", "stop_time_s = 5.0"))
    res = invoke("bench", str(short), "--fmus", fmu_dir, "--repeat", "1")
    assert res.exit_code == 0, res.output
    out = res.output
    assert "400 steps of 0.0125 s, 5.0 s simulated" in out
    for label in ("in-process (no FMI):", "FMUs + fmpy master (6 instances):", "FMI cost:",
                  "6-DOF through the FMUs:", "6-DOF in-process (JSBSim floor):",
                  f"rendezvous run {short} (whole):"):
        line = next((x for x in out.splitlines() if label in x), None)
        assert line is not None, (label, out)
    assert "results identical:" in out and "yes (every recorded series" in out
    assert "master's step loop: C, " in out     # the FMUs' compiler built it too
    assert out.count("load average") >= 4
    assert "target" not in out and "missed" not in out and " met" not in out   # figures only


def test_bench_prints_the_whole_commands_best_and_median_wall_time():
    """The whole command varies from run to run on a shared machine: the best wall
    time is printed, and the median beside it."""
    from cosim import benchmark
    (line,) = benchmark.command_lines("fig2", [1.9, 1.4, 1.6], [2.5, 2.0, 2.2])
    assert line.endswith("wall   1.40 s, CPU 2.00 s (best of 3, median 1.60 s; FMUs built)")
    (line,) = benchmark.command_lines("fig2", [1.7], [2.5])
    assert line.endswith("wall   1.70 s, CPU 2.50 s (best of 1; FMUs built)")


def test_an_fmu_error_in_a_step_reaches_the_output_and_summary_with_its_own_text(
        fmu_dir, tmp_path):
    """The receiver (6-DOF) rejects a step that is not a whole number of JSBSim steps:
    its own explanation is printed and stored, not only the status."""
    text = (system.Path(cli.scenario_mod.SCENARIO_DIR) / "fig2.toml").read_text()
    for old, new in (('plant = "point-mass"', 'plant = "jsbsim"'),
                     ("step_s = 0.0125", "step_s = 0.01"),
                     ("stop_time_s = 2000.0", "stop_time_s = 5.0")):
        assert old in text
        text = text.replace(old, new)
    scen = tmp_path / "step.toml"
    scen.write_text(text)
    out = tmp_path / "step"
    res = CliRunner().invoke(cli.main, ["run", str(scen), "--quiet", "--fmus", str(fmu_dir),
                                        "--out", str(out)])
    assert res.exit_code == 3, res.output
    assert "FMU instance 'receiver' failed in fmi2DoStep at t = 0 s" in res.output
    summary = json.loads((out / "summary.json").read_text())
    assert summary["error"].startswith("FMU instance 'receiver' failed")
    for text in (res.output, summary["error"]):   # the receiver's own words
        assert "JSBSim steps" in text and "0.00625" in text, text


# --- Ctrl-C: a real SIGINT sent to a `rendezvous run` process --------------------------
# The driver runs the command line in its own process and sends itself SIGINT at one
# chosen point, so each point is hit every time (no timing).
SIGINT_DRIVER = r'''
import gc, os, signal, sys
from cosim import cli, master, report, system

mode = sys.argv[1]
COMMAND = os.getpid()


def kill():
    # as a Ctrl-C in a terminal: to the command, and to the figures' worker process
    # (cosim.plot_worker) when it is the one that gets here
    os.kill(COMMAND, signal.SIGINT)
    if os.getpid() != COMMAND:
        os.kill(os.getpid(), signal.SIGINT)


def before(module, name, when=lambda *a: True):
    real = getattr(module, name)
    def wrapper(*a, **kw):
        if when(*a):
            kill()
        return real(*a, **kw)
    setattr(module, name, wrapper)


if mode == "construct":        # while the master reads the model descriptions
    before(master, "read_model_description")
elif mode == "start":          # as the third instance starts
    count = []
    before(master._Instance, "start", lambda *a: count.append(1) or len(count) == 3)
elif mode == "loop":           # in the master's loop (its stop condition), at t = 5 s
    real_run = master.Master.run
    def run(self, *a, stop_condition=None, **kw):
        def cond(t, watched):
            if t >= 5.0:
                kill()
            return stop_condition(t, watched)
        return real_run(self, *a, stop_condition=cond, **kw)
    master.Master.run = run
elif mode == "fmu":            # inside the guidance FMU's Python step, at t = 5 s
    real_start = master.Master.start
    def start(self, *a, **kw):
        real_start(self, *a, **kw)
        for obj in gc.get_objects():
            if isinstance(getattr(type(obj), "advance", None), type(start)) and \
                    getattr(obj, "instance_name", None) == "guidance":
                # the slave's advance: what every doStep runs once its checks passed
                def advance(model, t, h, inputs, _real=obj.advance):
                    if t >= 5.0:
                        kill()
                        sum(range(1000))   # the FMU's own Python code: it lands here
                    return _real(model, t, h, inputs)
                obj.advance = advance
    master.Master.start = start
elif mode == "wrapup":         # after the master's run, in the system's end state
    before(system, "end_state")
elif mode == "write":          # as results.csv is written
    before(report, "write_csv")
elif mode == "plot":           # as the figures are drawn
    before(report, "plot_trajectory")
elif mode == "ensure":         # as run checks that the FMUs are built
    before(system, "ensure_fmus")
elif mode == "summary":        # as summary.json is written
    before(report, "write_summary")
elif mode == "png":            # as matplotlib saves the first figure
    import matplotlib.figure
    before(matplotlib.figure.Figure, "savefig")
elif mode == "last":           # as the last line is printed, everything written
    real_echo = cli.click.echo
    def echo(message=None, *a, **kw):
        if isinstance(message, str) and message.startswith("  outputs in"):
            kill()
        return real_echo(message, *a, **kw)
    cli.click.echo = echo
elif mode == "exit":           # as the process exits, its ending decided and written
    real_exit = sys.exit
    def exit(code=None):
        # what Python's shutdown then does (signalmodule.c, _PySignal_Fini): a handler
        # that is a Python function goes back to SIG_DFL, SIG_IGN stays
        if callable(signal.getsignal(signal.SIGINT)):
            signal.signal(signal.SIGINT, signal.SIG_DFL)
        kill()
        sum(range(10000))
        real_exit(code)
    cli.sys.exit = exit
sys.argv = ["rendezvous", "run", *sys.argv[2:]]
cli.main()
'''


def _short_scenario(tmp_path, stop_time="20.0"):
    text = (system.Path(cli.scenario_mod.SCENARIO_DIR) / "fig2.toml").read_text()
    scen = tmp_path / "short.toml"
    scen.write_text(text.replace("stop_time_s = 2000.0", f"stop_time_s = {stop_time}"))
    return scen


def _check_partial_outputs(out, header_only=False):
    """results.csv and summary.json present, parseable and consistent; returns the
    summary and the results' rows (without the header)."""
    summary = json.loads((out / "summary.json").read_text())
    assert summary["error"].startswith("interrupted"), summary["error"]
    assert summary["ending"] == "interrupted"
    with open(out / "results.csv", newline="") as fh:
        rows = list(csv.reader(fh))
    header, data = rows[0], rows[1:]
    assert header[0] == "time_s"
    assert all(len(r) == len(header) for r in data)
    times = [float(r[0]) for r in data]
    assert times == sorted(times)
    if header_only:
        assert data == []
    else:
        # every step done is recorded: the last row is the summary's simulated time
        assert times and times[-1] == pytest.approx(summary["sim_time_s"], abs=1e-9)
        assert len(data) == summary["steps"] + 1
    assert not list(out.glob(".*.tmp"))
    for png in out.glob("*.png"):      # a figure is whole or absent
        assert png.read_bytes().endswith(b"IEND\xaeB`\x82"), png
    return summary, data


@pytest.mark.parametrize("mode, rows, error", [
    ("construct", 0, "interrupted at t = 0.0000 s"),
    ("start", 0, "interrupted at t = 0.0000 s"),
    ("ensure", 0, "interrupted before the run started"),
    # noted in the stop condition at t = 5 s, acted on before the next step
    ("loop", 401, "interrupted at t = 5.0000 s"),
    # noted inside the guidance FMU's step from t = 5 s: the step completes (no FMU
    # call is cut), the run ends before the next one
    ("fmu", 402, "interrupted at t = 5.0125 s"),
    ("wrapup", 1601, "interrupted after the run"),
    ("write", 1601, "interrupted during output writing"),
    ("summary", 1601, "interrupted during output writing"),
    ("plot", 1601, "interrupted during output writing"),
    ("png", 1601, "interrupted during output writing"),
    ("last", 1601, "interrupted after the outputs were written"),
])
def test_sigint_anywhere_in_run_exits_130_with_partial_results(fmu_dir, tmp_path, mode,
                                                                rows, error):
    import subprocess
    import sys
    driver = tmp_path / "driver.py"
    driver.write_text(SIGINT_DRIVER)
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, str(driver), mode, str(_short_scenario(tmp_path)),
                           "--quiet", "--fmus", str(fmu_dir), "--out", str(out)],
                          capture_output=True, text=True, timeout=300,
                          preexec_fn=sigint_default)
    assert proc.returncode == 130, proc.stdout + proc.stderr
    assert "Traceback" not in proc.stderr and "Aborted" not in proc.stderr, proc.stderr
    summary, data = _check_partial_outputs(out, header_only=rows == 0)
    assert len(data) == rows
    assert summary["error"] == error
    assert f"{error}: partial results in" in proc.stderr


def test_a_sigint_once_the_ending_is_decided_changes_nothing(fmu_dir, tmp_path):
    """Sent as `run` exits: ignored, so that the exit status and summary.json agree
    (Python's shutdown would otherwise let the signal kill the process)."""
    import subprocess
    import sys
    driver = tmp_path / "driver.py"
    driver.write_text(SIGINT_DRIVER)
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, str(driver), "exit",
                           str(_short_scenario(tmp_path, "2.0")), "--quiet", "--fmus",
                           str(fmu_dir), "--out", str(out)],
                          capture_output=True, text=True, timeout=300,
                          preexec_fn=sigint_default)
    assert proc.returncode == 1, proc.stdout + proc.stderr
    assert json.loads((out / "summary.json").read_text())["ending"] == "stop time"


def test_sigint_from_outside_during_the_run_exits_130_with_partial_results(fmu_dir,
                                                                           tmp_path):
    """The real thing: `rendezvous run` in its own process, SIGINT sent once its
    progress bar shows at least 20 s simulated (wherever that lands)."""
    out = tmp_path / "out"
    code, stdout, stderr = interrupt_once_simulated(
        ["run", "table2_square", "--fmus", fmu_dir, "--out", out], 20)
    assert code == 130, stdout + stderr
    assert "Traceback" not in stderr
    summary, data = _check_partial_outputs(out)
    assert summary["sim_time_s"] >= 20.0 and len(data) >= 1601


# --- real processes: one output folder, one FMU folder, SIGKILL -------------------------

def _rendezvous(*args):
    import sys
    return [sys.executable, "-m", "cosim.cli", *[str(a) for a in args]]


def _run_until(args, seconds, env=None):
    """``rendezvous run ARGS`` started and read until its progress bar shows
    ``seconds`` simulated: (process, stderr so far)."""
    import os
    import re
    import subprocess
    proc = subprocess.Popen(_rendezvous("run", *args), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, preexec_fn=sigint_default, env=env)
    seen = b""
    while True:
        chunk = os.read(proc.stderr.fileno(), 4096)
        if not chunk:
            proc.kill()
            raise AssertionError(f"the run ended before {seconds} s: {seen[-800:]!r}")
        seen += chunk
        done = [int(x) for x in re.findall(rb"\| (\d+)/\d+ s", seen)]
        if done and max(done) >= seconds:
            return proc, seen


def test_a_second_run_into_the_same_out_exits_2_and_mixes_nothing(fmu_dir, tmp_path):
    import signal
    import subprocess
    out = tmp_path / "out"
    first, _ = _run_until(["table2_square", "--fmus", fmu_dir, "--out", out], 5)
    try:
        second = subprocess.run(_rendezvous("run", _short_scenario(tmp_path), "--quiet",
                                            "--fmus", fmu_dir, "--out", out),
                                capture_output=True, text=True, timeout=300)
    finally:
        first.send_signal(signal.SIGINT)
        first.communicate(timeout=120)
    assert second.returncode == 2, second.stderr
    assert second.stderr.strip().splitlines() == [
        f"error: --out {out}: another rendezvous run is writing into it; wait for that run "
        f"to end or give another --out"]
    assert first.returncode == 130
    summary, data = _check_partial_outputs(out)       # the first run's, whole
    assert summary["scenario"] == cli.load_scenario("table2_square").case.name
    # the folder is free again once the first run has ended
    third = subprocess.run(_rendezvous("run", _short_scenario(tmp_path), "--quiet",
                                       "--fmus", fmu_dir, "--out", out),
                           capture_output=True, text=True, timeout=300)
    assert third.returncode == 1, third.stderr
    assert json.loads((out / "summary.json").read_text())["ending"] == "stop time"


def test_two_builds_into_one_folder_both_succeed_and_leave_no_partial_file(tmp_path):
    import os
    import subprocess
    import zipfile
    from fmpy import read_model_description
    d = tmp_path / "fmus"
    d.mkdir()
    dead = subprocess.Popen(["true"])
    dead.wait()
    stale = d / f".WindField.fmu.{dead.pid}-x1.partial"    # a build killed long ago
    alive = d / f".WindField.fmu.{os.getpid()}-x2.partial"  # one of a running build
    stale.write_text("half")
    alive.write_text("half")
    procs = [subprocess.Popen(_rendezvous("build", "--out", d), stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for _ in range(2)]
    results = [p.communicate(timeout=600) for p in procs]
    assert [p.returncode for p in procs] == [0, 0], results
    from fmus.build import FMU_SPECS
    for spec in FMU_SPECS:
        with zipfile.ZipFile(d / f"{spec.name}.fmu") as z:
            assert z.testzip() is None
        assert read_model_description(str(d / f"{spec.name}.fmu")).modelName == spec.name
    assert sorted(p.name for p in d.glob(".*.partial")) == [alive.name]


def test_a_killed_run_leaves_a_folder_that_the_next_run_removes(fmu_dir, tmp_path):
    import os
    import subprocess
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    env = dict(os.environ, TMPDIR=str(tmp))
    proc, _ = _run_until(["table2_square", "--fmus", fmu_dir, "--out", tmp_path / "a"], 2,
                         env=env)
    left = list(tmp.glob(f"rendezvous-fmus-{proc.pid}-*"))
    proc.kill()
    proc.wait()
    assert len(left) == 1 and any(left[0].rglob("*.so")), list(tmp.iterdir())
    res = subprocess.run(_rendezvous("run", _short_scenario(tmp_path, "1.0"), "--quiet",
                                     "--fmus", fmu_dir, "--out", tmp_path / "b"),
                         capture_output=True, text=True, env=env, timeout=300)
    assert res.returncode == 1, res.stderr
    assert not left[0].exists()
    assert not [p for p in tmp.iterdir() if p.name.startswith("rendezvous-")]


def test_a_killed_build_leaves_a_folder_that_the_next_build_removes(tmp_path):
    import os
    import subprocess
    import time
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    env = dict(os.environ, TMPDIR=str(tmp))
    proc = subprocess.Popen(_rendezvous("build", "--out", tmp_path / "a"), env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 300
        while not (left := list(tmp.glob(f"rendezvous_fmu_build_{proc.pid}-*/stage_*"))):
            assert proc.poll() is None and time.monotonic() < deadline, "no build folder"
            time.sleep(0.02)
    finally:
        proc.kill()
        proc.wait()
    folder = left[0].parent
    assert folder.exists()
    res = subprocess.run(_rendezvous("build", "--fmus", tmp_path / "b", "WindField"), env=env,
                         capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr
    assert not folder.exists()
    assert not list(tmp.glob("rendezvous_fmu_build_*"))


def test_the_progress_bars_first_estimate_comes_from_the_stepping_alone():
    """A slow start (FMU instances starting, a loaded machine) before the first step
    does not enter the estimate of the time left: stepping at about 100 simulated s
    per s toward a 2000 s stop time, every estimate printed is under a minute."""
    import io
    import re
    import time as time_mod

    out = io.StringIO()
    bar = cli._Progress(2000.0, file=out)
    time_mod.sleep(1.0)                      # the start before the first step
    for t in range(1, 60):
        bar(float(t), 1000.0)
        time_mod.sleep(0.01)
    bar.close()
    remaining = re.findall(r"<(\d+):(\d+)(?::(\d+))?", out.getvalue())
    assert remaining, out.getvalue()
    for parts in remaining:
        h, m, s = (0, *map(int, parts[:2])) if not parts[2] else map(int, parts)
        assert 3600 * h + 60 * m + s < 60, out.getvalue()


def test_run_says_where_it_builds_the_fmus(tmp_path, monkeypatch):
    from fmus import build

    def no_compiler(*args, **kwargs):
        raise build.BuildError("no C compiler (test)")
    monkeypatch.setattr(build, "build_fmus", no_compiler)
    monkeypatch.chdir(tmp_path)
    res = invoke("run", "--quiet")
    assert res.exit_code == 3
    assert (f"building the FMUs into {tmp_path.resolve() / 'fmus'}/ (none there yet; "
            f"--fmus DIR builds them elsewhere)") in res.output
    assert "could not build the FMUs into fmus: no C compiler (test)" in res.output


def test_the_top_level_help_lines_are_complete():
    res = invoke("--help")
    commands = res.output.split("Commands:\n", 1)[1].splitlines()
    assert len(commands) == len(cli.main.commands)
    for line in commands:
        assert not line.rstrip().endswith("...") and line.rstrip().endswith("."), line
