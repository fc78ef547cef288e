"""The generic fmpy master and the rendezvous system wired from FMUs."""

import dataclasses
import math
from pathlib import Path

import pytest

from cosim import reference, scenario, system
from cosim.master import Component, Connection, Master, MasterError
from cosim.case import DEFAULT_STEP
from cosim.units import FPS, FT


@pytest.fixture(scope="module")
def fmu_dir(fmus, tmp_path_factory):
    """The session's FMUs (conftest), stamped with the sources' fingerprint: not built again."""
    from fmu_support import prebuilt_fmu_dir

    return prebuilt_fmu_dir(fmus, tmp_path_factory.mktemp("master") / "fmus")


def _master(comps, conns):
    return Master(comps, conns, step=DEFAULT_STEP)


def _system(fmu_dir, conns):
    case = scenario.load("fig2").case
    return system.components(case, fmu_dir), conns


def test_unknown_names_are_errors_with_suggestions(fmu_dir):
    comps, conns = _system(fmu_dir, system.connections())
    with pytest.raises(MasterError, match=r"unknown instance 'recever'.*did you mean 'receiver'"):
        _master(comps, conns + [Connection("recever.north", "wind_receiver.north")])
    with pytest.raises(MasterError, match=r"no variable 'heading_rate'.*'heading_rate_cmd'"):
        _master(comps, [Connection("guidance.heading_rate", "receiver.heading_rate_cmd")])
    bad = [dataclasses.replace(comps[0], parameters={"kapa": 1.0})] + comps[1:]
    with pytest.raises(MasterError, match=r"kapa.*did you mean 'kappa'"):
        _master(bad, conns)


def test_causality_type_and_unit_mismatches_are_errors(fmu_dir):
    comps, _ = _system(fmu_dir, [])
    with pytest.raises(MasterError, match="causality input; it must be an output"):
        _master(comps, [Connection("guidance.receiver_north", "receiver.wind_north")])
    with pytest.raises(MasterError, match="must be an input"):
        _master(comps, [Connection("receiver.north", "guidance.range")])
    with pytest.raises(MasterError, match="unit rad/s does not match m/s2"):
        _master(comps, [Connection("guidance.heading_rate_cmd", "receiver.acceleration_cmd")])
    with pytest.raises(MasterError, match="type Integer does not match Real"):
        _master(comps, [Connection("guidance.mode", "receiver.wind_north")])
    with pytest.raises(MasterError, match="connected twice"):
        _master(comps, [Connection("receiver.north", "wind_receiver.north"),
                       Connection("tanker.north", "wind_receiver.north")])


def _compare(a, b):
    worst = 0.0
    assert a.keys() == b.keys()
    for k in a:
        assert len(a[k]) == len(b[k]), k
        for x, y in zip(a[k], b[k]):
            worst = max(worst, abs(x - y) / max(1.0, abs(x)))
    return worst


@pytest.fixture(scope="module")
def fig2_jacobi(fmu_dir):
    """Fig. 2 through the FMUs, Jacobi coupling, to the rendezvous: run once."""
    return system.simulate_fmus(scenario.load("fig2").case, fmu_dir)


def test_jacobi_master_matches_the_in_process_reference(fig2_jacobi):
    case = scenario.load("fig2").case
    ref = reference.simulate_in_process(case)
    cos = fig2_jacobi
    assert cos.rendezvous and ref.rendezvous
    assert cos.time == ref.time and cos.steps == ref.steps
    assert _compare(ref.columns, cos.columns) <= 1e-9


def test_time_is_step_count_times_step_and_no_temp_folder_is_left(fmu_dir):
    case = dataclasses.replace(scenario.load("fig2").case, stop_time=30.0)
    with system.build_master(case, fmu_dir) as m:
        res = system.run(case, m)
        extracted = Path(m._tmp)
        assert len(list(extracted.iterdir())) == 4     # one folder per FMU file
    assert not extracted.exists()
    t = res.columns["time"]
    assert len(t) == 2401 and all(t[n] == n * case.step for n in range(len(t)))


def test_gauss_seidel_reaches_rendezvous_and_differs_from_jacobi(fmu_dir, fig2_jacobi):
    case = scenario.load("fig2").case
    gs = system.simulate_fmus(case, fmu_dir, order=system.GAUSS_SEIDEL_ORDER)
    # Jacobi's first 60 s: the rows of the full run up to t = 60 s (a run stopped at
    # 60 s records the same rows, bit for bit)
    n60 = round(60.0 / case.step) + 1
    jac = dataclasses.replace(fig2_jacobi, columns={k: v[:n60] for k, v in
                                                    fig2_jacobi.columns.items()})
    assert jac.columns["time"][-1] == 60.0
    assert gs.rendezvous
    # both start from the same true initial state (Initialization Mode does not depend
    # on the coupling): the wind in the ground velocities, the guidance's commands
    first = {k: v[0] for k, v in jac.columns.items()}
    assert {k: v[0] for k, v in gs.columns.items()} == first
    wn, _ = case.wind.at(case.receiver["north"], case.receiver["east"])
    assert first["receiver.v_north"] == pytest.approx(wn, abs=1e-9)
    assert first["guidance.heading_rate_cmd"] != 0.0 and first["guidance.range"] > 10000.0
    # Gauss-Seidel removes the one-step delays: the same system, not the same numbers
    # (after 60 s and ~14 km flown the tracks are within 1.5 % of the distance flown)
    n = len(jac.columns["time"])
    assert gs.columns["receiver.north"][:n] != jac.columns["receiver.north"]
    gap = math.hypot(gs.columns["receiver.north"][n - 1] - jac.columns["receiver.north"][-1],
                     gs.columns["receiver.east"][n - 1] - jac.columns["receiver.east"][-1])
    assert 0.0 < gap < 200.0


@pytest.mark.parametrize("name", ["table2_square", "table2_diamond", "table2_circle"])
def test_table2_starts_in_wind_through_the_fmus(fmu_dir, name):
    res = system.simulate_fmus(scenario.load(name).case, fmu_dir, record_every=800)
    assert res.rendezvous and res.error is None
    f = res.final
    assert f["distance"] / FT < 19.0
    assert math.degrees(f["heading_error"]) < 0.01
    assert f["airspeed_error"] / FPS < 0.7


def test_fmu_failure_ends_the_run_with_the_log_and_partial_results(fmu_dir):
    case = scenario.load("fig2").case
    comps = system.components(case, fmu_dir)
    comps[0] = dataclasses.replace(comps[0], parameters=dict(comps[0].parameters,
                                                             turn_rate_max=-1.0))
    with Master(comps, system.connections(), step=case.step) as m:
        res = m.run(10.0, record=["receiver.north"])
    assert res.failure is not None and res.failure.instance == "guidance"
    assert "turn_rate_max = -1.0" in res.error and "DISCARD" in res.error
    assert res.columns["time"] == [0.0]     # what it had: the initial point


def test_reset_reuses_instances_and_reproduces_the_run(fmu_dir):
    case = dataclasses.replace(scenario.load("fig2").case, stop_time=20.0)
    with system.build_master(case, fmu_dir) as m:
        first = system.run(case, m)
        m.reset()
        second = system.run(case, m)
    assert first.columns == second.columns


def test_each_instance_gets_its_own_messages_also_while_stepping(fmu_dir):
    """A 6-DOF step that is not a whole number of JSBSim steps: the receiver rejects
    it in fmi2DoStep, and its own explanation (not another instance's log) is in the
    failure (one global logger used to send every message to the last instance)."""
    case = dataclasses.replace(scenario.load("fig2").case, plant="jsbsim", step=0.01,
                               stop_time=1.0)
    with system.build_master(case, fmu_dir) as m:
        res = system.run(case, m)
        logs = {name: list(inst.log) for name, inst in m._instances.items()}
    assert res.error.startswith("FMU instance 'receiver' failed in fmi2DoStep")
    assert "DISCARD" in res.error
    assert "not a whole number of JSBSim steps" in res.error and "0.00625" in res.error
    assert any("0.00625" in line for line in logs["receiver"])
    assert not any("0.00625" in line for name, log in logs.items() if name != "receiver"
                   for line in log)


def test_logger_proxies_are_per_instance_and_format_like_fmpy():
    """Two callback structs, each with its own copy of fmpy's printf proxy: a message
    is formatted (``%%`` -> ``%``) and reaches only the logger it was sent to."""
    from ctypes import byref
    from fmpy.fmi2 import fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
    from cosim import slave as slave_mod
    got = {"a": [], "b": []}
    keep = []
    proxies = []
    for name in ("a", "b"):
        cb = fmi2CallbackFunctions()
        fn = fmi2CallbackLoggerTYPE(
            lambda env, inst, status, cat, msg, _n=name: got[_n].append((inst, msg)))
        cb.logger = fn
        proxy = slave_mod.acquire_proxy()
        assert proxy is not None
        proxy(byref(cb))
        keep.append((cb, fn))
        proxies.append(proxy)
    try:
        assert proxies[0] is not proxies[1]
        keep[0][0].logger(None, b"a", 0, b"logStatusError", b"100%% of 2")
        keep[1][0].logger(None, b"b", 3, b"logStatusError", b"from b")
        keep[0][0].logger(None, b"a", 0, b"logStatusError", b"again a")
    finally:
        for p in proxies:
            slave_mod.release_proxy(p)
    assert got == {"a": [(b"a", b"100% of 2"), (b"a", b"again a")], "b": [(b"b", b"from b")]}


@pytest.mark.parametrize("version", [2, 3])
def test_the_log_callback_labels_each_message_and_never_raises(version):
    """Both versions' callbacks, with their own argument lists, give ``log`` the line
    ``[STATUS] text``; an FMI 2.0 message names another instance it comes from and, with
    no proxy to format it, is unescaped; an exception in ``log`` stays in the callback."""
    from cosim import slave as slave_mod
    cls = slave_mod.Slave2 if version == 2 else slave_mod.Slave3
    s = object.__new__(cls)       # no FMU: the callback alone
    lines = []
    s.name, s._log, s._formatted = "receiver", lines.append, False

    def log(status, message, instance=b"receiver"):
        if version == 2:
            s._on_log(None, instance, status, b"logStatusWarning", message)
        else:
            s._on_log(None, status, b"logStatusWarning", message)

    log(1, b"100%% of it")
    log(7, None)
    if version == 2:
        log(3, b"from elsewhere", instance=b"tanker")
        assert lines == ["[WARNING] 100% of it", "[7] ", "[ERROR] (tanker) from elsewhere"]
    else:
        assert lines == ["[WARNING] 100%% of it", "[7] "]

    def broken(line):
        raise KeyboardInterrupt
    s._log = broken
    log(0, b"dropped")            # does not raise
