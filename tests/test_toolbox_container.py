"""The Fig. 2 system as one FMU made with fmu-manipulation-toolbox's fmucontainer, run
with fmpy, against ``rendezvous run`` on the same (Jacobi) coupling.

The container initializes instance by instance and does not read the declared
dependencies: the guidance and both aircraft (each in a loop of links with its wind
field) are initialized without the values their inputs get from those loops.  The
project's master, told to pass on no value into those three in Initialization Mode,
gives the container's flight to the last digit; with its own initialization (every
value passed on in the order of the dependencies) it flies the true first step."""

from __future__ import annotations

import dataclasses

import pytest

fmpy = pytest.importorskip("fmpy")
pytest.importorskip("fmu_manipulation_toolbox")

from cosim import initialization, scenario, system  # noqa: E402
from cosim.interop import fmucontainer  # noqa: E402

STOP = 60.0
#: The instances the container finds in a loop of links and initializes without the
#: values of that loop (its build says so for each)
UNFED = ("guidance", "receiver", "tanker")


@pytest.fixture(scope="module")
def case():
    return dataclasses.replace(scenario.load("fig2").case, stop_time=STOP)


@pytest.fixture(scope="module")
def fmu_dir(fmus, tmp_path_factory):
    from fmu_support import prebuilt_fmu_dir

    return prebuilt_fmu_dir(fmus, tmp_path_factory.mktemp("toolbox") / "fmus")


@pytest.fixture(scope="module")
def container_run(case, fmu_dir, tmp_path_factory):
    """The container built by docs/interop.md's Python block, as written, in a folder
    whose ``fmus/`` holds the built FMUs (the build does not depend on the stop time)."""
    import os

    import doc_blocks

    folder = tmp_path_factory.mktemp("toolbox_container")
    (folder / "fmus").symlink_to(fmu_dir, target_is_directory=True)
    block = doc_blocks.blocks("docs/interop.md", "python")[1]
    assert "fmucontainer.build(" in block
    here = os.getcwd()
    os.chdir(folder)
    try:
        exec(compile(block, "docs/interop.md (python)", "exec"), {})   # noqa: S102
    finally:
        os.chdir(here)
    path = folder / "fig2_toolbox" / "fig2_system.fmu"
    return fmpy.simulate_fmu(str(path), stop_time=STOP, step_size=case.step,
                             output_interval=case.step, fmi_type="CoSimulation")


def _master_run(case, fmu_dir, unfed=()):
    master = system.build_master(case, fmu_dir)
    if unfed:
        deps = {c.name: initialization.dependencies_of(master.description(c.name))
                for c in master.components}
        connections = [c for c in master.connections if c.target.split(".")[0] not in unfed]
        master.initialization_plan = lambda: initialization.plan(connections, deps)
    with master:
        return system.run(case, master)


def _worst(container, columns, first_row):
    worst, where = 0.0, None
    n = len(columns["time"])
    assert len(container) == n
    for ref in system.RECORDED:
        got = container[fmucontainer.output_name(ref)]
        for k in range(first_row, n):
            want = columns[ref][k]
            err = abs(got[k] - want) / max(abs(want), 1e-9)
            if err > worst:
                worst, where = err, (ref, k)
    return worst, where


def test_the_container_flies_the_masters_flight_with_the_containers_initialization(
        case, fmu_dir, container_run):
    emulated = _master_run(case, fmu_dir, UNFED).columns
    worst, where = _worst(container_run, emulated, first_row=1)
    print(f"\ncontainer against the master with the container's initialization, {STOP:g} s: "
          f"largest relative difference {worst:.3g} at {where}")
    assert worst <= 1e-9, where
    # at t = 0 the container's guidance reports what it computed from the aircraft's
    # outputs before they were initialized (airspeeds 0): zero commands, mode 0, the
    # initial gain; the commands are the same zeros the first step uses either way
    row0 = {ref: container_run[fmucontainer.output_name(ref)][0] for ref in system.RECORDED}
    assert row0["guidance.heading_rate_cmd"] == 0.0 == emulated["guidance.heading_rate_cmd"][0]
    assert row0["guidance.acceleration_cmd"] == 0.0 == emulated["guidance.acceleration_cmd"][0]
    assert (row0["guidance.mode"], row0["guidance.gain"]) == (0.0, case.guidance.gain_min)
    assert row0["receiver.v_north"] == pytest.approx(0.0, abs=1e-9)    # calm air at t = 0


def test_rendezvous_run_flies_the_true_first_step_the_container_does_not(
        case, fmu_dir, container_run):
    run = _master_run(case, fmu_dir).columns
    wn, _ = case.wind.at(case.receiver["north"], case.receiver["east"])
    assert run["receiver.v_north"][0] == pytest.approx(wn, abs=1e-9)
    assert run["guidance.heading_rate_cmd"][0] != 0.0
    east = container_run[fmucontainer.output_name("receiver.east")]
    gap = max(abs(a - b) for a, b in zip(east, run["receiver.east"]))
    print(f"\ncontainer against rendezvous run, {STOP:g} s: receiver east up to {gap:.4f} m")
    assert gap > 1e-3
