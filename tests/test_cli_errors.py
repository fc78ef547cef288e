"""Adversarial command-line input (issue 13, items 2 and 3): every bad scenario,
argument, output folder or FMU gives exit 2 (fix the input) or 3 (the FMUs or the
machine) with one ``error:`` line that says what to fix, and no traceback."""

import os
import re
import sys

import pytest
from click.testing import CliRunner

from cosim import cli, scenario as scenario_mod
from campaign_support import heading_campaign
from cli_support import one_error_line

FIG2 = (scenario_mod.SCENARIO_DIR / "fig2.toml").read_text()
MANEUVER = ("[[tanker.maneuver]]\nstart_s = 30.0\nduration_s = 90.0\nturn_rate_dps = 1.0      # + = clockwise (right)\naccel_fps2 = 0.0\n")


def run(*args, **kw):
    """``rendezvous ARGS``: (exit code, output); an escaped exception fails the test."""
    res = CliRunner().invoke(cli.main, [str(a) for a in args], catch_exceptions=True, **kw)
    if res.exception is not None and not isinstance(res.exception, SystemExit):
        raise res.exception
    return res.exit_code, res.output


def edited(tmp_path, *edits, name="bad.toml"):
    text = FIG2
    for old, new in edits:
        assert old in text, old
        text = text.replace(old, new, 1)
    path = tmp_path / name
    path.write_text(text)
    return path


# --- item 3: validation gaps ------------------------------------------------------------

@pytest.mark.parametrize("edits, message", [
    # above the 6-DOF FMU's 25,000 m, for either aircraft
    ((("altitude_ft = 25000.0", "altitude_ft = 90000.0"),),
     "'tanker.altitude_ft' = 90000.0 is out of range: must be a number in [-984, 82020] ft "
     "(the 6-DOF FMU's -300 to 25,000 m)"),
    ((("altitude_ft = 24000.0", "altitude_ft = 82021.0"),),
     "'receiver.altitude_ft' = 82021.0 is out of range: must be a number in [-984, 82020] ft"),
    # the receiver's default, tanker - 1,000 ft, below the FMU's -300 m
    ((("altitude_ft = 24000.0", "# altitude_ft"), ("altitude_ft = 25000.0", "altitude_ft = 0.0")),
     "'receiver.altitude_ft' not given: its default, 'tanker.altitude_ft' - 1000 = -1000 ft, "
     "is out of range: must be a number in [-984, 82020] ft"),
    (((MANEUVER, "maneuver = false\n"),),
     "'tanker.maneuver' = False must be an array of tables"),
    (((MANEUVER, "maneuver = 0\n"),),
     "'tanker.maneuver' = 0 must be an array of tables"),
    ((("north_fps = [40.0, -40.0,", "north_fps = [40.0, -1e9,"),),
     "'wind.north_fps[1]' = -1000000000.0 is out of range: must be a number in [-1000, 1000] "
     "ft/s"),
    ((("north_fps = [40.0, -40.0,", "east_fps = [0, 0, 0, 0, 0, 0, 1001]\nnorth_fps = [40.0, -40.0,"),),
     "'wind.east_fps[6]' = 1001 is out of range: must be a number in [-1000, 1000] ft/s"),
    # start positions the FMUs cannot fly (1e308 ft made the guidance's outputs NaN)
    ((("north_ft = 15000.0", "north_ft = 1e308"),),
     "'receiver.north_ft' = 1e+308 is out of range: must be a number in [-3.2e+07, 3.2e+07] "
     "ft (the 6-DOF FMU's frame: +-9,900 km, beyond which latitude wraps)"),
    ((("east_ft = 0.0", "east_ft = -6.6e7"),),
     "'tanker.east_ft' = -66000000.0 is out of range: must be a number in [-6.5e+07, "
     "6.5e+07] ft (the 6-DOF FMU's frame: +-20,000 km, beyond which longitude wraps)"),
    ((("step_s = 0.0125", "step_s = 1e-9"),),
     "'simulation.step_s' = 1e-09 is out of range: must be a number in [0.0001, 1] s"),
    # a wind table out of order: the user's key and units, not east_breakpoints in m
    ((("0.0, 50000.0, 100000.0, 150000.0, 200000.0", "0.0, 50000.0, 150000.0, 100000.0, 200000.0"),),
     "'wind.east_ft[5]' = 100000.0 ft is out of order: the breakpoints must be strictly "
     "increasing, so above 'wind.east_ft[4]' = 150000.0 ft"),
])
def test_validation_gap_exits_2_at_the_scenario_check(tmp_path, edits, message):
    code, out = run("run", edited(tmp_path, *edits), "--quiet", "--out", tmp_path / "o")
    assert code == 2, out
    assert message in one_error_line(out)
    assert not (tmp_path / "o").exists()      # refused before anything ran


def test_the_bounds_themselves_are_accepted():
    d = scenario_mod.tomllib.loads(FIG2)
    d["tanker"]["altitude_ft"], d["receiver"]["altitude_ft"] = 82020.0, -984.0
    d["simulation"]["step_s"] = 1e-4
    d["wind"]["north_fps"][0] = -1000.0
    scenario_mod.parse(d)
    del d["receiver"]["altitude_ft"]                 # default 81,020 ft
    assert scenario_mod.parse(d).receiver_altitude_ft == 81020.0
    d["tanker"]["maneuver"] = []                     # an empty array is no maneuver
    assert len(scenario_mod.parse(d).case.flight_plan.segments) == 0
    d["receiver"].update(north_ft=3.2e7, east_ft=-6.5e7)
    d["tanker"].update(north_ft=-3.2e7, east_ft=6.5e7)
    assert scenario_mod.parse(d).case.receiver["north"] == 3.2e7 * 0.3048


def test_the_farthest_start_positions_fly_through_the_fmus(good_fmus, tmp_path):
    """Both aircraft at opposite corners of the allowed positions: the FMUs fly them
    (the guidance's outputs stay finite), to the stop time."""
    import json

    path = edited(tmp_path, ("north_ft = 15000.0", "north_ft = 3.2e7"),
                  ("east_ft = -36500.0", "east_ft = -6.5e7"),
                  ("north_ft = 0.0", "north_ft = -3.2e7"), ("east_ft = 0.0", "east_ft = 6.5e7"),
                  ("stop_time_s = 2000.0", "stop_time_s = 2.0"))
    code, out = run("run", path, "--quiet", "--out", tmp_path / "o", "--fmus", good_fmus)
    assert code == 1, out                     # stop time reached, no FMU failure
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert summary["error"] is None and summary["ending"] == "stop time"
    assert 4.4e7 < summary["final_distance_ft"] * 0.3048 < 4.5e7


def test_a_scenario_with_a_utf8_byte_order_mark_is_read(good_fmus, tmp_path):
    path = tmp_path / "bom.toml"
    path.write_bytes(b"\xef\xbb\xbf" + FIG2.encode("utf-8"))
    assert repr(scenario_mod.load(path).case) == repr(scenario_mod.load("fig2").case)
    short = FIG2.replace("stop_time_s = 2000.0", "stop_time_s = 0.5", 1)
    path.write_bytes(b"\xef\xbb\xbf" + short.encode("utf-8"))
    code, out = run("run", path, "--quiet", "--out", tmp_path / "o", "--fmus", good_fmus)
    assert code == 1, out                     # read and flown to its stop time


@pytest.mark.parametrize("name", ["a\x1b[2Jcleared", "bell\x07", "line\nbreak",
                                  "over\u202eride", "nul\x00"])
def test_control_characters_in_name_are_rejected_and_not_echoed_raw(tmp_path, name):
    import json
    path = tmp_path / "bad.toml"
    path.write_text(FIG2.replace('name = "Fig. 2"', f"name = {json.dumps(name)}", 1))
    assert f"name = {json.dumps(name)}" in path.read_text()
    code, out = run("run", path, "--quiet", "--out", tmp_path / "o")
    assert code == 2, out
    line = one_error_line(out)
    assert "must not contain control characters" in line
    assert not re.search(r"[\x00-\x08\x0b-\x1f\x7f\u202e]", out), repr(out)


# --- item 2: one line instead of a traceback ----------------------------------------------

def test_a_scenario_that_is_a_folder_exits_2(tmp_path):
    code, out = run("run", tmp_path, "--quiet", "--out", tmp_path / "o")
    assert code == 2
    assert f"{tmp_path}: is a folder, not a scenario file" in one_error_line(out)


def test_a_scenario_that_is_not_utf8_exits_2(tmp_path):
    path = tmp_path / "latin1.toml"
    path.write_bytes(FIG2.replace('"Fig. 2"', '"Fig. 2 \xe9t\xe9"').encode("latin-1"))
    code, out = run("run", path, "--quiet", "--out", tmp_path / "o")
    assert code == 2
    assert "not a UTF-8 text file (byte 0xe9" in one_error_line(out)


def test_toml_nested_5000_deep_exits_2(tmp_path):
    path = tmp_path / "deep.toml"
    path.write_text("x = " + "[" * 5000 + "]" * 5000 + "\n")
    code, out = run("run", path, "--quiet", "--out", tmp_path / "o")
    assert code == 2
    assert "nested too deeply" in one_error_line(out)


@pytest.mark.parametrize("where, message", [
    ("file/sub", "cannot write there: Not a directory (a file is in the way); give another --out"),
    ("/dev/full", "--out /dev/full: exists and is not a folder"),
])
def test_an_output_folder_that_cannot_be_made_exits_2_before_the_run(tmp_path, monkeypatch,
                                                                    where, message):
    (tmp_path / "file").write_text("x")
    monkeypatch.chdir(tmp_path)
    ran = []
    monkeypatch.setattr(cli, "_simulate", lambda *a, **k: ran.append(1))
    code, out = run("run", "fig2", "--quiet", "--out", where)
    assert code == 2 and not ran
    assert message in one_error_line(out)


def test_a_folder_the_machine_refuses_exits_2_before_the_run(tmp_path, monkeypatch):
    """A folder that refuses new files (a read-only one does not refuse root, whom CI
    runs as; /proc/self refuses everyone) fails the writability check before the run."""
    ran = []
    monkeypatch.setattr(cli, "_simulate", lambda *a, **k: ran.append(1))
    code, out = run("run", "fig2", "--quiet", "--out", "/proc/self")
    assert code == 2 and not ran
    assert "--out /proc/self: cannot write there" in one_error_line(out)


def test_the_output_folder_is_named_after_what_was_typed(tmp_path, monkeypatch):
    """Not after the scenario's ``name``: a shipped name as typed, a file by its name
    (so a name longer than a file name makes no folder name at all)."""
    from cosim import cli

    def stop(*args, **kwargs):
        raise KeyboardInterrupt       # the run's outputs are written as if interrupted
    monkeypatch.setattr(cli, "_simulate", stop)
    path = tmp_path / "long.toml"
    path.write_text(FIG2.replace('name = "Fig. 2"', f'name = "{"x" * 300}"', 1))
    monkeypatch.chdir(tmp_path)
    for typed, folder in ((path, "long"), ("table2_square", "table2_square")):
        code, out = run("run", typed, "--quiet")
        assert code == 130, out
        assert (tmp_path / "results" / folder / "summary.json").is_file(), out
    assert sorted(p.name for p in (tmp_path / "results").iterdir()) == ["long", "table2_square"]


def test_disk_full_while_writing_the_outputs_exits_3(tmp_path, monkeypatch):
    def full(*a, **k):
        raise OSError(28, "No space left on device")
    monkeypatch.setattr(cli, "_simulate", lambda *a, **k: cli.engines.simulate_with(
        dataclasses_replace_stop(a[0]), "reference", a[4]))
    monkeypatch.setattr(cli.report, "write_csv", full)
    code, out = run("run", "fig2", "--quiet", "--out", tmp_path / "o")
    assert code == 3
    assert "could not write the outputs (output writing) into" in one_error_line(out)
    assert "No space left on device; free some space or give another --out" in out


def dataclasses_replace_stop(case):
    import dataclasses
    return dataclasses.replace(case, stop_time=1.0)


@pytest.fixture(scope="module")
def good_fmus(fmus, tmp_path_factory):
    """The session's FMUs (conftest), stamped with the sources' fingerprint."""
    from fmu_support import prebuilt_fmu_dir

    return prebuilt_fmu_dir(fmus, tmp_path_factory.mktemp("good") / "fmus")


def _broken_copy(good, tmp_path, how):
    import shutil
    import zipfile
    d = tmp_path / "fmus"
    shutil.copytree(good, d)
    fmu = d / "WindField.fmu"
    if how == "empty":
        fmu.write_bytes(b"")
    elif how == "truncated":
        fmu.write_bytes(fmu.read_bytes()[:5000])
    elif how == "not a zip":
        fmu.write_text("hello\n")
    else:
        with zipfile.ZipFile(good / "WindField.fmu") as src, \
                zipfile.ZipFile(fmu, "w") as dst:
            for item in src.infolist():
                data = src.read(item)
                if how == "broken description" and item.filename == "modelDescription.xml":
                    data = b"<fmiModelDescription"
                if how == "missing binary" and item.filename.startswith("binaries/"):
                    continue
                if how == "wrong binary" and item.filename.startswith("binaries/") \
                        and not item.is_dir():
                    data = b"junk"
                if how == "no description" and item.filename == "modelDescription.xml":
                    continue
                if how == "huge description" and item.filename == "modelDescription.xml":
                    data = data.replace(b"<ModelVariables>", b"<ModelVariables><!--" +
                                        b"x" * (50 << 20) + b"-->", 1)
                if how == "syntax error" and item.filename == "resources/wind_field_fmu.py":
                    data += b"\ndef broken(:\n"
                dst.writestr(item, data, zipfile.ZIP_DEFLATED)
    return d


@pytest.mark.parametrize("how, message", [
    ("empty", "FMU file {d}/WindField.fmu is not a zip archive (empty, truncated"),
    ("truncated", "FMU file {d}/WindField.fmu is not a zip archive"),
    ("not a zip", "FMU file {d}/WindField.fmu is not a zip archive"),
    ("no description", "FMU file {d}/WindField.fmu has no modelDescription.xml"),
    ("broken description", "its modelDescription.xml is not a valid FMI model description"),
    ("missing binary", "cannot load FMU file {d}/WindField.fmu: Cannot find shared library"),
    ("wrong binary", "cannot load FMU file {d}/WindField.fmu: Failed to load shared library"),
    ("huge description", "FMU file {d}/WindField.fmu: its modelDescription.xml has "
                         "52,4"),
])
def test_a_broken_fmu_in_fmus_exits_3_with_one_line(good_fmus, tmp_path, how, message):
    import json
    d = _broken_copy(good_fmus, tmp_path, how)
    code, out = run("run", "fig2", "--quiet", "--fmus", d, "--out", tmp_path / "o")
    assert code == 3, out
    line = one_error_line(out)
    assert message.format(d=d) in line and "delete it (missing FMUs are built again)" in line
    # an FMU failure is an ending like any other: summary.json says so
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert summary["ending"] == "FMU failure"
    assert summary["error"].startswith(line[len("error: "):])


def test_a_syntax_error_in_an_fmu_script_exits_3_with_one_line(good_fmus, tmp_path):
    """In a process of its own: in this one an earlier test may have imported the
    FMU's script module already (the FMU would then not compile the broken copy)."""
    import json
    import subprocess
    d = _broken_copy(good_fmus, tmp_path, "syntax error")
    proc = subprocess.run([sys.executable, "-m", "cosim.cli", "run", "fig2", "--quiet",
                           "--fmus", str(d), "--out", str(tmp_path / "o")],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 3, proc.stdout + proc.stderr     # the host stays up
    # the FMU's own words, in one line
    line = one_error_line(proc.stdout + proc.stderr)
    assert (f"instance 'wind_receiver': FMU file {d}/WindField.fmu does not instantiate: "
            f"fmi2Instantiate: cannot create the slave of wind_field_fmu.py: SyntaxError: "
            f"invalid syntax (wind_field_fmu.py, line ") in line
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert summary["ending"] == "FMU failure" and "def broken(:" in summary["error"]


@pytest.mark.parametrize("command, suffix", [("export-ssp", "ssp"), ("export-fmu", "fmu")])
def test_an_export_with_a_syntax_error_in_an_fmu_script_exits_3_with_one_line(
        good_fmus, tmp_path, command, suffix):
    """The exports start the FMUs as run does, so a script that does not compile is
    refused, not packed (a process of its own, as for run)."""
    import subprocess
    d = _broken_copy(good_fmus, tmp_path, "syntax error")
    out_file = tmp_path / f"x.{suffix}"
    proc = subprocess.run([sys.executable, "-m", "cosim.cli", command, "fig2", "--fmus",
                           str(d), "--out", str(out_file)],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 3, proc.stdout + proc.stderr
    line = one_error_line(proc.stdout + proc.stderr)
    assert (f"instance 'wind_receiver': FMU file {d}/WindField.fmu does not instantiate: "
            f"fmi2Instantiate: cannot create the slave of wind_field_fmu.py: SyntaxError: "
            f"invalid syntax (wind_field_fmu.py, line ") in line
    assert not out_file.exists()


def test_a_50_mb_model_description_is_refused_without_reading_it(good_fmus, tmp_path):
    import tracemalloc
    d = _broken_copy(good_fmus, tmp_path, "huge description")
    tracemalloc.start()
    try:
        code, out = run("run", "fig2", "--quiet", "--fmus", d, "--out", tmp_path / "o")
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    import zipfile
    with zipfile.ZipFile(d / "WindField.fmu") as z:
        size = z.getinfo("modelDescription.xml").file_size
    assert size > 50 << 20
    assert code == 3 and f"has {size:,} bytes" in one_error_line(out)
    assert peak < 10 << 20, f"{peak:,} bytes allocated: the description was read"


@pytest.mark.parametrize("command", [["bench"], ["export-ssp", "--out", "{o}/x.ssp"],
                                     ["export-fmu", "--out", "{o}/x.fmu"]])
@pytest.mark.parametrize("broken, code, message", [
    ("scenario", 2, "not valid TOML"),
    ("not a zip", 3, "FMU file {d}/WindField.fmu is not a zip archive"),
    ("huge description", 3, "its modelDescription.xml has 52,4"),
])
def test_bench_and_exports_on_broken_input_exit_2_or_3_with_one_line(
        good_fmus, tmp_path, command, broken, code, message):
    d = good_fmus if broken == "scenario" else _broken_copy(good_fmus, tmp_path, broken)
    scen = "fig2"
    if broken == "scenario":
        scen = tmp_path / "bad.toml"
        scen.write_text("not toml [[[\n")
    args = [a.format(o=tmp_path) for a in command]
    got, out = run(args[0], scen, *args[1:], "--fmus", d)
    assert got == code, out
    assert message.format(d=d) in one_error_line(out)
    assert not list(tmp_path.glob("x.*"))


@pytest.mark.parametrize("command", ["export-ssp", "export-fmu"])
@pytest.mark.parametrize("where, message", [
    ("folder", "--out {t}/folder: is a folder; give a file name (say, {t}/folder/system."),
    ("fifo", "exists and is not a regular file; give a file name"),
    ("file/x.out", "cannot write in {t}/file: a file is in the way; give another --out"),
    ("/proc/x.out", "--out /proc/x.out: cannot write in /proc:"),
])
def test_an_export_to_an_unusable_out_exits_2_and_replaces_nothing(
        good_fmus, tmp_path, command, where, message):
    import os
    (tmp_path / "folder").mkdir()
    os.mkfifo(tmp_path / "fifo")
    (tmp_path / "file").write_text("x")
    target = where if where.startswith("/") else tmp_path / where
    code, out = run(command, "fig2", "--out", target, "--fmus", good_fmus)
    assert code == 2, out
    assert message.format(t=tmp_path) in one_error_line(out)
    assert "Usage:" not in out and len(out.strip().splitlines()) == 1, out
    assert (tmp_path / "folder").is_dir() and not os.path.isfile(tmp_path / "fifo")
    assert (tmp_path / "file").read_text() == "x"


# --- sweep -------------------------------------------------------------------------------

CAMPAIGN = heading_campaign("two", samples=2, stop_time_s=1.0)


def test_sweep_campaign_not_utf8_exits_2(tmp_path):
    path = tmp_path / "camp.toml"
    path.write_bytes(CAMPAIGN.replace('"two"', '"tw\xf6"').encode("latin-1"))
    code, out = run("sweep", path, "--out", tmp_path / "o")
    assert code == 2
    assert "not a UTF-8 text file" in one_error_line(out)


def test_sweep_base_that_is_a_folder_exits_2(tmp_path):
    path = tmp_path / "camp.toml"
    path.write_text(CAMPAIGN.replace('base = "fig2"', 'base = "."'))
    code, out = run("sweep", path, "--out", tmp_path / "o")
    assert code == 2
    assert "'base' = '.'" in (line := one_error_line(out)) and "is a folder" in line


@pytest.mark.parametrize("name, content", [
    ("campaign.json", b"{not json"),
    ("campaign.json", b"\xff\xfe\x00"),
    ("cases.csv", bytes(range(256)) * 4),
])
def test_sweep_into_a_folder_with_a_damaged_file_exits_2(good_fmus, tmp_path, name, content):
    path = tmp_path / "camp.toml"
    path.write_text(CAMPAIGN)
    out_dir = tmp_path / "o"
    out_dir.mkdir()
    (out_dir / name).write_bytes(content)
    code, out = run("sweep", path, "--out", out_dir, "--fmus", good_fmus, "--workers", 1)
    assert code == 2, out
    assert f"{out_dir / name}" in one_error_line(out) and "use another --out" in out


def test_a_broken_fmu_binary_leaves_the_working_directory_as_it_was(good_fmus, tmp_path,
                                                                     monkeypatch):
    """fmpy changes into an FMU's binary folder to load it and stays there when the load
    fails; the master changes back (that folder is removed when the run ends)."""
    import os

    d = _broken_copy(good_fmus, tmp_path, "wrong binary")
    monkeypatch.chdir(tmp_path)
    code, out = run("run", "fig2", "--quiet", "--fmus", d, "--out", tmp_path / "o")
    assert code == 3, out
    assert os.getcwd() == str(tmp_path)


@pytest.mark.parametrize("where, message", [
    ("file/sub", "cannot write there: Not a directory (a file is in the way)"),
    ("/proc/self", "--out /proc/self: cannot write there"),
])
def test_sweep_into_an_unwritable_folder_exits_2_before_any_case(tmp_path, monkeypatch,
                                                                  where, message):
    from cosim.campaigns import sweep as sweep_mod

    path = tmp_path / "camp.toml"
    path.write_text(CAMPAIGN)
    (tmp_path / "file").write_text("x")
    monkeypatch.chdir(tmp_path)
    ran = []
    monkeypatch.setattr(sweep_mod, "sweep", lambda *a, **k: ran.append(1))
    code, out = run("sweep", path, "--out", where)
    assert code == 2 and not ran
    assert message in one_error_line(out)
