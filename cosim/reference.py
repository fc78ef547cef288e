"""In-process reference simulation (no FMI).

Couples the plain receiver and tanker point-mass models, a wind profile, the tanker's
flight plan and the guidance law with the same Jacobi exchange the co-simulation
master uses: every component is stepped from t to t+h with the inputs read from the
other components' outputs at t, and its outputs afterwards represent t+h.  Initial
outputs are those the FMUs have after the master's Initialization Mode
(:mod:`cosim.initialization`): each aircraft at its start state in the wind at its
start position (the 6-DOF aircraft trimmed in it), the wind there, the flight plan's
commands at t = 0 and the guidance law's outputs for those states (its state
unchanged), as the FMUs compute them from the values passed on in the order of their
dependencies.

This is the reference the FMU co-simulation is checked against and the baseline for
what FMI costs.
"""

from __future__ import annotations

import math
import operator
import time

from guidance_fmu import AircraftState, RendezvousGuidance
from plant_models import PointMassAircraft

from .case import (GUIDANCE_RECORDED, Case, RendezvousMonitor, Result, aircraft_recorded,
                   end_state, jsbsim_kwargs)


def _state(out: dict) -> AircraftState:
    return AircraftState(out["north"], out["east"], out["v_north"], out["v_east"],
                         out["heading"], out["airspeed"], out["turn_rate"])


def _links(case: Case, law):
    """(LinkGuidance over ``law``, datalink model or None, navigation model or None),
    or None for a case with neither (the law is then fed the true states)."""
    if case.datalink is None and case.navigation is None:
        return None
    from guidance_fmu.link import LinkGuidance
    from plant_models.datalink import Datalink

    guidance = LinkGuidance(case.guidance)
    guidance.law = law
    return (guidance, *(None if p is None else Datalink(p)
                        for p in (case.datalink, case.navigation)))


_LINKED = ("north", "east", "v_north", "v_east", "heading", "airspeed", "turn_rate")


def _linked_update(links, rec_in: dict, tnk_in: dict, t: float, h: float):
    """One guidance update through the link models (as the FMUs are wired in
    :func:`cosim.system.connections`): the guidance reads each link's outputs at t,
    then every link steps from t with its aircraft's state at t."""
    out = _linked_outputs(links, rec_in, tnk_in, t, h)
    guidance, datalink, navigation = links
    for link, state in ((navigation, rec_in), (datalink, tnk_in)):
        if link is not None:
            link.step(t, h, [state[k] for k in _LINKED])
    return out


def _linked_outputs(links, rec_in: dict, tnk_in: dict, t: float, h: float = 0.0,
                    evaluate: bool = False):
    """The guidance's update at t through the links' outputs (``evaluate``: its outputs
    at t with its state left as it was, the FMU's in Initialization Mode)."""
    guidance, datalink, navigation = links
    args = []
    for link, out in ((navigation, rec_in), (datalink, tnk_in)):
        if link is None:
            args.append((_state(out), -1.0, True))
        else:
            m = link.outputs()
            args.append((AircraftState(*(m[k] for k in _LINKED)), m["time_of_validity"],
                         m["valid"] > 0.5))
    (rec, rec_tov, rec_ok), (tnk, tnk_tov, tnk_ok) = args
    if navigation is None:
        rec = AircraftState(*(rec_in[k] for k in _LINKED[:-1]), 0.0)
    if evaluate:
        return guidance.evaluate(rec, tnk, t, rec_tov, rec_ok, tnk_tov, tnk_ok)
    return guidance.update(rec, tnk, h, t, rec_tov, rec_ok, tnk_tov, tnk_ok)


def _initial_aircraft(make, kw: dict, wind_at):
    """The aircraft ``make(**kw)`` at its start state in the wind at its position, as the
    FMU is after Initialization Mode: the wind field reads the aircraft's position
    outputs (which depend on the parameters only) and the aircraft is made in the wind
    there (the 6-DOF one trimmed in it; its position outputs are its frame's, which may
    differ from the parameters in the last digit)."""
    aircraft = make(**kw)
    out = aircraft.outputs()
    wind = wind_at(out["north"], out["east"])
    if (kw.get("wind_north", 0.0), kw.get("wind_east", 0.0)) != wind:
        aircraft = make(**dict(kw, wind_north=wind[0], wind_east=wind[1]))
    return aircraft, wind


def _initial_guidance(guidance, links, rec_out: dict, tnk_out: dict) -> dict:
    """The guidance's outputs at t = 0 for the aircraft's initial outputs (through the
    links' initial outputs when there are links), its state left as it was: what the
    guidance FMU computes in Initialization Mode."""
    if links is None:
        out = guidance.evaluate(_state(rec_out), _state(tnk_out))
    else:
        out = _linked_outputs(links, rec_out, tnk_out, 0.0, evaluate=True)
    return out


def simulate_in_process(case: Case, record_every: int = 1, progress=None,
             guidance_factory=RendezvousGuidance) -> Result:
    """Run one case to rendezvous (or stop time) with Jacobi coupling at ``case.step``.

    ``progress``, if given, is called as progress(t, range) about once per simulated
    second.  ``guidance_factory(params)`` makes the guidance law (a variant of
    :class:`RendezvousGuidance`, e.g. the ablation study's).
    """
    if case.plant == "jsbsim":
        from plant_models.jsbsim_aircraft import JSBSimAircraft
        make, kwargs = JSBSimAircraft, jsbsim_kwargs
    elif case.plant == "point-mass":
        make, kwargs = PointMassAircraft, lambda c, who: dict(getattr(c, who))
    else:
        raise ValueError(f"plant = {case.plant!r}; allowed: 'point-mass', 'jsbsim'")
    receiver, wind_rec = _initial_aircraft(make, kwargs(case, "receiver"), case.wind.at)
    tanker, wind_tnk = _initial_aircraft(make, kwargs(case, "tanker"), case.wind.at)
    recorded = aircraft_recorded(case)
    guidance = guidance_factory(case.guidance)
    links = _links(case, guidance)
    if links is not None:
        guidance = links[0]
    monitor = RendezvousMonitor.for_case(case)
    h = case.step
    n_steps = int(math.ceil(case.stop_time / h - 1e-9))

    # Initial outputs, as after the master's Initialization Mode.
    rec_out = receiver.outputs()
    tnk_out = tanker.outputs()
    initial = _initial_guidance(guidance, links, rec_out, tnk_out)
    gd = initial.__dict__
    cmd = (initial.heading_rate_cmd, initial.acceleration_cmd)
    plan_out = case.flight_plan.commands(0.0)

    # Recorded rows are tuples (time, receiver outputs, tanker outputs, guidance
    # outputs), made into the columns once at the end: one tuple per row instead
    # of an append per column.
    names = (["time"] + [f"{prefix}.{name}" for prefix in ("receiver", "tanker")
                         for name in recorded]
             + [f"guidance.{name}" for name in GUIDANCE_RECORDED])
    aircraft_row = operator.itemgetter(*recorded)
    guidance_row = operator.itemgetter(*GUIDANCE_RECORDED)
    rows: list[tuple] = []

    def record(t: float) -> None:
        rows.append((t,) + aircraft_row(rec_out) + aircraft_row(tnk_out) + guidance_row(gd))

    record(0.0)
    rng0, _, _, _ = monitor.relative(rec_out, tnk_out)
    min_distance = rng0
    wall0 = time.perf_counter()
    n = 0
    per_second = max(1, int(round(1.0 / h)))
    error = None
    wind_at = case.wind.at
    plan_commands = case.flight_plan.commands
    update = guidance.update
    relative = monitor.relative
    monitor_update = monitor.update
    try:
        while n < n_steps:
            t = n * h
            # Jacobi: every component reads the others' outputs at t.
            rec_in, tnk_in = rec_out, tnk_out
            if links is None:
                out = update(_state(rec_in), _state(tnk_in), h)
            else:
                out = _linked_update(links, rec_in, tnk_in, t, h)
            new_cmd = (out.heading_rate_cmd, out.acceleration_cmd)
            new_wind_rec = wind_at(rec_in["north"], rec_in["east"])
            new_wind_tnk = wind_at(tnk_in["north"], tnk_in["east"])
            receiver.step(cmd[0], cmd[1], wind_rec[0], wind_rec[1], h)
            tanker.step(plan_out[0], plan_out[1], wind_tnk[0], wind_tnk[1], h)
            n += 1
            t = n * h
            plan_out = plan_commands(t)
            cmd, wind_rec, wind_tnk = new_cmd, new_wind_rec, new_wind_tnk
            gd = out.__dict__
            rec_out = receiver.outputs()
            tnk_out = tanker.outputs()
            rng, closure, _, _ = relative(rec_out, tnk_out)
            if rng < min_distance:
                min_distance = rng
            done = monitor_update(t, rng, closure)
            if n % record_every == 0 or done or n == n_steps:
                record(t)
            if progress is not None and n % per_second == 0:
                progress(t, rng)
            if done:
                break
    except KeyboardInterrupt:
        error = f"interrupted at t = {n * h:.4f} s"
        if rows[-1][0] != n * h:
            record(n * h)
    except ValueError as exc:       # a 6-DOF aircraft left the envelope it can fly
        error = f"aircraft model failed at t = {n * h:.4f} s: {exc}"
    cols = {name: list(series) for name, series in zip(names, zip(*rows))}
    for name in GUIDANCE_RECORDED:  # recorded as floats (mode too), as through the FMU
        series = cols[f"guidance.{name}"]
        series[:] = map(float, series)
    wall = time.perf_counter() - wall0
    return Result(cols, monitor.declared_at is not None, monitor.declared_at, n * h, n,
                  wall, end_state(rec_out, tnk_out, monitor, min_distance), error)
