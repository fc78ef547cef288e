"""RendezvousGuidanceFmi3.fmu: the FMI 3.0 build of the guidance FMU, against its
FMI 2.0 build RendezvousGuidance.fmu.

Both FMUs are fed the same recorded aircraft states (the reference simulation of the
Fig. 2 start with the receiver initially flying north, so that the run goes through
all three guidance modes) in one process, and must give the same outputs.
"""

from __future__ import annotations

import dataclasses
import math
import zipfile
import xml.etree.ElementTree as ET

import pytest
from click.testing import CliRunner

from cosim import reference, scenario
from cosim.cli import main as cli_main
from guidance_fmu import GuidanceOutput

STATE_FIELDS = ("north", "east", "v_north", "v_east", "heading", "airspeed")
REAL_OUTPUTS = [f.name for f in dataclasses.fields(GuidanceOutput) if f.name != "mode"]
H = 1.0 / 80.0
NAME = "RendezvousGuidanceFmi3"


@pytest.fixture(scope="module")
def fmu3(fmus):
    return fmus[NAME].path


@pytest.fixture(scope="module")
def recorded():
    """Input dicts, one per 1/80 s over 260 s, from the reference simulation."""
    case = scenario.load("fig2").case
    case = dataclasses.replace(case, receiver=dict(case.receiver, heading=0.0),
                               stop_time=260.0 + 2 * H)
    cols = reference.simulate_in_process(case).columns
    rows = []
    for k in range(len(cols["time"]) - 1):
        row = {f"{who}_{f}": cols[f"{who}.{f}"][k] for who in ("receiver", "tanker")
               for f in STATE_FIELDS}
        dpsi = (cols["tanker.heading"][k + 1] - cols["tanker.heading"][k] + math.pi) \
            % (2 * math.pi) - math.pi
        row["tanker_turn_rate"] = dpsi / H
        rows.append(row)
    return rows


class _Fmu3:
    """An fmpy FMU3Slave with name-based access and a captured log."""

    def __init__(self, path, name="g3"):
        from fmpy import extract, read_model_description
        from fmpy.fmi3 import FMU3Slave

        unzipped = path.parent / f"{path.stem}_unzipped"
        if not unzipped.is_dir():
            extract(str(path), unzipdir=str(unzipped))
        self.md = read_model_description(str(path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.messages = []
        self.slave = FMU3Slave(guid=self.md.guid, unzipDirectory=str(unzipped),
                               modelIdentifier=self.md.coSimulation.modelIdentifier,
                               instanceName=name)
        self.slave.instantiate(loggingOn=True, logMessage=self._log)

    def _log(self, env, status, category, message):
        self.messages.append((status, message.decode("utf-8", "replace")))

    def init(self, **params):
        self.slave.enterInitializationMode(startTime=0.0)
        if params:
            self.set(**params)
        self.slave.exitInitializationMode()

    def set(self, **values):
        self.slave.setFloat64([self.vr[k] for k in values], [float(v) for v in values.values()])

    def get(self, names):
        return list(self.slave.getFloat64([self.vr[n] for n in names]))

    def mode(self):
        return self.slave.getInt32([self.vr["mode"]])[0]

    def step(self, t, h=H):
        self.slave.doStep(currentCommunicationPoint=t, communicationStepSize=h)

    def close(self):
        self.slave.terminate()
        self.slave.freeInstance()


def test_fmi3_guidance_fmu_is_clean_under_fmpy_validation(fmu3):
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(fmu3)) == []


def test_fmi3_model_description_declares_units_natively_and_matches_fmi2(fmu3, fmus):
    from fmpy import read_model_description

    with zipfile.ZipFile(fmu3) as zf:
        root = ET.fromstring(zf.read("modelDescription.xml"))
        files = set(zf.namelist())
    assert root.get("fmiVersion") == "3.0"
    cs = root.find("CoSimulation")
    assert cs.get("modelIdentifier") == NAME
    assert cs.get("canHandleVariableCommunicationStepSize") == "true"
    defined = {u.get("name") for u in root.iterfind("UnitDefinitions/Unit")}
    variables = {v.get("name"): v for v in root.find("ModelVariables")}
    for name, var in variables.items():
        if var.tag == "Float64":
            assert var.get("unit") in defined, name
    assert variables["mode"].tag == "Int32"
    assert variables["time"].get("causality") == "independent"
    assert root.find("UnitDefinitions/Unit[@name='m/s2']/BaseUnit").attrib == {"m": "1", "s": "-2"}
    # the same script and core as the FMI 2.0 build, bundled once
    assert {"resources/rendezvous_guidance_fmu.py", "resources/guidance_fmu/law.py",
            "resources/guidance_fmu/interface.py", "resources/rendezvous_fmu_base.py"} <= files
    assert not any(f.startswith("resources/guidance_fmu/rendezvous_guidance_fmu") for f in files)
    # every variable of the guidance, the datalink inputs and tracking parameters included
    md3 = {v.name for v in read_model_description(str(fmu3)).modelVariables
           if v.causality != "independent"}
    assert md3 == {v.name for v in fmus["RendezvousGuidance"].md.modelVariables}
    assert {"receiver_valid", "tanker_time_of_validity", "coast_limit"} <= md3


def test_fmi3_outputs_equal_the_fmi2_fmu_over_a_scenario(fmu3, fmus, open_instances, recorded):
    """20,800 steps of 1/80 s, both FMUs in one process, every output compared."""
    g2 = open_instances(fmus["RendezvousGuidance"], "g2")
    g2.initialize({"kappa": 1.5})
    g3 = _Fmu3(fmu3)
    try:
        g3.init(kappa=1.5)
        assert g3.get(REAL_OUTPUTS) == g2.get(REAL_OUTPUTS)     # zeros, gain = gain_min
        modes = set()
        for k, row in enumerate(recorded):
            g2.set(**row)
            g3.set(**row)
            g2.step(k * H, H)
            g3.step(k * H, H)
            out2, out3 = g2.get(REAL_OUTPUTS), g3.get(REAL_OUTPUTS)
            assert out3 == out2, f"step {k}"
            mode2 = g2.slave.getInteger([g2.fmu.vr["mode"]])[0]
            assert g3.mode() == mode2, f"step {k}"
            modes.add(mode2)
        assert modes == {0, 1, 2}
        assert g3.get(["time"]) == [(len(recorded) - 1) * H + H]     # t + h of the last step
        assert not [m for s, m in g3.messages if s >= 2]
    finally:
        g3.close()


def test_fmi3_rejects_a_non_finite_input_with_discard_and_keeps_its_state(fmu3, recorded):
    from fmpy.fmi1 import FMICallException

    g3 = _Fmu3(fmu3)
    try:
        g3.init()
        good = recorded[4000]
        g3.set(**good)
        g3.step(0.0)
        before = g3.get(REAL_OUTPUTS)
        g3.set(receiver_north=float("nan"))
        with pytest.raises(FMICallException, match="discard"):
            g3.step(H)
        assert g3.get(REAL_OUTPUTS) == before
        assert any("input receiver_north = nan is not finite" in m for _, m in g3.messages)
        # a retry with a good input goes on from the same state as a law that saw it twice
        g3.set(**good)
        g3.step(H)
        from guidance_fmu import AircraftState, RendezvousGuidance
        law = RendezvousGuidance()
        rec = AircraftState(*(good[f"receiver_{f}"] for f in STATE_FIELDS))
        tnk = AircraftState(*(good[f"tanker_{f}"] for f in STATE_FIELDS), good["tanker_turn_rate"])
        law.update(rec, tnk, H)
        out = law.update(rec, tnk, H)
        assert g3.get(REAL_OUTPUTS) == [getattr(out, n) for n in REAL_OUTPUTS]
    finally:
        g3.close()


def test_fmi3_reports_a_bad_parameter_and_rejects_every_step(fmu3):
    from fmpy.fmi1 import FMICallException

    g3 = _Fmu3(fmu3)
    try:
        g3.init(gain_min=60.0)
        errors = [m for s, m in g3.messages if s == 3]
        assert any("guidance parameter gain_min = 60.0 must be below gain_max = 50.0" in m
                   for m in errors), errors
        for _ in range(2):
            with pytest.raises(FMICallException, match="discard"):
                g3.step(0.0)
        assert g3.get(REAL_OUTPUTS) == [0.0] * len(REAL_OUTPUTS)
    finally:
        g3.close()


def test_rendezvous_build_builds_the_fmi3_fmu(tmp_path):
    from fmpy.validation import validate_fmu

    result = CliRunner().invoke(cli_main, ["build", "--out", str(tmp_path), NAME])
    assert result.exit_code == 0, result.output
    assert validate_fmu(str(tmp_path / f"{NAME}.fmu")) == []
    assert [p.name for p in tmp_path.iterdir()] == [f"{NAME}.fmu"]


# ------------------------------------------------------------------ the project's binary
def _extract(fmu3):
    from fmpy import extract

    unzipped = fmu3.parent / f"{fmu3.stem}_unzipped"
    if not unzipped.is_dir():
        extract(str(fmu3), unzipdir=str(unzipped))
    return unzipped


def _call_error(fn, *args):
    """FMICallException's status of fn(*args) (None if it succeeds)."""
    from fmpy.fmi1 import FMICallException

    try:
        fn(*args)
    except FMICallException as exc:
        return exc.status
    return None


def _run(g3, rows, k0):
    """Step g3 over ``rows`` from step k0; every step's outputs and mode."""
    out = []
    for k, row in enumerate(rows, start=k0):
        g3.set(**row)
        g3.step(k * H)
        out.append((g3.get(REAL_OUTPUTS), g3.mode()))
    return out


def test_fmi3_binary_is_the_projects_own_and_exports_every_fmi3_function(fmu3):
    import inspect
    import subprocess

    from fmpy.fmi3 import FMU3Slave

    with zipfile.ZipFile(fmu3) as zf:
        files = set(zf.namelist())
        md = ET.fromstring(zf.read("modelDescription.xml"))
        cfg = zf.read("resources/rendezvous_runtime.cfg").decode()
    assert [f for f in files if f.startswith("binaries/")] == [f"binaries/x86_64-linux/{NAME}.so"]
    assert {"resources/rendezvous_fmi_bridge.py",
            "sources/fmi3_python.c", "sources/python_runtime.c",
            "sources/python_runtime.h"} <= files
    assert not any(f.endswith((".cpp", ".hpp", "CMakeLists.txt")) for f in files)
    cs = md.find("CoSimulation")
    assert cs.get("canGetAndSetFMUState") == "true" and cs.get("canSerializeFMUState") == "true"
    assert f"guid={md.get('instantiationToken')}\n" in cfg
    assert "module=rendezvous_guidance_fmu\n" in cfg
    unzipped = fmu3.parent / f"{fmu3.stem}_unzipped"
    _extract(fmu3)
    so = unzipped / "binaries" / "x86_64-linux" / f"{NAME}.so"
    nm = subprocess.run(["nm", "-D", "--defined-only", str(so)], capture_output=True, text=True,
                        check=True).stdout
    exported = {line.split()[-1] for line in nm.splitlines() if line.split()[-1].startswith("fmi")}
    wanted = {n for n, _ in inspect.getmembers(FMU3Slave) if n.startswith("fmi3")}
    assert len(wanted) == 75 and exported == wanted
    ldd = subprocess.run(["ldd", str(so)], capture_output=True, text=True).stdout
    assert "python" not in ldd.lower(), ldd


def test_fmi3_state_restore_is_bit_identical_in_the_same_and_a_second_instance(fmu3, recorded):
    """Save at 100 s, go on 30 s, restore, go on again: the same outputs bit for bit;
    the serialized state restored into a second instance: the same again."""
    k_save, n = 8000, 2400
    g3 = _Fmu3(fmu3)
    g3b = _Fmu3(fmu3, "g3b")
    try:
        g3.init(kappa=1.5)
        _run(g3, recorded[:k_save], 0)
        state = g3.slave.getFMUState()
        data = g3.slave.serializeFMUState(state)
        first = _run(g3, recorded[k_save:k_save + n], k_save)
        assert {m for _, m in first} >= {1, 2}       # the law state matters over this span
        g3.slave.setFMUState(state)
        again = _run(g3, recorded[k_save:k_save + n], k_save)
        assert again == first
        # into a second instance, fresh from instantiation (default parameters)
        restored = g3b.slave.deserializeFMUState(data)
        g3b.slave.setFMUState(restored)
        assert g3b.get(["kappa", "time"]) == [1.5, (k_save - 1) * H + H]
        assert _run(g3b, recorded[k_save:k_save + n], k_save) == first
        # a state set over a terminated instance brings it back to step mode
        g3b.slave.terminate()
        g3b.slave.setFMUState(restored)
        assert _run(g3b, recorded[k_save:k_save + 10], k_save) == first[:10]
        g3.slave.freeFMUState(state)
        assert state.value is None                   # fmi3FreeFMUState sets *FMUState = NULL
        g3b.slave.freeFMUState(restored)
        assert not [m for s, m in g3.messages + g3b.messages if s >= 2]
    finally:
        g3.close()
        g3b.close()


def _seal(rest):
    """A serialized state with a correct digest line over ``rest`` (a forged state
    that passes the integrity check, so the validation behind it is tested)."""
    import hashlib

    return b"rendezvous-fmu-state " + hashlib.sha256(rest).hexdigest().encode() + b"\n" + rest


def _parts(data):
    """(life-cycle state, time, body) of a serialized state, past its digest line."""
    return data.split(b"\n", 1)[1].split(b"\n", 2)


def _corrupt(data, edit):
    import json

    head, time, body = _parts(data)
    state = json.loads(body)
    edit(state)
    return _seal(b"\n".join([head, time, json.dumps(state).encode()]))


def test_fmi3_garbage_and_foreign_states_are_errors_and_change_nothing(fmu3, recorded):
    from ctypes import byref, c_void_p

    g3 = _Fmu3(fmu3)
    other = _Fmu3(fmu3, "other")
    ref = _Fmu3(fmu3, "ref")      # the same inputs, never touched by a bad state
    try:
        for g in (g3, other, ref):
            g.init()
        _run(g3, recorded[:400], 0)
        _run(ref, recorded[:400], 0)
        good = g3.slave.serializeFMUState(g3.slave.getFMUState())

        def edit(key, value):
            return lambda s: s.__setitem__(key, value) if key != "gain" else \
                s["model_state"].__setitem__("gain", value)

        def values(name, value):
            return lambda s: s["values"].__setitem__(name, value)

        garbage = [
            b"", b"\x00" * 64, b"step mode\n1.0\n{not json", b"nonsense\n\n{}",
            _seal(b"step mode\n1.0\n{not json"),
            good.replace(b"step mode", b"flying", 1),            # altered: digest mismatch
            good[:-2] + bytes([good[-2] ^ 1]) + good[-1:],       # one bit flipped
            _seal(b"\n".join([b"flying", *_parts(good)[1:]])),
            _seal(b"\n".join([_parts(good)[0], b"nan", _parts(good)[2]])),
            _seal(b"\n".join([_parts(good)[0], b"-inf", _parts(good)[2]])),
            _corrupt(good, edit("format", "rendezvous-fmu3-state-1")),
            _corrupt(good, edit("model_name", "PointMassAircraft")),
            _corrupt(good, edit("time", float("nan"))),
            _corrupt(good, edit("gain", 1e9)),
            _corrupt(good, edit("gain", float("nan"))),
            _corrupt(good, lambda s: s["model_state"].__setitem__("engaged", 1)),
            _corrupt(good, lambda s: s["model_params"].__setitem__("gain_min", 60.0)),
            _corrupt(good, values("heading_rate_cmd", float("inf"))),
            _corrupt(good, values("mode", 7)),
            _corrupt(good, values("receiver_north", "north")),
            _corrupt(good, lambda s: s["values"].pop("kappa")),
            _corrupt(good, lambda s: s.pop("model_state")),
        ]
        from fmpy.fmi1 import FMICallException

        for i, data in enumerate(garbage):   # refused when read, or when set (validated)
            n = len(g3.messages)
            try:
                handle = g3.slave.deserializeFMUState(data)
            except FMICallException as exc:
                assert exc.status == 3, data[:60]
            else:
                assert _call_error(g3.slave.setFMUState, handle) == 3, i
                g3.slave.freeFMUState(handle)
            assert any(s == 3 for s, _ in g3.messages[n:]), data[:60]
        # handles: freed, foreign, garbage
        mine = g3.slave.getFMUState()
        foreign = other.slave.getFMUState()
        assert _call_error(g3.slave.setFMUState, foreign) == 3
        assert _call_error(g3.slave.freeFMUState, foreign) == 3
        assert _call_error(g3.slave.setFMUState, c_void_p(0x1234)) == 3
        assert _call_error(g3.slave.setFMUState, c_void_p(None)) == 3
        freed = c_void_p(mine.value)
        g3.slave.freeFMUState(mine)
        assert mine.value is None
        g3.slave.freeFMUState(mine)                  # NULL: a no-op
        assert _call_error(g3.slave.setFMUState, freed) == 3
        assert _call_error(g3.slave.fmi3FreeFMUState, g3.slave.component, byref(freed)) == 3
        assert _call_error(g3.slave.serializeFMUState, freed) == 3
        assert any("not a state of this instance" in m for _, m in g3.messages)
        # nothing changed: g3 goes on exactly as the untouched instance
        assert g3.get(REAL_OUTPUTS) == ref.get(REAL_OUTPUTS)
        assert _run(g3, recorded[400:800], 400) == _run(ref, recorded[400:800], 400)
        other.slave.freeFMUState(foreign)
    finally:
        g3.close()
        other.close()
        ref.close()


def test_fmi3_rejects_bad_step_times_and_calls_out_of_its_life_cycle(fmu3, recorded):
    g3 = _Fmu3(fmu3)
    try:
        assert _call_error(g3.step, 0.0) == 3                        # not initialized
        g3.init()
        g3.set(**recorded[100])
        g3.step(0.0)
        before = g3.get(REAL_OUTPUTS + ["time"])
        for t, h in ((float("nan"), H), (H, float("nan")), (float("inf"), H), (H, 0.0),
                     (H, -H), (H, float("inf")), (-5.0, H), (10.0, H)):
            n = len(g3.messages)
            assert _call_error(g3.step, t, h) == 2, (t, h)                  # fmi3Discard
            assert any(s == 3 and "doStep rejected" in m for s, m in g3.messages[n:]), (t, h)
            assert g3.get(REAL_OUTPUTS + ["time"]) == before
        assert _call_error(g3.slave.enterInitializationMode) == 3   # already in step mode
        g3.step(H)                                                   # still fine
        g3.slave.terminate()
        n = len(g3.messages)
        assert _call_error(g3.step, 2 * H) == 3                      # after terminate
        assert any("fmi3DoStep is not allowed in state 'terminated'" in m
                   for _, m in g3.messages[n:])
        assert _call_error(lambda: g3.set(receiver_north=1.0)) == 3
        assert _call_error(g3.slave.enterEventMode) == 3
        g3.slave.reset()                                             # and back
        g3.init()
        g3.set(**recorded[100])
        g3.step(0.0)
        assert g3.get(REAL_OUTPUTS + ["time"]) == before
    finally:
        g3.slave.freeInstance()


def test_fmi3_wrong_instantiation_token_and_other_interfaces_instantiate_to_null(fmu3):
    from ctypes import CDLL, c_void_p

    from fmpy import read_model_description
    from fmpy.fmi3 import FMU3Slave, fmi3LogMessageCallback

    md = read_model_description(str(fmu3))
    unzipped = fmu3.parent / f"{fmu3.stem}_unzipped"
    _extract(fmu3)
    messages = []
    slave = FMU3Slave(guid="{00000000-0000-0000-0000-000000000000}",
                      unzipDirectory=str(unzipped), modelIdentifier=NAME, instanceName="bad")
    with pytest.raises(Exception, match="[Ff]ailed to instantiate"):
        slave.instantiate(logMessage=lambda env, s, c, m: messages.append(m.decode()))
    assert any("instantiationToken {00000000" in m and md.guid in m for m in messages), messages
    cb = fmi3LogMessageCallback(lambda env, s, c, m: messages.append(m.decode()))
    res = (str(unzipped / "resources") + "/").encode()
    dll = CDLL(str(unzipped / "binaries" / "x86_64-linux" / f"{NAME}.so"))  # own prototypes
    for name in ("fmi3InstantiateModelExchange", "fmi3InstantiateScheduledExecution"):
        getattr(dll, name).restype = c_void_p
    assert dll.fmi3InstantiateModelExchange(b"me", md.guid.encode(), res, False, False,
                                            None, cb) is None
    assert dll.fmi3InstantiateScheduledExecution(b"se", md.guid.encode(), res, False,
                                                 False, None, cb, None, None, None) is None
    assert sum("co-simulation only" in m for m in messages) == 2
    # a freed or garbage instance is an error, never a crash
    assert dll.fmi3Terminate(c_void_p(0x1234)) == 3
    dll.fmi3FreeInstance(c_void_p(0x1234))


def test_fmi3_fmu_runs_in_a_native_host_without_python_as_under_fmpy(fmu3, recorded, host3,
                                                                     tmp_path):
    """A C program that dlopens the binary with RTLD_NOW | RTLD_LOCAL, run with an
    empty environment: the same outputs as fmpy for the same inputs."""
    import subprocess

    exe = host3
    g3 = _Fmu3(fmu3)     # extracts, and is the fmpy reference
    unzipped = fmu3.parent / f"{fmu3.stem}_unzipped"
    inputs = dict(recorded[3000])
    steps = 40
    try:
        g3.init()
        ref = []
        for k in range(steps):
            g3.set(**inputs)
            g3.step(k * H)
            ref.append([k * H + H, *g3.get(REAL_OUTPUTS), g3.mode()])
    finally:
        g3.close()
    args = [str(exe), str(unzipped / "binaries" / "x86_64-linux" / f"{NAME}.so"), g3.md.guid,
            str(unzipped / "resources") + "/", repr(H), str(steps),
            ",".join(str(g3.vr[n]) for n in REAL_OUTPUTS), str(g3.vr["mode"]),
            *(f"{g3.vr[n]}={v!r}" for n, v in inputs.items())]
    proc = subprocess.run(args, capture_output=True, text=True, env={}, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    rows = [[float(x) for x in line.split("\t")[1:]] for line in proc.stdout.splitlines()
            if line.startswith("row")]
    assert rows == ref
    assert all(math.isfinite(x) for row in rows for x in row)
    assert {row[-1] for row in rows} == {float(ref[-1][-1])}
    assert proc.stdout.rstrip().endswith("done")

    # no usable Python: instantiation fails cleanly with the message, the host exits normally
    proc = subprocess.run(args, capture_output=True, text=True, timeout=300,
                          env={"RENDEZVOUS_FMU_PYTHON_LIBRARY": "/nonexistent/libpython3.so"})
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert "failed\tfmi3InstantiateCoSimulation" in proc.stdout
    assert "no usable Python runtime" in proc.stdout and "/nonexistent/libpython3.so" in proc.stdout
    # a wrong token: the same, before any Python is looked for
    args[2] = "wrong-token"
    proc = subprocess.run(args, capture_output=True, text=True, env={}, timeout=300)
    assert proc.returncode == 2 and "instantiationToken wrong-token" in proc.stdout


def test_fmi3_zero_or_negative_airspeed_discards_the_step_and_changes_nothing(fmu3):
    """As the FMI 2.0 FMU: the airspeed inputs must be > 0 (their start value is the
    Fig. 2 tanker's 204.216 m/s); a bad one discards the step, naming the input."""
    g3 = _Fmu3(fmu3)
    try:
        g3.init()
        assert g3.get(["receiver_airspeed", "tanker_airspeed"]) == [204.216, 204.216]
        g3.set(receiver_v_east=220.0, tanker_v_north=204.0, receiver_east=-9000.0)
        g3.step(0.0)
        before = g3.get(REAL_OUTPUTS)
        for name, bad in (("receiver_airspeed", 0.0), ("tanker_airspeed", -5.0)):
            g3.set(**{name: bad})
            n = len(g3.messages)
            assert _call_error(g3.slave.doStep, H, H) == 2            # fmi3Discard
            assert any(name in m and "allowed range is > 0 m/s" in m
                       for _, m in g3.messages[n:]), g3.messages[n:]
            assert g3.get(REAL_OUTPUTS) == before
            g3.set(**{name: 204.216})
        g3.step(H)                                                   # goes on at its time
    finally:
        g3.close()


def _refused(g3, call, words):
    """``call()`` is fmi3Error with one error line holding every one of ``words``."""
    n = len(g3.messages)
    assert _call_error(call) == 3
    errors = [m for s, m in g3.messages[n:] if s == 3]
    assert len(errors) == 1 and all(w in errors[0] for w in words), g3.messages[n:]


def test_fmi3_setters_enforce_causality_and_variability_and_set_nothing(fmu3, recorded):
    g3 = _Fmu3(fmu3)
    try:
        vr = g3.vr
        # before initialization: parameters and inputs can be set; outputs and time never
        for name in ("heading_rate_cmd", "time"):
            _refused(g3, lambda: g3.set(**{name: 1.0}), ["fmi3SetFloat64: ", f"{name} is "])
        _refused(g3, lambda: g3.set(heading_rate_cmd=1.0), ["heading_rate_cmd is an output "
                 "and cannot be set; value 1.0 not set (nothing set)"])
        _refused(g3, lambda: g3.set(time=5.0), ["time is the independent variable and "
                                                "cannot be set"])
        _refused(g3, lambda: g3.slave.setInt32([vr["mode"]], [1]),
                 ["fmi3SetInt32: ", "mode is an output and cannot be set"])
        _refused(g3, lambda: g3.slave.setInt32([vr["kappa"]], [1]),
                 ["fmi3SetInt32: ", "variable kappa", "is of type real, not integer"])
        _refused(g3, lambda: g3.slave.setFloat64([vr["kappa"], 9999], [1.0, 2.0]),
                 ["unknown value reference 9999"])
        g3.init(kappa=1.5)
        g3.set(**recorded[100])                        # inputs: settable in step mode
        g3.step(0.0)
        before = g3.get(REAL_OUTPUTS + ["kappa", "k", "turn_rate_max", "time"])
        # after exitInitializationMode the fixed parameters are refused, with their value
        for name, value in (("kappa", float("nan")), ("k", 1e9), ("turn_rate_max", -5.0)):
            _refused(g3, lambda: g3.set(**{name: value}),
                     ["fmi3SetFloat64: ", f"parameter {name} is fixed and cannot be "
                      f"changed after initialization", f"value {value!r} not set",
                      "fmi3Reset"])
        # a refused call sets nothing, not even the input before the refused variable
        _refused(g3, lambda: g3.slave.setFloat64(
            [vr["receiver_north"], vr["kappa"]], [123.0, 2.0]), ["parameter kappa is fixed"])
        _refused(g3, lambda: g3.set(time=5.0), ["time is the independent variable"])
        assert g3.get(REAL_OUTPUTS + ["kappa", "k", "turn_rate_max", "time"]) == before
        assert g3.get(["receiver_north"]) == [recorded[100]["receiver_north"]]
        g3.set(**recorded[101])
        g3.step(H)                                     # the next step runs as before
        assert g3.get(["kappa", "time"]) == [1.5, 2 * H]
    finally:
        g3.close()
