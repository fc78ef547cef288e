"""The Python API (cosim.api, re-exported by cosim): the README's example runs as
written, the result is a structured array FMPy's tools take, the command line gives
the same results, and a sweep folder's cases read back as an array."""

from __future__ import annotations

import base64
import contextlib
import io
import json
import re
from pathlib import Path

import numpy as np
import pytest

import cosim
from cosim import api
from cosim.units import FT

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def fmu_dir(fmus, tmp_path_factory):
    """The session's FMUs, stamped with the sources' fingerprint so that a run does
    not build them again."""
    from fmu_support import prebuilt_fmu_dir

    return prebuilt_fmu_dir(fmus, tmp_path_factory.mktemp("api") / "fmus")


@pytest.fixture(scope="module")
def fig2(fig2_api_run):
    """``cosim.run("fig2")`` through the FMUs (run once per session, conftest)."""
    return fig2_api_run


def readme_example() -> str:
    text = (REPO / "README.md").read_text(encoding="utf-8")
    section = text.split("\n## Python API\n", 1)[1].split("\n## ", 1)[0]
    blocks = re.findall(r"```python\n(.*?)```", section, flags=re.S)
    assert blocks, "the README's Python API section has no python code block"
    return blocks[0]


def test_the_readme_python_example_runs_as_written(fmu_dir, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "fmus").symlink_to(fmu_dir, target_is_directory=True)
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(readme_example(), "README.md (Python API)", "exec"), {})
    lines = out.getvalue().splitlines()
    assert lines[0].startswith("True 229.1125 ")   # fig2: rendezvous at 229.1125 s
    assert lines[1] == "('time', 'receiver.north', 'receiver.east') rad"
    assert lines[2].startswith("True ")
    header = (tmp_path / "fig2_si.csv").read_text().splitlines()[0]
    assert header.startswith('"time","receiver.north","receiver.east"')


def test_the_series_is_a_structured_array_of_the_recorded_columns(fig2):
    s = fig2.series
    cols = fig2.result.columns
    assert s.dtype.names == tuple(cols)
    assert s.dtype.names[0] == "time"
    assert len(s) == len(cols["time"]) == fig2.result.steps + 1
    for name in cols:
        assert s[name].tolist() == cols[name], name
    assert s.dtype["receiver.north"] == np.float64
    assert s.dtype["guidance.mode"] == np.int32
    assert fig2.units["receiver.north"] == "m" and fig2.units["receiver.heading"] == "rad"
    assert fig2.units["guidance.heading_rate_cmd"] == "rad/s"
    assert fig2.units["time"] == "s"
    assert s["receiver.north"][0] == pytest.approx(15000.0 * FT)


def test_units_are_the_ones_the_fmus_declare(fig2, fmu_dir):
    from fmpy import read_model_description

    declared = {}
    for inst, fmu in (("receiver", "PointMassAircraft"), ("tanker", "PointMassAircraft"),
                      ("guidance", "RendezvousGuidance")):
        md = read_model_description(str(fmu_dir / f"{fmu}.fmu"))
        declared.update({f"{inst}.{v.name}": v.unit or "" for v in md.modelVariables})
    for name, unit in fig2.units.items():
        if name != "time":
            assert unit == declared[name], name


def test_fmpy_plot_result_and_write_csv_take_the_series(fig2, tmp_path):
    pytest.importorskip("plotly")   # the test extra installs it
    import plotly.io as pio
    from plotly.io.base_renderers import ExternalRenderer
    from fmpy.util import plot_result, write_csv

    figures = []

    class Capture(ExternalRenderer):      # a non-interactive plotly renderer
        def render(self, fig_dict):
            figures.append(fig_dict)

    pio.renderers["rendezvous_capture"] = Capture()
    previous = pio.renderers.default
    pio.renderers.default = "rendezvous_capture"
    try:
        names = ["receiver.north", "guidance.range", "guidance.mode"]
        plot_result(fig2.series, names=names)
    finally:
        pio.renderers.default = previous
    traces = figures[0]["data"]
    assert [t["name"] for t in traces] == names
    for t in traces:
        y = t["y"]
        values = np.frombuffer(base64.b64decode(y["bdata"]), dtype=y["dtype"]) \
            if isinstance(y, dict) else np.asarray(y)
        assert np.array_equal(values, fig2.series[t["name"]])

    write_csv(tmp_path / "r.csv", fig2.series)
    rows = (tmp_path / "r.csv").read_text().splitlines()
    assert rows[0].split(",")[:2] == ['"time"', '"receiver.north"']
    assert len(rows) == len(fig2.series) + 1
    assert float(rows[-1].split(",")[0]) == fig2.series["time"][-1]


def test_the_summary_is_the_command_lines_summary_json(fig2, fig2_cli_run, tmp_path):
    code, output, run_dir = fig2_cli_run      # `rendezvous run fig2`, run once (conftest)
    assert code == 0, output
    written = json.loads((run_dir / "summary.json").read_text())
    timing = {"wall_time_s", "real_time_factor"}
    assert {k: v for k, v in written.items() if k not in timing} == \
        {k: v for k, v in fig2.summary.items() if k not in timing}
    assert isinstance(fig2.summary, dict) and fig2.summary["rendezvous"] is True
    # and the series are the command line's results.csv, in SI
    fig2.save(tmp_path / "api")
    assert (tmp_path / "api" / "results.csv").read_bytes() == \
        (run_dir / "results.csv").read_bytes()


def test_both_engines_and_couplings_from_python(fig2, fmu_dir):
    ref = cosim.run("fig2", engine="reference")
    assert ref.engine == "reference" and ref.plant == "point-mass"
    assert ref.series.dtype == fig2.series.dtype
    assert np.array_equal(ref.series, fig2.series)    # the engines agree to the bit
    short = dict(cosim.load("fig2").source, simulation={"stop_time_s": 2.0})
    gs = cosim.run(short, coupling="gauss-seidel", fmu_dir=fmu_dir)
    jacobi = cosim.run(short, fmu_dir=fmu_dir)
    assert jacobi.series.tobytes() == fig2.series[:161].tobytes()
    assert gs.error is None and len(gs.series) == 161
    assert not np.array_equal(gs.series["guidance.heading_rate_cmd"],
                              jacobi.series["guidance.heading_rate_cmd"])


def test_the_6dof_plant_from_python(fmu_dir):
    sc = cosim.load("fig2")
    data = dict(sc.source, simulation={"stop_time_s": 3.0})
    run = cosim.run(data, plant="jsbsim", fmu_dir=fmu_dir)
    assert run.plant == "jsbsim" and run.error is None
    assert "receiver.altitude" in run.series.dtype.names
    assert run.units["receiver.altitude"] == "m"
    assert run.series["time"][-1] == pytest.approx(3.0)


def test_bad_input_raises_errors_that_name_it():
    with pytest.raises(cosim.ScenarioError, match="unknown key 'receiver.north_m'"):
        cosim.load({"receiver": {"north_m": 1.0}, "tanker": {}})
    with pytest.raises(cosim.ScenarioError, match="not found"):
        cosim.load("no_such_scenario")
    with pytest.raises(ValueError, match="engine = 'fmu'"):
        cosim.run("fig2", engine="fmu")
    with pytest.raises(ValueError, match="coupling = 'gs'"):
        cosim.run("fig2", coupling="gs")
    with pytest.raises(ValueError, match="plant = '6dof'"):
        cosim.run("fig2", plant="6dof")
    with pytest.raises(TypeError):
        cosim.load(42)


def test_campaign_cases_read_back_as_a_structured_array(tmp_path):
    """cases.csv as the sweep writes it (its own writer and header), read back."""
    from cosim.campaigns.campaign import load as load_campaign
    from cosim.campaigns.store import START_FIELDS, CasesFile, columns
    from cosim.report import result_summary

    camp_file = tmp_path / "c.toml"
    camp_file.write_text('name = "t"\nbase = "fig2_calm"\nseed = 1\nsamples = 2\n'
                         '[vary]\n"receiver.airspeed_fps" = { uniform = [700.0, 760.0] }\n')
    campaign = load_campaign(camp_file)
    store = CasesFile(tmp_path / "cases.csv", columns(campaign))
    fh = store.open()
    runs = {}
    for i in (1, 0):         # out of order, as a pool finishes them
        run = cosim.run("fig2_calm", engine="reference")
        runs[i] = run
        row = {"case": i, "receiver.airspeed_fps": 700.0 + i, START_FIELDS[0]: 1.5,
               START_FIELDS[1]: -2.0, "cpu_time_s": 0.25, "worker": "host:1"}
        row.update(result_summary("fig2_calm", "point-mass", run.result))
        if i == 0:
            row["error"] = "something, with a comma"
            row["time_s"] = None
        store.append(fh, row)
    fh.write("2,7")     # a torn last line
    fh.close()

    cases = cosim.read_cases(tmp_path)
    assert cases.dtype.names == tuple(columns(campaign))
    assert cases["case"].tolist() == [0, 1]
    assert cases.dtype["case"] == np.int64
    assert cases["receiver.airspeed_fps"].tolist() == [700.0, 701.0]
    assert cases.dtype["rendezvous"] == np.bool_
    assert cases["rendezvous"].tolist() == [runs[0].rendezvous, runs[1].rendezvous]
    assert np.isnan(cases["time_s"][0]) and cases["time_s"][1] == runs[1].summary["time_s"]
    assert cases["error"].tolist() == ["something, with a comma", ""]
    assert cases["worker"].tolist() == ["host:1", "host:1"]
    assert cosim.read_cases(tmp_path / "cases.csv").tobytes() == cases.tobytes()
    with pytest.raises(FileNotFoundError, match="no cases file"):
        cosim.read_cases(tmp_path / "nothing")


@pytest.mark.parametrize("value, error, words", [
    (0, ValueError, "record_every = 0 is out of range: must be an integer >= 1"),
    (-7, ValueError, "record_every = -7 is out of range"),
    (1.5, TypeError, "record_every = 1.5 must be a positive integer"),
    (True, TypeError, "record_every = True must be a positive integer"),
    ("2", TypeError, "record_every = '2' must be a positive integer"),
])
def test_record_every_must_be_a_positive_integer(value, error, words):
    for call in (lambda: cosim.run("fig2_calm", engine="reference", record_every=value),
                 lambda: api.simulate(cosim.load("fig2_calm").case, engine="reference",
                                      record_every=value)):
        with pytest.raises(error) as info:
            call()
        assert words in str(info.value)


def test_record_every_keeps_every_nth_point_and_the_last():
    import dataclasses

    case = dataclasses.replace(cosim.load("fig2_calm").case, stop_time=1.0)
    every = api.simulate(case, engine="reference", record_every=1).columns["time"]
    third = api.simulate(case, engine="reference", record_every=np.int64(3)).columns["time"]
    assert third == every[::3] + ([every[-1]] if (len(every) - 1) % 3 else [])


@pytest.mark.parametrize("data, words", [
    ({1: {"north_ft": 0.0}, "tanker": {}}, "scenario key 1 is not a string"),
    ({"receiver": {2.5: 0.0}, "tanker": {}}, "scenario key 2.5 in 'receiver' is not a string"),
    ({"tanker": {"maneuver": [{"start_s": 0.0}, {None: 1}]}, "receiver": {}},
     "scenario key None in 'tanker.maneuver[1]' is not a string"),
])
def test_scenario_dict_keys_must_be_strings(data, words):
    for call in (cosim.load, cosim.run):
        with pytest.raises(TypeError) as info:
            call(data)
        assert words in str(info.value)


@pytest.mark.parametrize("content, words", [
    ("root:x:0:0:root:/root:/bin/bash\ndaemon:x:1:1:daemon:/usr/sbin:/usr/sbin/nologin\n",
     "first line is 'root:x:0:0:root:/root:/bin/bash'"),
    ("case,a,b\n0,1,2\n", "first line is 'case,a,b'"),
    (b"case,\xff\xfe\n", "is UTF-8 text; byte 0xff at offset 5"),
])
def test_a_file_that_is_not_a_cases_file_is_refused(tmp_path, content, words):
    path = tmp_path / "cases.csv"
    if isinstance(content, bytes):
        path.write_bytes(content)
    else:
        path.write_text(content)
    for arg in (path, tmp_path):
        with pytest.raises(ValueError) as info:
            cosim.read_cases(arg)
        assert f"path = '{path}': not a cases file" in str(info.value)
        assert words in str(info.value)
    if Path("/etc/passwd").is_file():
        with pytest.raises(ValueError, match="path = '/etc/passwd': not a cases file"):
            cosim.read_cases("/etc/passwd")
