"""In-process reference simulation (no FMI).

Couples the plain receiver and tanker point-mass models, a wind profile, the tanker's
flight plan and the guidance law with the same Jacobi exchange the co-simulation
master uses: every component is stepped from t to t+h with the inputs read from the
other components' outputs at t, and its outputs afterwards represent t+h.  Initial
outputs are those an FMU has after initialisation with its inputs at their start
values (zero): guidance commands are zero and the wind is the wind at the origin,
both for the first step only.

This is the reference the FMU co-simulation is checked against and the baseline for
what FMI costs.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

from guidance_fmu import AircraftState, GuidanceParams, RendezvousGuidance
from plant_models import FlightPlan, PointMassAircraft, WindProfile

from .units import FPS, FT


@dataclass
class Case:
    """One rendezvous case in SI units (see :mod:`cosim.scenario` for the file form)."""

    receiver: dict                     #: PointMassAircraft keyword arguments
    tanker: dict                       #: PointMassAircraft keyword arguments
    flight_plan: FlightPlan = field(default_factory=FlightPlan)
    wind: WindProfile = field(default_factory=WindProfile)
    guidance: GuidanceParams = field(default_factory=GuidanceParams)
    step: float = 1.0 / 80.0           #: communication step, s
    stop_time: float = 1500.0          #: s
    closure_threshold: float = 1.0 * FPS   #: |closure rate| below this ... (m/s)
    hold_time: float = 20.0            #: ... for more than this declares rendezvous (s)
    range_max: float = 100.0 * FT      #: ... while within this range of the aim point (m)
    name: str = "case"
    plant: str = "point-mass"          #: "point-mass" or "jsbsim" (6-DOF, both aircraft)
    receiver_altitude: float = 24000.0 * FT   #: m, used by the 6-DOF plant
    tanker_altitude: float = 25000.0 * FT     #: m, used by the 6-DOF plant


class RendezvousMonitor:
    """The note's rendezvous rule on the aircraft states alone (no guidance
    internals): |closure rate| to the tanker's aim point below a threshold for more
    than ``hold_time``, while within ``range_max`` of it.

    The range gate is this project's addition: without it a receiver flying
    alongside 30,000 ft out at the tanker's speed (a calm, straight-tanker run of
    the Table 2 circle start) met the note's closure rule and was declared; with a
    1,000 ft gate a receiver riding 300 ft off a turning tanker was (default 100 ft)."""

    def __init__(self, threshold: float, hold_time: float, standoff_behind: float,
                 range_max: float = math.inf):
        self.threshold = threshold
        self.range_max = range_max
        self.hold_time = hold_time
        self.standoff = standoff_behind
        self.hold_start: float | None = None
        self.declared_at: float | None = None

    def relative(self, rec: dict, tnk: dict) -> tuple[float, float, float, float]:
        """(range, closure rate, east offset, north offset) of the receiver to the aim point."""
        psi = tnk["heading"]
        r = tnk["turn_rate"]
        d = self.standoff
        ae = tnk["east"] - d * math.sin(psi)
        an = tnk["north"] - d * math.cos(psi)
        ave = tnk["v_east"] - d * r * math.cos(psi)
        avn = tnk["v_north"] + d * r * math.sin(psi)
        de = ae - rec["east"]
        dn = an - rec["north"]
        rng = math.hypot(de, dn)
        dve = ave - rec["v_east"]
        dvn = avn - rec["v_north"]
        closure = -(de * dve + dn * dvn) / rng if rng > 0.0 else -math.hypot(dve, dvn)
        return rng, closure, de, dn

    def update(self, t: float, rng: float, closure: float) -> bool:
        """Feed range and closure rate at time t; True once rendezvous is declared."""
        if abs(closure) < self.threshold and rng <= self.range_max:
            if self.hold_start is None:
                self.hold_start = t
            if t - self.hold_start > self.hold_time and self.declared_at is None:
                self.declared_at = t
        else:
            self.hold_start = None
        return self.declared_at is not None


@dataclass
class Result:
    """Time series and end state of one run."""

    columns: dict                 #: name -> list of floats, SI, one entry per record
    rendezvous: bool
    time: float | None            #: when rendezvous was declared, s
    sim_time: float
    steps: int
    wall_time: float
    final: dict                   #: end-state figures, SI
    error: str | None = None      #: why the run stopped early, if it did

    @property
    def real_time_factor(self) -> float:
        return self.sim_time / self.wall_time if self.wall_time > 0 else math.inf


GUIDANCE_RECORDED = ("heading_rate_cmd", "acceleration_cmd", "mode", "gain",
                     "gain_required", "t_hat", "rz_north", "rz_east", "range",
                     "closure_rate", "target_speed")
AIRCRAFT_RECORDED = ("north", "east", "heading", "airspeed", "v_north", "v_east")
#: Further outputs of the 6-DOF plant, recorded for both aircraft.
SIX_DOF_RECORDED = ("altitude", "bank", "pitch", "alpha", "beta", "throttle", "yaw")
#: JSBSim models of the 6-DOF plant: the f16 stands in for the UAV, the 737 for the
#: KC-135 (JSBSim ships no KC-135; see the README).
SIX_DOF_MODELS = {"receiver": "f16", "tanker": "737"}


def aircraft_recorded(case: Case) -> tuple:
    """The aircraft outputs recorded for ``case``'s plant."""
    return AIRCRAFT_RECORDED + (SIX_DOF_RECORDED if case.plant == "jsbsim" else ())


def jsbsim_kwargs(case: Case, who: str) -> dict:
    """JSBSimAircraft keyword arguments for ``who`` ("receiver" or "tanker").

    The point-mass command lags (``turn_rate_tau``, ``accel_tau``) do not apply: the
    6-DOF airframe and its autopilot have their own dynamics.  The aircraft is
    trimmed in the wind at its start position, and both aircraft share one frame
    whose map scale is exact at the tanker's altitude."""
    kw = getattr(case, who)
    out = {k: v for k, v in kw.items()
           if k not in ("turn_rate_tau", "accel_tau", "wind_north", "wind_east")}
    wind_north, wind_east = case.wind.at(kw["north"], kw["east"])
    out.update(model=SIX_DOF_MODELS[who], altitude=getattr(case, f"{who}_altitude"),
               frame_altitude=case.tanker_altitude, wind_north=wind_north,
               wind_east=wind_east)
    return out


def _state(out: dict) -> AircraftState:
    return AircraftState(out["north"], out["east"], out["v_north"], out["v_east"],
                         out["heading"], out["airspeed"], out["turn_rate"])


def end_state(rec: dict, tnk: dict, monitor: RendezvousMonitor, min_distance: float) -> dict:
    rng, closure, _, _ = monitor.relative(rec, tnk)
    dpsi = (rec["heading"] - tnk["heading"] + math.pi) % (2 * math.pi) - math.pi
    return {"distance": rng, "closure_rate": closure,
            "heading_error": abs(dpsi),
            "airspeed_error": abs(rec["airspeed"] - tnk["airspeed"]),
            "min_distance": min_distance}


def simulate(case: Case, record_every: int = 1, progress=None,
             guidance_factory=RendezvousGuidance) -> Result:
    """Run one case to rendezvous (or stop time) with Jacobi coupling at ``case.step``.

    ``progress``, if given, is called as progress(t, range) about once per simulated
    second.  ``guidance_factory(params)`` makes the guidance law (a variant of
    :class:`RendezvousGuidance`, e.g. the ablation study's).
    """
    if case.plant == "jsbsim":
        from plant_models.jsbsim_aircraft import JSBSimAircraft
        receiver = JSBSimAircraft(**jsbsim_kwargs(case, "receiver"))
        tanker = JSBSimAircraft(**jsbsim_kwargs(case, "tanker"))
    elif case.plant == "point-mass":
        receiver = PointMassAircraft(**case.receiver)
        tanker = PointMassAircraft(**case.tanker)
    else:
        raise ValueError(f"plant = {case.plant!r}; allowed: 'point-mass', 'jsbsim'")
    recorded = aircraft_recorded(case)
    guidance = guidance_factory(case.guidance)
    monitor = RendezvousMonitor(case.closure_threshold, case.hold_time,
                                case.guidance.standoff_behind, case.range_max)
    h = case.step
    n_steps = int(math.ceil(case.stop_time / h - 1e-9))

    # Initial outputs, as after FMU initialisation.
    rec_out = receiver.outputs()
    tnk_out = tanker.outputs()
    gd = dict.fromkeys(GUIDANCE_RECORDED, 0.0)
    gd["gain"] = guidance.gain
    cmd = (0.0, 0.0)
    plan_out = case.flight_plan.commands(0.0)
    wind_rec = case.wind.at(0.0, 0.0)
    wind_tnk = wind_rec

    cols: dict[str, list] = {"time": []}
    for prefix in ("receiver", "tanker"):
        for name in recorded:
            cols[f"{prefix}.{name}"] = []
    for name in GUIDANCE_RECORDED:
        cols[f"guidance.{name}"] = []

    def record(t: float) -> None:
        cols["time"].append(t)
        for name in recorded:
            cols[f"receiver.{name}"].append(rec_out[name])
            cols[f"tanker.{name}"].append(tnk_out[name])
        for name in GUIDANCE_RECORDED:
            cols[f"guidance.{name}"].append(float(gd[name]))

    record(0.0)
    rng0, _, _, _ = monitor.relative(rec_out, tnk_out)
    min_distance = rng0
    wall0 = time.perf_counter()
    n = 0
    per_second = max(1, int(round(1.0 / h)))
    error = None
    try:
        while n < n_steps:
            t = n * h
            # Jacobi: every component reads the others' outputs at t.
            rec_in, tnk_in = rec_out, tnk_out
            out = guidance.update(_state(rec_in), _state(tnk_in), h)
            new_cmd = (out.heading_rate_cmd, out.acceleration_cmd)
            new_wind_rec = case.wind.at(rec_in["north"], rec_in["east"])
            new_wind_tnk = case.wind.at(tnk_in["north"], tnk_in["east"])
            receiver.step(cmd[0], cmd[1], wind_rec[0], wind_rec[1], h)
            tanker.step(plan_out[0], plan_out[1], wind_tnk[0], wind_tnk[1], h)
            n += 1
            t = n * h
            plan_out = case.flight_plan.commands(t)
            cmd, wind_rec, wind_tnk = new_cmd, new_wind_rec, new_wind_tnk
            gd = out.__dict__
            rec_out = receiver.outputs()
            tnk_out = tanker.outputs()
            rng, closure, _, _ = monitor.relative(rec_out, tnk_out)
            min_distance = min(min_distance, rng)
            done = monitor.update(t, rng, closure)
            if n % record_every == 0 or done or n == n_steps:
                record(t)
            if progress is not None and n % per_second == 0:
                progress(t, rng)
            if done:
                break
    except KeyboardInterrupt:
        error = f"interrupted at t = {n * h:.4f} s"
        if cols["time"][-1] != n * h:
            record(n * h)
    except ValueError as exc:       # a 6-DOF aircraft left the envelope it can fly
        error = f"aircraft model failed at t = {n * h:.4f} s: {exc}"
    wall = time.perf_counter() - wall0
    return Result(cols, monitor.declared_at is not None, monitor.declared_at, n * h, n,
                  wall, end_state(rec_out, tnk_out, monitor, min_distance), error)
