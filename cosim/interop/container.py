"""The whole rendezvous system as one FMU: fmpy's Container FMU.

``container_fmu(case, fmu_dir, out)`` packs the six FMU instances and their
connections (:func:`cosim.system.components` and :func:`cosim.system.connections`)
into one FMI 2.0 co-simulation FMU with fmpy's Rust container
(``fmpy.container_fmu``).  The container steps the instances at its fixed internal
step (the scenario's, 80 Hz): every instance steps, then every connection is
transferred (Jacobi coupling, as in :class:`cosim.master.Master`); it keeps time as
a running sum, which the FlightPlan FMU tolerates.

Its variables:

* one **parameter** per scenario value, named ``instance.parameter`` (e.g.
  ``receiver.initial_north``), with the scenario's value as start value; the
  container sets them on the instances when it is instantiated;
* one **output** per recorded variable of the system (:data:`cosim.system.RECORDED`,
  e.g. ``guidance.range``, ``receiver.north``), with its unit.

Run it with ``fmpy simulate FILE.fmu --output-interval 0.0125 --stop-time 300``.
"""

from __future__ import annotations

import shutil
import tempfile
import uuid
from pathlib import Path

from fmus.fmi3_description import TYPES as FMI3_TYPES

from ..case import Case


def exposed_outputs():
    """Outputs the container exposes: the recorded variables of the system and the
    aircraft states the rendezvous rule watches."""
    from ..system import AIRCRAFT_WATCHED, RECORDED
    watched = [f"{who}.{v}" for who in ("receiver", "tanker") for v in AIRCRAFT_WATCHED]
    return list(dict.fromkeys(list(RECORDED) + watched))


def rendezvous(case: Case, columns) -> tuple[float | None, dict]:
    """Apply the note's rendezvous rule (:class:`cosim.case.RendezvousMonitor`,
    the one :func:`cosim.system.run` uses) to the container's output time series
    ``columns`` (a mapping name -> sequence, with "time").  Returns (time of
    declaration or None, end state at that time or at the last sample)."""
    from ..case import RendezvousMonitor, end_state
    from ..system import AIRCRAFT_WATCHED

    monitor = RendezvousMonitor.for_case(case)
    times = list(columns["time"])
    min_range = float("inf")
    rec = tnk = None
    for k, t in enumerate(times):
        rec = {v: float(columns[f"receiver.{v}"][k]) for v in AIRCRAFT_WATCHED}
        tnk = {v: float(columns[f"tanker.{v}"][k]) for v in AIRCRAFT_WATCHED}
        rng, closure, _, _ = monitor.relative(rec, tnk)
        min_range = min(min_range, rng)
        if k > 0 and monitor.update(float(t), rng, closure):
            break
    return monitor.declared_at, end_state(rec, tnk, monitor, min_range)


def _unit(variable):
    if getattr(variable, "unit", None):
        return variable.unit
    dt = getattr(variable, "declaredType", None)
    return getattr(dt, "unit", None) if dt is not None else None


def configuration(case: Case, fmu_dir: Path, outputs=None):
    """The fmpy container :class:`~fmpy.container_fmu.config.Configuration` of
    ``case``'s system."""
    import attrs
    from fmpy import read_model_description
    from fmpy.container_fmu.config import Component, Configuration, Connection
    from fmpy.model_description import (BaseUnit, CoSimulation, DefaultExperiment,
                                        ModelDescription, ModelVariable, Unit, Unknown)

    from .. import system

    comps = system.components(case, fmu_dir)
    described = {}
    components = {}
    variables = {}
    for c in comps:
        path = Path(c.fmu).resolve()
        if path not in described:
            described[path] = read_model_description(str(path))
        md = described[path]
        components[c.name] = Component(name=c.name, filename=path, modelDescription=md)
        variables[c.name] = {v.name: v for v in md.modelVariables}

    # fmpy 0.3.32 writes a connection's FMI 2.0 type name ("Real") into container.json,
    # which its Rust container rejects ("unknown variant `Real`"): hand it copies of
    # the variables carrying the FMI 3.0 name it expects.
    def typed(v):
        return attrs.evolve(v, type=FMI3_TYPES.get(v.type, v.type))

    connections = []
    for con in system.connections(case):
        (si, sv), (ti, tv) = con.source.split(".", 1), con.target.split(".", 1)
        connections.append(Connection(components[si], [typed(variables[si][sv])],
                                      components[ti], [typed(variables[ti][tv])]))

    units = {}
    for md in described.values():
        for u in md.unitDefinitions:
            units[u.name] = u
    model_vars = [ModelVariable(type="Real", variability="continuous", causality="independent",
                                name="time", description="simulation time")]
    mappings = {}
    for c in comps:
        for name, value in c.parameters.items():
            v = variables[c.name][name]
            start = repr(float(value)) if v.type == "Real" else str(int(value))
            # an input given a start value (the 6-DOF and own aircraft FMUs' initial
            # wind) is a fixed parameter of the container: a parameter cannot be continuous
            variability = v.variability if v.causality == "parameter" else "fixed"
            mv = ModelVariable(type=v.type, variability=variability, causality="parameter",
                               initial="exact", name=f"{c.name}.{name}", start=start,
                               description=f"{c.name}: {v.description}")
            mv.unit = _unit(v) if v.type == "Real" else None
            model_vars.append(mv)
            mappings[mv] = [(components[c.name], v)]
    ports = system.port_map(case)    # an own aircraft FMU's variables behind the port names
    for ref in (outputs if outputs is not None else exposed_outputs()):
        inst, name = ports.get(ref, ref).split(".", 1)
        v = variables[inst][name]
        mv = ModelVariable(type=v.type, variability=v.variability, causality="output",
                           initial="calculated", name=ref,
                           description=f"{inst}: {v.description}")
        mv.unit = _unit(v) if v.type == "Real" else None
        model_vars.append(mv)
        mappings[mv] = [(components[inst], v)]

    unit_defs = []
    for name in sorted(units):
        bu = units[name].baseUnit
        unit_defs.append(Unit(name=name, baseUnit=bu if bu is not None else BaseUnit()))
    outs = [mv for mv in model_vars if mv.causality == "output"]
    md = ModelDescription(
        fmiVersion="2.0", modelName="RendezvousSystem", instantiationToken=str(uuid.uuid4()),
        description=f"The rendezvous system of scenario {case.name!r}: guidance, receiver, "
                    f"tanker, two wind fields and the tanker's flight plan (fmpy container)",
        generationTool="rendezvous-fmi (cosim.interop.container)",
        variableNamingConvention="structured",
        unitDefinitions=unit_defs,
        defaultExperiment=DefaultExperiment(startTime="0.0", stopTime=repr(float(case.stop_time)),
                                            stepSize=repr(float(case.step))),
        coSimulation=CoSimulation(modelIdentifier="container_fmu",
                                  fixedInternalStepSize=case.step,
                                  canHandleVariableCommunicationStepSize=True),
        modelVariables=model_vars,
        outputs=[Unknown(variable=mv) for mv in outs],
        initialUnknowns=[Unknown(variable=mv) for mv in outs],
    )
    return Configuration(parallelDoStep=False, modelDescription=md,
                         components=[components[c.name] for c in comps],
                         connections=connections, variableMappings=mappings)


def container_fmu(case: Case, fmu_dir: Path, out: Path, outputs=None) -> Path:
    """Write the container FMU of ``case``'s system to ``out``; returns ``out``."""
    from fmpy.container_fmu.cli import create_container_fmu

    out = Path(out).resolve()
    out.parent.mkdir(parents=True, exist_ok=True)
    config = configuration(case, fmu_dir, outputs)
    tmp = Path(tempfile.mkdtemp(prefix="rendezvous-container-"))
    try:
        partial = tmp / out.name
        (tmp / "unzipped").mkdir()       # fmpy removes and re-creates it
        create_container_fmu(config, tmp / "unzipped", partial)
        shutil.move(str(partial), str(out))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return out
