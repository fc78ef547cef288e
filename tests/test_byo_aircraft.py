"""Bring your own aircraft FMU ([receiver.fmu], [tanker.fmu]; cosim.aircraft_fmu):
a third-party-style FMU (tests/third_party_aircraft_fmu.py, built by the project's
build with the project's binary) and the project's own FMUs through the same port
map mechanism, and a clear one-line error (exit 2) for every bad port map."""

from __future__ import annotations

import copy
import json
import zipfile
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

import cosim
from cosim import cli, system
from cosim.aircraft_fmu import INPUT_PORTS, OUTPUT_PORTS, PARAMETER_PORTS, PORTS
from cli_support import one_error_line, refused

HERE = Path(__file__).resolve().parent
FIG2 = (Path(cosim.__file__).parent / "scenarios" / "fig2.toml").read_text()

#: the project's aircraft ports -> ThirdPartyUav.fmu's variables
UAV_PORTS = {
    "heading_rate_cmd": "psi_dot_cmd", "acceleration_cmd": "a_cmd",
    "wind_north": "wind_n", "wind_east": "wind_e",
    "north": "pos_n", "east": "pos_e", "v_north": "vel_n", "v_east": "vel_e",
    "heading": "psi", "airspeed": "tas", "turn_rate": "psi_dot",
    "initial_north": "x0", "initial_east": "y0", "initial_heading": "psi0",
    "initial_airspeed": "tas0", "turn_rate_max": "max_yaw_rate", "accel_max": "max_accel",
    "airspeed_min": "v_min", "airspeed_max": "v_max",
}


@pytest.fixture(scope="module")
def uav(tmp_path_factory) -> Path:
    """ThirdPartyUav.fmu, built with the project's build and binary."""
    from fmus.build import FmuSpec, build_fmus

    out = tmp_path_factory.mktemp("uav")
    spec = FmuSpec("ThirdPartyUav", str(HERE / "third_party_aircraft_fmu.py"))
    (path,) = build_fmus(out, [spec])
    with zipfile.ZipFile(path) as z:      # the project's binary, not pythonfmu's
        assert "resources/rendezvous_runtime.cfg" in z.namelist()
    return path


@pytest.fixture(scope="module")
def fmu_dir(fmus, tmp_path_factory):
    from fmu_support import prebuilt_fmu_dir

    return prebuilt_fmu_dir(fmus, tmp_path_factory.mktemp("byo") / "fmus")


def fig2(**own) -> dict:
    """The Fig. 2 scenario as a dict, with ``who={fmu table}`` for each own FMU."""
    data = copy.deepcopy(cosim.load("fig2").source)
    for who, table in own.items():
        data[who]["fmu"] = table
    return data


def uav_table(uav, **parameters):
    return {"file": str(uav), "ports": dict(UAV_PORTS), "parameters": parameters}


@pytest.fixture(scope="module")
def own_point_mass(fmu_dir):
    """Fig. 2 with both aircraft PointMassAircraft.fmu through the mechanism."""
    table = {"file": str(fmu_dir / "PointMassAircraft.fmu")}
    return cosim.run(fig2(receiver=table, tanker=table), fmu_dir=fmu_dir)


def test_the_port_table_is_the_point_mass_fmus_interface(fmus):
    md = fmus["PointMassAircraft"].md
    declared = {v.name: (v.causality, v.unit) for v in md.modelVariables}
    for port, (unit, _) in INPUT_PORTS.items():
        assert declared[port] == ("input", unit)
    for port, (unit, _) in OUTPUT_PORTS.items():
        assert declared[port] == ("output", unit)
    for port, (unit, _) in PARAMETER_PORTS.items():
        if port != "initial_altitude":
            assert declared[port] == ("parameter", unit)
    jsb = {v.name: (v.causality, v.unit) for v in fmus["JSBSimAircraft"].md.modelVariables}
    assert jsb["initial_altitude"] == ("parameter", PARAMETER_PORTS["initial_altitude"][0])


def test_a_third_party_fmu_flies_both_aircraft_as_the_point_mass_fmu_does(
        uav, fmu_dir, own_point_mass):
    """Same physics under other names: bit-identical to PointMassAircraft.fmu through
    the same mechanism; the columns carry the project's port names."""
    run = cosim.run(fig2(receiver=uav_table(uav, command_lag=0.0), tanker=uav_table(uav)),
                    fmu_dir=fmu_dir)
    assert run.error is None and run.rendezvous
    assert own_point_mass.rendezvous
    assert run.series.dtype == own_point_mass.series.dtype
    assert run.series.tobytes() == own_point_mass.series.tobytes()
    assert "receiver.north" in run.series.dtype.names
    assert run.series["receiver.north"][0] == pytest.approx(15000.0 * 0.3048)
    comps = {c.name: c for c in system.components(run.case, fmu_dir)}
    assert Path(comps["receiver"].fmu) == uav
    assert comps["receiver"].parameters["x0"] == pytest.approx(15000.0 * 0.3048)
    assert comps["receiver"].parameters["max_yaw_rate"] == pytest.approx(np.radians(2.0))
    conns = {(c.source, c.target) for c in system.connections(run.case)}
    assert ("guidance.heading_rate_cmd", "receiver.psi_dot_cmd") in conns
    assert ("tanker.psi_dot", "guidance.tanker_turn_rate") in conns


def test_the_own_point_mass_flies_exactly_as_the_shipped_plant(own_point_mass, fig2_api_run):
    """The same FMU through the own-FMU mechanism flies the same flight, bit for bit:
    both start in the wind at their start position (the master passes the wind on in
    Initialization Mode; an own FMU's start parameters carry it as well)."""
    shipped = fig2_api_run          # cosim.run("fig2") through the FMUs (conftest)
    case = shipped.case
    wn, _ = case.wind.at(case.receiver["north"], case.receiver["east"])
    airspeed = case.receiver["airspeed"]
    own0, ship0 = own_point_mass.series[0], shipped.series[0]
    assert ship0["receiver.v_north"] == pytest.approx(
        airspeed * np.cos(case.receiver["heading"]) + wn, abs=1e-9)
    assert own_point_mass.series.tobytes() == shipped.series.tobytes()
    assert own_point_mass.summary["time_s"] == shipped.summary["time_s"]


def test_own_parameters_pass_through_by_name(uav, fmu_dir):
    data = fig2(receiver=uav_table(uav, command_lag=0.0))
    data["simulation"] = {"stop_time_s": 20.0}
    lag0 = cosim.run(data, fmu_dir=fmu_dir)
    data["receiver"]["fmu"]["parameters"] = {"command_lag": 4.0, "wingspan": 12.0}
    lagged = cosim.run(data, fmu_dir=fmu_dir)
    comps = {c.name: c for c in system.components(lagged.case, fmu_dir)}
    assert comps["receiver"].parameters["command_lag"] == 4.0
    assert comps["receiver"].parameters["wingspan"] == 12.0
    # a 4 s lag on the commands: the receiver turns later
    k = 200
    assert lagged.series["receiver.heading"][k] != lag0.series["receiver.heading"][k]
    assert lagged.series["tanker.north"].tobytes() == lag0.series["tanker.north"].tobytes()


def test_the_jsbsim_fmu_through_the_mechanism_is_the_6dof_plant(fmu_dir):
    """JSBSimAircraft.fmu as an own FMU for both aircraft (its ports have the port
    names; the model and the frame passed through) equals plant = "jsbsim"."""
    frame = 25000.0 * 0.3048
    data = fig2(receiver={"file": str(fmu_dir / "JSBSimAircraft.fmu"),
                          "parameters": {"aircraft": 1, "frame_altitude": frame}},
                tanker={"file": str(fmu_dir / "JSBSimAircraft.fmu"),
                        "parameters": {"aircraft": 2, "frame_altitude": frame}})
    data["simulation"] = {"stop_time_s": 20.0}
    own = cosim.run(data, fmu_dir=fmu_dir)
    plain = dict(data, receiver=fig2()["receiver"], tanker=fig2()["tanker"])
    six = cosim.run(plain, plant="jsbsim", fmu_dir=fmu_dir)
    assert own.error is None and six.error is None
    assert len(own.series) == len(six.series) == 1601
    for name in own.series.dtype.names:
        assert own.series[name].tobytes() == six.series[name].tobytes(), name
    assert own.series["receiver.heading"][-1] != own.series["receiver.heading"][0]


def _scenario_file(tmp_path, uav, table: str, extra_receiver: str = "") -> Path:
    """fig2.toml with a copy of the UAV FMU beside it and ``table`` as [receiver.fmu]."""
    (tmp_path / "uav.fmu").write_bytes(uav.read_bytes())
    text = FIG2.replace("altitude_ft = 24000.0", "altitude_ft = 24000.0\n" + extra_receiver, 1)
    path = tmp_path / "own.toml"
    path.write_text(text + "\n[receiver.fmu]\n" + table)
    return path


def _ports_toml(**changes) -> str:
    ports = dict(UAV_PORTS)
    for k, v in changes.items():
        if v is None:
            ports.pop(k)
        else:
            ports[k] = v
    return "".join(f'{k} = "{v}"\n' for k, v in ports.items())


def invoke(*args):
    res = CliRunner().invoke(cli.main, [str(a) for a in args], catch_exceptions=True)
    if res.exception is not None and not isinstance(res.exception, SystemExit):
        raise res.exception
    return res.exit_code, res.output


def test_the_command_line_flies_an_own_fmu_given_relative_to_the_scenario(
        uav, fmu_dir, tmp_path):
    path = _scenario_file(tmp_path, uav, 'file = "uav.fmu"\n[receiver.fmu.ports]\n'
                          + _ports_toml() + "[receiver.fmu.parameters]\ncommand_lag = 0.0\n")
    code, out = invoke("run", path, "--out", tmp_path / "out", "--fmus", fmu_dir, "--quiet")
    assert code == 0, out
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["rendezvous"] is True
    header = (tmp_path / "out" / "results.csv").read_text().splitlines()[0].split(",")
    assert header[:3] == ["time_s", "receiver_north_ft", "receiver_east_ft"]


BAD_MAPS = [
    # (what, [receiver.fmu] body, extra [receiver] keys, words the message must hold)
    ("missing variable, closest suggested",
     'file = "uav.fmu"\n[receiver.fmu.ports]\n' + _ports_toml(north="pos_nn"), "",
     ["'receiver.fmu.ports.north' = 'pos_nn'", "has no variable 'pos_nn'", "'pos_n'",
      "Real output in m"]),
    ("unmapped port whose name the FMU lacks",
     'file = "uav.fmu"\n[receiver.fmu.ports]\n' + _ports_toml(heading=None), "",
     ["port 'heading'", "has no variable 'heading'", "map it"]),
    ("wrong causality",
     'file = "uav.fmu"\n[receiver.fmu.ports]\n' + _ports_toml(north="x0"), "",
     ["'receiver.fmu.ports.north' = 'x0'", "causality parameter", "output"]),
    ("input mapped to an output",
     'file = "uav.fmu"\n[receiver.fmu.ports]\n' + _ports_toml(wind_east="vel_e"), "",
     ["'receiver.fmu.ports.wind_east' = 'vel_e'", "causality output", "input in m/s"]),
    ("unit mismatch",
     'file = "uav.fmu"\n[receiver.fmu.ports]\n' + _ports_toml(heading="tas"), "",
     ["'receiver.fmu.ports.heading' = 'tas'", "unit 'm/s'", "in rad"]),
    ("unknown port",
     'file = "uav.fmu"\n[receiver.fmu.ports]\n' + _ports_toml() + 'nroth = "pos_n"\n', "",
     ["unknown port 'nroth'", "'north'"]),
    ("one variable for two ports",
     'file = "uav.fmu"\n[receiver.fmu.ports]\n' + _ports_toml(v_east="vel_n"), "",
     ["variable 'vel_n'", "serves both port 'v_north' and port 'v_east'"]),
    ("limit port with the wrong unit",
     'file = "uav.fmu"\n[receiver.fmu.ports]\n' + _ports_toml(turn_rate_max="max_accel"), "",
     ["'receiver.fmu.ports.turn_rate_max' = 'max_accel'", "unit 'm/s2'", "in rad/s"]),
    ("unknown parameter, closest suggested",
     'file = "uav.fmu"\n[receiver.fmu.ports]\n' + _ports_toml()
     + "[receiver.fmu.parameters]\nwingspn = 3.0\n", "",
     ["'receiver.fmu.parameters.wingspn'", "no variable 'wingspn'", "'wingspan'"]),
    ("parameter that is an input",
     'file = "uav.fmu"\n[receiver.fmu.ports]\n' + _ports_toml()
     + "[receiver.fmu.parameters]\nwind_n = 3.0\n", "",
     ["'receiver.fmu.parameters.wind_n'", "port 'wind_north'"]),
    ("parameter of the wrong type",
     'file = "uav.fmu"\n[receiver.fmu.ports]\n' + _ports_toml()
     + '[receiver.fmu.parameters]\nwingspan = "wide"\n', "",
     ["'receiver.fmu.parameters.wingspan' = 'wide'", "Real in m"]),
    ("a scenario key the FMU has no port for",
     'file = "uav.fmu"\n[receiver.fmu.ports]\n' + _ports_toml(), "turn_rate_lag_s = 2.0\n",
     ["'receiver.turn_rate_lag_s' is given", "no port 'turn_rate_tau'"]),
    ("unknown key in the table",
     'file = "uav.fmu"\nport = {}\n', "", ["unknown key 'receiver.fmu.port'", "'ports'"]),
    ("no file", "ports = {}\n", "", ["'receiver.fmu.file' must be the path of an FMU"]),
    ("missing file", 'file = "nothere.fmu"\n', "", ["'receiver.fmu.file'", "no such FMU file"]),
    ("not an FMU", 'file = "own.toml"\n', "", ["'receiver.fmu.file'", "not a zip archive"]),
]


@pytest.mark.parametrize("what, table, extra, words", BAD_MAPS, ids=[b[0] for b in BAD_MAPS])
def test_a_bad_port_map_exits_2_with_one_line(uav, fmu_dir, tmp_path, what, table, extra,
                                             words):
    path = _scenario_file(tmp_path, uav, table, extra)
    code, out = invoke("run", path, "--out", tmp_path / "out", "--fmus", fmu_dir, "--quiet")
    refused(code, out, words)
    assert not (tmp_path / "out" / "results.csv").exists()


def test_an_fmi3_fmu_is_refused(tmp_path, uav):
    for name, edit, words in (
            ("fmi3.fmu", (b'fmiVersion="2.0"', b'fmiVersion="3.0"'), "not an FMI 2.0 FMU"),):
        with zipfile.ZipFile(uav) as zin, zipfile.ZipFile(tmp_path / name, "w") as zout:
            for info in zin.infolist():
                data = zin.read(info)
                if info.filename == "modelDescription.xml":
                    data = data.replace(*edit)
                zout.writestr(info, data)
        with pytest.raises(cosim.ScenarioError, match=words):
            cosim.load(fig2(receiver={"file": str(tmp_path / name)}))


def test_the_reference_engine_cannot_fly_an_own_fmu(uav, fmu_dir, tmp_path):
    path = _scenario_file(tmp_path, uav, 'file = "uav.fmu"\n[receiver.fmu.ports]\n'
                          + _ports_toml())
    code, out = invoke("run", path, "--engine", "reference", "--out", tmp_path / "o",
                       "--quiet")
    assert code == 2, out
    assert "engine 'reference'" in one_error_line(out, alone=True) and "'receiver.fmu'" in out


def test_every_port_is_documented():
    doc = (HERE.parent / "docs" / "scenarios.md").read_text()
    section = doc.split("\n## Bring your own aircraft FMU\n", 1)[1].split("\n## ", 1)[0]
    for port in PORTS:
        assert f"`{port}`" in section, port


def test_export_fmu_takes_an_own_fmu_through_its_port_map(uav, fmu_dir, tmp_path):
    """fmpy's Container FMU of a system with the third-party receiver: its outputs keep
    the port names and map to the FMU's variables; fmpy validates and runs it."""
    from fmpy import read_model_description, simulate_fmu

    from cosim.interop import container

    data = fig2(receiver=uav_table(uav))
    data["simulation"] = {"stop_time_s": 1.0}
    case = cosim.load(data).case
    out = container.container_fmu(case, fmu_dir, tmp_path / "own.fmu")
    md = read_model_description(str(out), validate=True)
    names = {v.name for v in md.modelVariables}
    assert {"receiver.north", "receiver.heading", "receiver.x0"} <= names
    res = simulate_fmu(str(out), stop_time=1.0, output_interval=case.step,
                       output=["receiver.north"])
    assert res["receiver.north"][0] == case.receiver["north"]
    assert res["receiver.north"][-1] != res["receiver.north"][0]


# --- campaigns over a base scenario with an own FMU -----------------------------------
def _own_campaign(tmp_path, uav) -> Path:
    """A 2-case campaign (20 s each) whose base scenario, in another folder, flies the
    receiver on a copy of the UAV FMU beside it, given relative to that scenario."""
    (tmp_path / "base").mkdir()
    base = _scenario_file(tmp_path / "base", uav, 'file = "uav.fmu"\n[receiver.fmu.ports]\n'
                          + _ports_toml() + "[receiver.fmu.parameters]\ncommand_lag = 0.0\n")
    camp = tmp_path / "camp" / "own_camp.toml"
    camp.parent.mkdir()
    camp.write_text(f'name = "own"\nbase = "../base/{base.name}"\n[set]\n'
                    f'"simulation.stop_time_s" = 20.0\n'
                    f'[vary]\n"receiver.heading_deg" = {{ grid = [0.0, 90.0] }}\n')
    return camp


def test_a_campaign_ships_the_own_fmu_to_its_workers(uav, fmu_dir, tmp_path):
    """The FMU, found beside the base scenario, travels in the bundle: a worker without
    the original file flies the case on its copy, as a fresh run of the case does."""
    from cosim.campaigns import campaign, runner

    camp = campaign.load(_own_campaign(tmp_path, uav))
    spec = camp.case(1)
    own = tmp_path / "base" / "uav.fmu"
    assert spec.scenario["receiver"]["fmu"]["file"] == str(own.resolve())
    assert runner.own_fmu_files(spec.scenario) == [str(own.resolve())]
    fresh = cosim.run(spec.scenario, fmu_dir=fmu_dir)
    bundle = runner.fmu_bundle(fmu_dir, runner.own_fmu_files(spec.scenario))
    assert bundle[runner.OWN_FMU_PREFIX + str(own.resolve())] == uav.read_bytes()
    own.unlink()                       # as on another host
    worker = runner.CaseRunner(bundle)
    try:
        rows = [worker.run(spec.index, spec.scenario) for _ in range(2)]
        assert worker.masters_built == 1
        comps = {c.name: c for c in worker.master.components}
        assert Path(comps["receiver"].fmu).parent.parent == worker.dir / "own"
    finally:
        worker.close()
    from cosim.report import SUMMARY_FIELDS
    for row in rows:
        assert row["error"] is None, row["error"]
        for k in SUMMARY_FIELDS:
            if k not in ("wall_time_s", "real_time_factor"):
                assert row[k] == fresh.summary[k], k


def test_a_sweep_over_an_own_fmu_gives_what_run_gives_for_each_case(uav, fmu_dir, tmp_path):
    """`rendezvous sweep` on the local pool, then `rendezvous run` of each case's
    written-out scenario: the same summary."""
    from cosim import report
    from cosim.campaigns import campaign, store

    camp = _own_campaign(tmp_path, uav)
    out_dir = tmp_path / "out"
    code, out = invoke("sweep", camp, "--out", out_dir, "--fmus", fmu_dir, "--workers", 1,
                       "--worst", 2, "--quiet")
    assert code in (0, 1), out
    rows = store.CasesFile(out_dir / "cases.csv", store.columns(campaign.load(camp))).read()
    assert sorted(rows) == [0, 1]
    assert all(r["error"] is None for r in rows.values()), rows
    assert rows[0]["final_distance_ft"] != rows[1]["final_distance_ft"]
    summary = json.loads((out_dir / "summary.json").read_text())
    assert sorted(w["case"] for w in summary["worst"]) == [0, 1]
    for entry in summary["worst"]:
        row = rows[entry["case"]]
        run_out = tmp_path / f"run_{entry['case']}"
        code, out = invoke("run", entry["file"], "--quiet", "--fmus", fmu_dir,
                           "--out", run_out)
        assert code == (0 if row["rendezvous"] else 1), out
        s = json.loads((run_out / "summary.json").read_text())
        for k in report.SUMMARY_FIELDS:
            if k not in ("wall_time_s", "real_time_factor"):
                assert s[k] == row[k], k


# --- bench and run --compare with an own FMU (through the API) ------------------------
def _short_own_scenario(tmp_path, uav, tanker_too: bool = False) -> Path:
    """own.toml (the UAV as receiver, optionally as tanker too), stopped at 5 s."""
    table = 'file = "uav.fmu"\n[receiver.fmu.ports]\n' + _ports_toml()
    path = _scenario_file(tmp_path, uav, table)
    text = path.read_text().replace("stop_time_s = 2000.0", "stop_time_s = 5.0")
    if tanker_too:
        text += '\n[tanker.fmu]\nfile = "uav.fmu"\n[tanker.fmu.ports]\n' + _ports_toml()
    path.write_text(text)
    assert "stop_time_s = 5.0" in text
    return path


def test_bench_times_an_own_fmu_through_the_fmus_and_says_what_it_leaves_out(
        uav, fmu_dir, tmp_path):
    path = _short_own_scenario(tmp_path, uav)
    code, out = invoke("bench", path, "--fmus", fmu_dir, "--repeat", "1")
    assert code == 0, out
    assert "400 steps of 0.0125 s, 5.0 s simulated" in out
    fmu_line = next(ln for ln in out.splitlines() if "FMUs + fmpy master (6 instances):" in ln)
    assert "us/step" in fmu_line and "real time" in fmu_line and "target" not in fmu_line
    note = next(ln for ln in out.splitlines() if "in-process (no FMI):" in ln)
    assert "not measured: 'receiver.fmu' is an own FMU" in note
    assert "FMI cost:" not in out and "results identical:" not in out
    assert "6-DOF (the project plant):" in out and "6-DOF through the FMUs:" not in out
    assert f"rendezvous run {path} (whole):" in out
    assert out.count("load average") == 3      # before, after the engines, after


def test_bench_measures_an_own_fmu_case_on_the_fmu_path_only(uav, fmu_dir):
    from cosim import benchmark

    data = fig2(receiver=uav_table(uav, command_lag=0.0), tanker=uav_table(uav))
    data["simulation"]["stop_time_s"] = 1.0
    case = cosim.load(data).case
    ref, fmi, same = benchmark.measure_engines(case, fmu_dir, repeats=2)
    assert ref is None and same is None
    assert fmi.steps == 80 and len(fmi.cpu) == len(fmi.wall) == 2
    plain = cosim.load("fig2").case
    assert benchmark.in_process_note(plain) is None
    ref, fmi2, same = benchmark.measure_engines(
        cosim.load(dict(cosim.load("fig2").source, simulation={"stop_time_s": 1.0})).case,
        fmu_dir, repeats=1)
    assert same is True and ref.steps == fmi2.steps == 80


def test_run_compare_flies_the_other_plant_with_the_own_fmu_in_both_runs(
        uav, fmu_dir, tmp_path):
    path = _short_own_scenario(tmp_path, uav)
    out_dir = tmp_path / "out"
    code, out = invoke("run", path, "--compare", "--quiet", "--fmus", fmu_dir,
                       "--out", out_dir)
    assert code == 1, out          # 5 s: no rendezvous
    line = next(ln for ln in out.splitlines() if "compared with:" in ln)
    assert "6-DOF" in line and "(receiver.fmu: the same own FMU in both runs)" in line
    assert (out_dir / "pointmass_vs_6dof.png").read_bytes()[:4] == b"\x89PNG"
    # the 6-DOF run is what the API gives for the same case with the other plant
    sc = cosim.load(path)
    six = cosim.run(path, plant="jsbsim", fmu_dir=fmu_dir)
    assert six.error is None and "tanker.altitude" in six.series.dtype.names
    assert "receiver.altitude" not in six.series.dtype.names     # the UAV's columns
    assert f"final distance {six.result.final['distance'] / 0.3048:.3g} ft" in line
    assert sc.case.receiver_fmu is not None


def test_run_compare_with_both_aircraft_own_fmus_exits_2(uav, fmu_dir, tmp_path):
    path = _short_own_scenario(tmp_path, uav, tanker_too=True)
    code, out = invoke("run", path, "--compare", "--quiet", "--fmus", fmu_dir,
                       "--out", tmp_path / "out")
    assert code == 2, out
    assert "both runs would be the same; leave --compare out" in one_error_line(out, alone=True)
    assert not (tmp_path / "out" / "summary.json").exists()
