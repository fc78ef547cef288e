"""The rendezvous system: which FMUs a scenario needs and how they are wired.

This is the application layer between a scenario and the generic master: it names
the FMU instances (guidance, receiver, tanker, one wind field per aircraft, the
tanker's flight plan), turns the SI case into their parameters, connects them by
variable name, and runs the master with the note's rendezvous rule as its stop
condition.  The wiring is the same as in :mod:`cosim.reference`.
"""

from __future__ import annotations

import dataclasses
import math
import operator
from pathlib import Path

from .master import Component, Connection, Master, MasterError, MasterResult
from .case import (AIRCRAFT_RECORDED, GUIDANCE_RECORDED, RELATIVE_RECEIVER, RELATIVE_TANKER,
                   Case, RendezvousMonitor, Result, aircraft_recorded, end_state, jsbsim_kwargs)

DEFAULT_FMU_DIR = Path("fmus")
FMU_NAMES = ("RendezvousGuidance", "PointMassAircraft", "WindField", "FlightPlan")
#: The FMUs a 6-DOF (plant = "jsbsim") run needs.
FMU_NAMES_6DOF = ("RendezvousGuidance", "JSBSimAircraft", "WindField", "FlightPlan")


#: The FMU of a datalink or a navigation error (added when the case has one).
LINK_FMU = "Datalink"


def fmu_names(case: Case) -> tuple:
    """The FMUs a run of ``case`` needs (its plant's, and Datalink for a link)."""
    names = FMU_NAMES_6DOF if case.plant == "jsbsim" else FMU_NAMES
    if case.datalink is not None or case.navigation is not None:
        names += (LINK_FMU,)
    return names


STATE_OUTPUTS = ("north", "east", "v_north", "v_east", "heading", "airspeed")
AIRCRAFT_WATCHED = STATE_OUTPUTS + ("turn_rate",)


def aircraft_parameters(kw: dict) -> dict:
    """PointMassAircraft.fmu parameters from PointMassAircraft keyword arguments."""
    names = {"north": "initial_north", "east": "initial_east",
             "heading": "initial_heading", "airspeed": "initial_airspeed"}
    return {names.get(k, k): v for k, v in kw.items() if k not in ("wind_north", "wind_east")}


def jsbsim_parameters(case: Case, who: str) -> dict:
    """JSBSimAircraft.fmu parameters (and initial wind inputs) of ``who``
    ("receiver": the f16, "tanker": the 737; see :func:`cosim.case.jsbsim_kwargs`)."""
    from plant_models.jsbsim_aircraft import MODEL_CODES

    kw = jsbsim_kwargs(case, who)
    codes = {name: code for code, name in MODEL_CODES.items()}
    names = {"north": "initial_north", "east": "initial_east", "heading": "initial_heading",
             "airspeed": "initial_airspeed", "altitude": "initial_altitude"}
    p = {names.get(k, k): v for k, v in kw.items() if k != "model"}
    p["aircraft"] = codes[kw["model"]]
    return p      # wind_north/wind_east: the inputs' values at initialization (the trim)


def wind_parameters(wind) -> dict:
    p = {"n_points": len(wind.east_breakpoints), "uniform_north": wind.uniform_north,
         "uniform_east": wind.uniform_east}
    for k, (x, vn, ve) in enumerate(zip(wind.east_breakpoints, wind.north_values,
                                        wind.east_values), start=1):
        p[f"east_bp_{k}"] = x
        p[f"wind_north_bp_{k}"] = vn
        p[f"wind_east_bp_{k}"] = ve
    return p


def flight_plan_parameters(plan) -> dict:
    p = {"n_segments": len(plan.segments)}
    for k, seg in enumerate(plan.segments, start=1):
        p[f"seg_{k}_start"] = seg.start
        p[f"seg_{k}_duration"] = seg.duration
        p[f"seg_{k}_turn_rate"] = seg.turn_rate
        p[f"seg_{k}_accel"] = seg.accel
    return p


def own_fmu_parameters(case: Case, who: str) -> dict:
    """Parameters of ``who``'s own aircraft FMU (``case.<who>_fmu``, see
    :mod:`cosim.aircraft_fmu`): the start state and the limits through its port map,
    the wind inputs at the start position, the passed-through parameters."""
    kw = getattr(case, who)
    return getattr(case, f"{who}_fmu").start_parameters(
        kw, getattr(case, f"{who}_altitude"), case.wind.at(kw["north"], kw["east"]))


def fmu_file(fmu_dir: Path, name: str, fmi: int = 2) -> Path:
    """The file of FMU ``name``'s FMI ``fmi`` build in ``fmu_dir``
    (:func:`fmus.build.versioned_name`: ``X.fmu`` for FMI 2.0, ``XFmi3.fmu`` for 3.0)."""
    from fmus.build import versioned_name
    return Path(fmu_dir) / f"{versioned_name(name, fmi)}.fmu"


class MissingFmu(MasterError):
    """An FMU build the run needs is not in the FMU folder (an FMI 3.0 build the
    build did not write)."""


def check_fmus(fmu_dir: Path, names, fmi: int = 2) -> None:
    """:class:`MissingFmu` naming the first of the FMUs ``names`` whose FMI ``fmi``
    build is not in ``fmu_dir``, and what to do."""
    for name in names:
        path = fmu_file(fmu_dir, name, fmi)
        if not path.is_file():
            raise MissingFmu(f"FMI version {fmi}: {path}, the FMI {fmi}.0 build of {name}, is "
                             f"not there; build the FMUs with 'rendezvous build --fmus "
                             f"{fmu_dir}' (it writes both FMI versions) or fly FMI 2.0 "
                             f"(--fmi-version 2)" if fmi != 2 else
                             f"{path} is not there; build the FMUs with 'rendezvous build "
                             f"--fmus {fmu_dir}'")


def components(case: Case, fmu_dir: Path, fmi: int = 2) -> list[Component]:
    """The system's FMU instances, each the FMI ``fmi`` build of its FMU
    (:func:`fmu_file`); the aircraft FMU follows ``case.plant`` (PointMassAircraft,
    or JSBSimAircraft for "jsbsim"), but an aircraft with its own FMU
    (``case.receiver_fmu``, ``case.tanker_fmu``: :mod:`cosim.aircraft_fmu`) flies
    that one."""
    fmu = lambda name: fmu_file(fmu_dir, name, fmi)   # noqa: E731
    if case.plant == "jsbsim":
        aircraft_fmu, parameters = "JSBSimAircraft", jsbsim_parameters
    else:
        aircraft_fmu = "PointMassAircraft"
        parameters = lambda c, who: aircraft_parameters(getattr(c, who))   # noqa: E731
    aircraft = {}
    for who in ("receiver", "tanker"):
        own = getattr(case, f"{who}_fmu", None)
        aircraft[who] = (Component(who, own.file, own_fmu_parameters(case, who))
                         if own is not None else
                         Component(who, fmu(aircraft_fmu), parameters(case, who)))
    return [
        Component("guidance", fmu("RendezvousGuidance"), dataclasses.asdict(case.guidance)),
        *link_components(case, fmu),
        aircraft["receiver"],
        aircraft["tanker"],
        Component("wind_receiver", fmu("WindField"), wind_parameters(case.wind)),
        Component("wind_tanker", fmu("WindField"), wind_parameters(case.wind)),
        Component("flight_plan", fmu("FlightPlan"), flight_plan_parameters(case.flight_plan)),
    ]


#: The instance between each aircraft and the guidance, when the case has one: the
#: tanker's datalink, the receiver's navigation error (both Datalink.fmu).
LINK_INSTANCES = {"tanker": "datalink", "receiver": "navigation"}


def link_components(case: Case, fmu) -> list[Component]:
    """The Datalink.fmu instances of ``case`` (none without [datalink]/[navigation])."""
    out = []
    for who, inst in LINK_INSTANCES.items():
        params = getattr(case, inst)
        if params is not None:
            out.append(Component(inst, fmu(LINK_FMU), dataclasses.asdict(params)))
    return out


def _link_connections(case: Case, who: str) -> list[Connection]:
    """Aircraft ``who`` -> its link instance -> the guidance."""
    inst = LINK_INSTANCES[who]
    c = [Connection(f"{who}.{v}", f"{inst}.true_{v}") for v in STATE_OUTPUTS + ("turn_rate",)]
    c += [Connection(f"{inst}.{v}", f"guidance.{who}_{v}")
          for v in STATE_OUTPUTS + ("turn_rate", "time_of_validity", "valid")]
    return c


def port_map(case: Case | None) -> dict:
    """``who.port`` -> ``who.variable`` for the aircraft ports of ``case``'s own
    aircraft FMUs whose variable has another name (empty without own FMUs)."""
    out = {}
    for who in ("receiver", "tanker"):
        own = getattr(case, f"{who}_fmu", None) if case is not None else None
        if own is not None:
            out.update({f"{who}.{p}": f"{who}.{v}" for p, v in own.ports.items() if p != v})
    return out


def connections(case: Case | None = None) -> list[Connection]:
    """The system's connections, through the port maps of ``case``'s own aircraft
    FMUs if it has any."""
    ports = port_map(case)
    return [Connection(ports.get(c.source, c.source), ports.get(c.target, c.target))
            for c in _connections(case)]


def _connections(case: Case | None = None) -> list[Connection]:
    """The system's connections by the project's port names; with a ``case`` that has
    a datalink or a navigation error, that aircraft's state reaches the guidance through
    it."""
    linked = [who for who, inst in LINK_INSTANCES.items()
              if case is not None and getattr(case, inst) is not None]
    c = [Connection(f"{who}.{v}", f"guidance.{who}_{v}")
         for who in ("receiver", "tanker") if who not in linked for v in STATE_OUTPUTS]
    if "tanker" not in linked:
        c.append(Connection("tanker.turn_rate", "guidance.tanker_turn_rate"))
    for who in linked:
        c += _link_connections(case, who)
    for cmd in ("heading_rate_cmd", "acceleration_cmd"):
        c.append(Connection(f"guidance.{cmd}", f"receiver.{cmd}"))
        c.append(Connection(f"flight_plan.{cmd}", f"tanker.{cmd}"))
    for who in ("receiver", "tanker"):
        for axis in ("north", "east"):
            c.append(Connection(f"{who}.{axis}", f"wind_{who}.{axis}"))
            c.append(Connection(f"wind_{who}.wind_{axis}", f"{who}.wind_{axis}"))
    return c


RECORDED = (
    [f"{who}.{v}" for who in ("receiver", "tanker") for v in AIRCRAFT_RECORDED]
    + [f"guidance.{v}" for v in GUIDANCE_RECORDED]
)


def recorded(case: Case) -> list[str]:
    """What a run of ``case`` records: :data:`RECORDED`, with the 6-DOF plant's
    altitude, attitude, alpha, beta and throttle in the same order as the reference."""
    return ([f"{who}.{v}" for who in ("receiver", "tanker")
             for v in (AIRCRAFT_RECORDED if getattr(case, f"{who}_fmu", None) is not None
                       else aircraft_recorded(case))]
            + [f"guidance.{v}" for v in GUIDANCE_RECORDED])


#: ("receiver.north", ...) per aircraft: the watched names, made once (not per step)
_WATCHED_KEYS = {who: tuple((v, f"{who}.{v}") for v in AIRCRAFT_WATCHED)
                 for who in ("receiver", "tanker")}


#: The watched values RendezvousMonitor.relative_of takes, from the watched dict
_RELATIVE_ARGS = operator.itemgetter(*(f"receiver.{v}" for v in RELATIVE_RECEIVER),
                                     *(f"tanker.{v}" for v in RELATIVE_TANKER))


def _aircraft(watched: dict, who: str) -> dict:
    return {v: watched[key] for v, key in _WATCHED_KEYS[who]}


def build_master(case: Case, fmu_dir: Path = DEFAULT_FMU_DIR, order=None,
                 fmi: int = 2) -> Master:
    """The master of ``case``'s system on the FMI ``fmi`` builds of the FMUs in
    ``fmu_dir`` (:class:`MissingFmu` if one is not there)."""
    comps = components(case, fmu_dir, fmi=fmi)
    if fmi != 2:    # the project's FMUs the system flies (not an own aircraft FMU)
        used = {Path(c.fmu) for c in comps}
        check_fmus(fmu_dir, [n for n in fmu_names(case) if fmu_file(fmu_dir, n, fmi) in used],
                   fmi)
    return Master(comps, connections(case), step=case.step, order=order)


def run(case: Case, master: Master, record_every: int = 1, progress=None,
        extra_record=()) -> Result:
    """Run ``case`` on a started or fresh master; returns a :class:`cosim.case.Result`.

    ``progress(t, range_m)`` is called about once per simulated second."""
    monitor = RendezvousMonitor.for_case(case)
    ports = port_map(case)     # an own aircraft FMU's variables under the port names
    watch = [ports.get(f"{who}.{v}", f"{who}.{v}") for who in ("receiver", "tanker")
             for v in AIRCRAFT_WATCHED]
    state = {"min": math.inf, "last": None}
    names = {real: port for port, real in ports.items()}

    relative_of, update = monitor.relative_of, monitor.update

    def stop(t: float, watched: dict) -> bool:     # every step
        if names:
            watched = {names.get(k, k): v for k, v in watched.items()}
        rng, closure, _, _ = relative_of(*_RELATIVE_ARGS(watched))
        if rng < state["min"]:          # min(), without its call (a NaN range is skipped)
            state["min"] = rng
        state["last"] = (watched, rng)
        return update(t, rng, closure)

    def on_progress(t: float, watched: dict) -> None:
        if progress is not None and state["last"] is not None:
            progress(t, state["last"][1])

    record = [ports.get(r, r) for r in recorded(case)] + list(extra_record)
    res: MasterResult = master.run(case.stop_time, record=record,
                                   record_every=record_every, stop_condition=stop,
                                   watch=watch, progress=on_progress)
    cols = {names.get(k, k): v for k, v in res.columns.items()} if names else res.columns
    if state["last"] is not None:
        rec, tnk = _aircraft(state["last"][0], "receiver"), _aircraft(state["last"][0], "tanker")
    else:   # failed before the first step: final state from what was recorded
        rec = {v: cols[f"receiver.{v}"][-1] for v in STATE_OUTPUTS if cols.get(f"receiver.{v}")}
        tnk = {v: cols[f"tanker.{v}"][-1] for v in STATE_OUTPUTS if cols.get(f"tanker.{v}")}
        rec["turn_rate"] = tnk["turn_rate"] = 0.0
    if len(rec) > 1 and len(tnk) > 1:
        r0, _, _, _ = monitor.relative(
            {v: cols[f"receiver.{v}"][0] for v in STATE_OUTPUTS} | {"turn_rate": 0.0},
            {v: cols[f"tanker.{v}"][0] for v in STATE_OUTPUTS} | {"turn_rate": 0.0})
        final = end_state(rec, tnk, monitor, min(state["min"], r0))
    else:
        final = {}
    return Result(cols, monitor.declared_at is not None, monitor.declared_at, res.sim_time,
                  res.steps, res.wall_time, final, res.error)


def simulate_fmus(case: Case, fmu_dir: Path = DEFAULT_FMU_DIR, order=None, record_every: int = 1,
             progress=None, fmi: int = 2) -> Result:
    """Build the system for ``case`` from the FMI ``fmi`` FMUs in ``fmu_dir`` and run
    it once."""
    with build_master(case, fmu_dir, order=order, fmi=fmi) as master:
        return run(case, master, record_every=record_every, progress=progress)


def ensure_fmus(fmu_dir: Path = DEFAULT_FMU_DIR, names=FMU_NAMES, announce=None,
                fmi: int = 2) -> list[Path]:
    """Build the FMUs ``names`` into ``fmu_dir`` if the FMI ``fmi`` build of any is
    missing or was built from other sources than the installed ones; returns the
    paths of the FMUs built.  ``announce(text)``, if given, is told where and why
    before a build starts."""
    from fmus import build

    fmu_dir = Path(fmu_dir)
    stamp = fmu_dir / build.FINGERPRINT_FILE
    fingerprint = build.source_fingerprint()
    missing = [n for n in names if not fmu_file(fmu_dir, n, fmi).is_file()]
    stale = not stamp.is_file() or stamp.read_text().strip() != fingerprint
    if not missing and not stale:
        return []
    if announce is not None:
        why = (f"missing: {', '.join(build.versioned_name(n, fmi) for n in missing)}"
               if missing and len(missing) < len(names)
               else "none there yet" if missing else "built from other sources")
        announce(f"building the FMUs into {fmu_dir.resolve()}/ ({why}; --fmus DIR "
                 f"builds them elsewhere)")
    built = build.build_fmus(fmu_dir, None if stale else missing)   # both FMI versions
    build.write_fingerprint(fmu_dir)
    return built


#: Gauss-Seidel order: sources before the models that read them.
GAUSS_SEIDEL_ORDER = ("flight_plan", "wind_tanker", "tanker", "wind_receiver", "guidance",
                      "receiver")
