"""Adversarial command-line input (issue 13, items 2 and 3): every bad scenario,
argument, output folder or FMU gives exit 2 (fix the input) or 3 (the FMUs or the
machine) with one ``error:`` line that says what to fix, and no traceback."""

import os
import re
import sys

import pytest
from click.testing import CliRunner

from cosim import cli, scenario as scenario_mod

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


def one_error_line(output: str) -> str:
    lines = [ln for ln in output.splitlines() if ln.startswith("error: ")]
    assert len(lines) == 1, output
    assert "Traceback" not in output, output
    return lines[0]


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
