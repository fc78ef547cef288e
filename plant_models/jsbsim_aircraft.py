"""6-DOF aircraft on JSBSim behind the point-mass aircraft's port interface.

:class:`JSBSimAircraft` flies one of JSBSim's bundled aircraft (the ``f16``
for the receiver, the ``737`` for the tanker) with the inner-loop autopilot of
:mod:`plant_models.autopilot`: it takes the same inputs as
:class:`~plant_models.point_mass.PointMassAircraft` (heading-rate command,
acceleration command, wind north/east) and gives the same outputs plus
altitude, bank, pitch, angle of attack, sideslip and throttle.  Units are SI.

This module imports ``jsbsim`` and is therefore *not* imported by
``plant_models/__init__.py``: ``import plant_models`` stays standard library
only.

Frame
-----
Both aircraft share one north/east frame about a fixed reference point, the
intersection of the equator and the prime meridian (where a latitude/longitude
grid is closest to a flat map: the east scale varies with the square of the
latitude offset only).  ``north = (lat - lat0) * (M + h_f)`` and
``east = (lon - lon0) * (N + h_f)`` with the WGS84 radii of curvature M, N at
the reference and the frame altitude ``h_f`` (default 25,000 ft; give both
aircraft the same one).  The initial north/east place the aircraft in that
frame.  Velocities are JSBSim's earth-relative north/east velocities.

Heading
-------
``heading`` is the direction of the horizontal air-relative velocity
(clockwise from north), which is what a point mass's heading is: ground
velocity = airspeed along the heading + wind.  It differs from the Euler yaw
angle psi (output ``yaw``) by the sideslip and by about alpha * sin(bank).
That matters: flying east through the wind profile's north-wind gradient the
air mass accelerates sideways at ~1 ft/s^2, and holding a zero heading rate
takes ~1.9 deg of bank; with the f16's 2.7 deg and the 737's 2.5 deg of angle
of attack the two yaw angles then differ by ~0.015 deg while their velocities
are aligned (the Fig. 2 start ends so: 0.0135 deg apart in yaw, 0.0010 deg in
heading).  ``turn_rate`` is the rate of ``heading`` over the last step.

Clean behaviour as a component
------------------------------
* No banner and no log on stdout: ``JSBSIM_DEBUG=0`` while ``FGFDMExec`` is
  constructed, debug level 0, and while any instance lives JSBSim's (process
  wide) log goes to a collector; each instance keeps the records of its own
  calls in :attr:`JSBSimAircraft.messages` and quotes them in its errors.  The
  previous logger comes back after the last instance, or at exit.
* No network port and no file: the model is loaded from a *copy* of the
  installed aircraft folder in a temporary directory, with every top-level
  ``<input>``/``<output>`` element (sockets, telnet, CSV logs) removed; the
  copy is deleted as soon as the model is loaded.  Model-specific run-time
  patches (see :data:`MODEL_PATCHES`) are applied to the same copy; nothing is
  written into the installed package or the working directory.
* Fuel is frozen (``propulsion/fuel_freeze``): the mass stays that of the trim.
* Two instances are independent (each has its own ``FGFDMExec``), and runs
  repeat bit for bit, which makes the state exact: :meth:`JSBSimAircraft.get_state`
  is the list of inputs since the trim, and :meth:`JSBSimAircraft.set_state`
  flies them again (JSBSim has no state API).
* The autopilot runs at :data:`AUTOPILOT_RATE`; JSBSim integrates at ``rate``
  (160 Hz by default: two steps per 80 Hz communication step).
* A model that does not exist, an invalid parameter or a trim failure raises
  :class:`ValueError` naming the cause (JSBSim's own message included).
"""

from __future__ import annotations

import atexit
import dataclasses
import math
import os
import shutil
import tempfile
import weakref
import xml.etree.ElementTree as ET
from pathlib import Path

import jsbsim

from .autopilot import Autopilot, AutopilotGains, Controls, Measurements, Trim
from .finite import finite
from .point_mass import airspeed_envelope_problem, wrap_heading

__all__ = ["JSBSimAircraft", "DEFAULT_GAINS", "MODEL_PATCHES", "MODEL_CODES", "OUTPUT_KEYS",
           "FT", "prepare_model", "frame_scales"]

FT = 0.3048
_WGS84_A = 6378137.0
_WGS84_F = 1.0 / 298.257223563
_WGS84_E2 = _WGS84_F * (2.0 - _WGS84_F)
#: Reference point of the common frame (rad).
REFERENCE_LATITUDE = 0.0
REFERENCE_LONGITUDE = 0.0

OUTPUT_KEYS = ("north", "east", "v_north", "v_east", "heading", "airspeed", "groundspeed",
               "turn_rate", "accel", "altitude", "bank", "pitch", "alpha", "beta", "throttle",
               "yaw")

#: Rate of the autopilot, Hz: it runs every round(rate / AUTOPILOT_RATE) JSBSim steps
#: (every second step at JSBSim's 160 Hz) and holds its controls in between.
AUTOPILOT_RATE = 80.0

#: Integer codes of the aircraft models (the FMU's ``aircraft`` parameter).
MODEL_CODES = {1: "f16", 2: "737"}

#: Run-time patches of stock models, applied to the temporary copy:
#: model -> list of (element tag, element name): the <output> child of that
#: flight-control component is removed.
#:
#: f16: the yaw damper PID ``fcs/yaw-load-pid`` writes ``fcs/rudder-pos-norm``,
#: which is also the output of the rudder's rate limiter (``fcs/rudder-position``,
#: a kinematic element).  JSBSim's kinematic element reads its output property
#: back as its state, so the rudder could only move ~0.04 per step away from the
#: yaw damper's value: a commanded 2 deg/s turn flew with ~1.6 deg of sideslip.
#: Without that line the PID still feeds the rudder through ``fcs/yaw-scheduler``.
MODEL_PATCHES = {"f16": [("pid", "fcs/yaw-load-pid")]}

#: Airframe-dependent autopilot gains (see plant_models.autopilot).
DEFAULT_GAINS = {
    # the f16's own FCS makes aileron a roll-rate command and elevator a
    # pitch-rate/g command; its (patched) yaw damper coordinates turns
    "f16": AutopilotGains(aileron_per_roll_rate_cmd=0.2, aileron_per_roll_rate=0.05,
                          elevator_per_pitch_rate_cmd=0.0, elevator_per_pitch_rate=-4.0,
                          rudder_per_beta=-20.0, rudder_beta_ki=-3.0, rudder_per_yaw_rate=0.0,
                          rudder_per_turn_yaw_rate=-9.5,
                          throttle_per_accel=0.06, throttle_max=0.98),
    # the 737: direct surfaces, a yaw damper in its FCS
    "737": AutopilotGains(aileron_per_roll_rate=1.0, elevator_per_pitch_rate=-3.0,
                          rudder_per_beta=-10.0, rudder_beta_ki=-0.5, rudder_per_yaw_rate=0.0,
                          rudder_per_turn_yaw_rate=-1.0,
                          throttle_per_accel=0.15),
}


def frame_scales(frame_altitude: float) -> tuple[float, float]:
    """Metres per radian of latitude and of longitude at the reference point, at
    ``frame_altitude`` metres."""
    s = math.sin(REFERENCE_LATITUDE)
    w = math.sqrt(1.0 - _WGS84_E2 * s * s)
    n_radius = _WGS84_A / w
    m_radius = _WGS84_A * (1.0 - _WGS84_E2) / (w * w * w)
    return m_radius + frame_altitude, (n_radius + frame_altitude) * math.cos(REFERENCE_LATITUDE)


def data_root() -> Path:
    """The aircraft, engine and systems folders' parent: the imported jsbsim
    package's own folder (its data are installed with it).  jsbsim's
    ``get_default_root_dir`` searches the interpreter's site folders instead, and
    finds none when the package is imported from elsewhere (a self-contained FMU's
    own copy in a Python host)."""
    own = Path(jsbsim.__file__).resolve().parent
    return own if (own / "aircraft").is_dir() else Path(jsbsim.get_default_root_dir())


def prepare_model(model: str, dest: Path) -> Path:
    """Copy the installed aircraft folder of ``model`` into ``dest/aircraft/``
    and patch the copy; returns ``dest/aircraft`` (the aircraft path to load from).

    The copy has no top-level ``<input>``/``<output>`` element and carries the
    patches of :data:`MODEL_PATCHES`.  Raises ValueError if the model is not
    installed or a patch no longer applies."""
    root = data_root()
    src = root / "aircraft" / model
    if not isinstance(model, str) or not model or "/" in model or "\\" in model \
            or not (src / f"{model}.xml").is_file():
        installed = sorted(p.name for p in (root / "aircraft").iterdir()
                           if (p / f"{p.name}.xml").is_file())
        raise ValueError(f"aircraft model {model!r} is not a bundled JSBSim model; "
                         f"installed: {', '.join(installed)}")
    aircraft_dir = Path(dest) / "aircraft"
    shutil.copytree(src, aircraft_dir / model)
    path = aircraft_dir / model / f"{model}.xml"
    tree = ET.parse(path)
    top = tree.getroot()
    for child in list(top):
        if child.tag in ("input", "output"):
            top.remove(child)
    for tag, name in MODEL_PATCHES.get(model, []):
        found = [e for e in top.iter(tag) if e.get("name") == name]
        outputs = [o for e in found for o in e.findall("output")]
        if len(found) != 1 or len(outputs) != 1:
            raise ValueError(f"run-time patch of the {model} model no longer applies: expected "
                             f"one <{tag} name={name!r}> with one <output>, found {len(found)} "
                             f"element(s) and {len(outputs)} output(s) (JSBSim "
                             f"{jsbsim.__version__})")
        found[0].remove(outputs[0])
    tree.write(path, encoding="utf-8", xml_declaration=True)
    return aircraft_dir


class _Collector(jsbsim.FGLogger):
    """JSBSim log backend that keeps the records instead of printing them."""

    def __init__(self, sink: list):
        super().__init__()
        self._sink = sink
        self._parts: list = []
        self._level = None

    def set_level(self, level):
        self._level = level
        self._parts = []

    def file_location(self, filename, line):
        pass

    def message(self, message):
        self._parts.append(message)

    def format(self, fmt):
        pass

    def flush(self):
        text = "".join(self._parts).strip()
        self._parts = []
        if text:
            self._sink.append(text)


#: JSBSim's log records not yet handed to an instance (see _acquire_log).
_PENDING: list = []
_COLLECTOR = None
_log_users = 0
_previous_logger = None


def _acquire_log() -> None:
    """While any JSBSimAircraft lives, JSBSim's (process-wide) log goes to a
    collector instead of stdout; the previous logger comes back after the last one.
    (Installing it around every call instead cost 8 us per step.)"""
    global _COLLECTOR, _log_users, _previous_logger
    if _log_users == 0:
        if _COLLECTOR is None:
            _COLLECTOR = _Collector(_PENDING)
        _previous_logger = jsbsim.get_logger()
        jsbsim.set_logger(_COLLECTOR)
    _log_users += 1


def _release_log() -> None:
    global _log_users, _previous_logger
    _log_users -= 1
    if _log_users == 0 and _previous_logger is not None:
        jsbsim.set_logger(_previous_logger)
        _previous_logger = None


@atexit.register
def _restore_log_at_exit() -> None:
    """Hand the logger back while Python is still alive.  JSBSim keeps it in C++
    thread-local storage, destroyed after the interpreter: a Python logger left
    there crashed the process at exit.  This module imports jsbsim first, so this
    runs before jsbsim's own exit hook, which then resets its logger."""
    global _log_users, _previous_logger
    if _previous_logger is not None:
        jsbsim.set_logger(_previous_logger)
        _previous_logger = None
    _log_users = -(10 ** 9)      # later releases (finalizers at exit) do nothing


class JSBSimAircraft:
    """One JSBSim aircraft flown by :class:`~plant_models.autopilot.Autopilot`.

    Parameters
    ----------
    model:
        Bundled JSBSim aircraft name (``"f16"``, ``"737"``, ...).
    north, east:
        Initial position in the common frame, m.
    heading:
        Initial heading, rad, clockwise from north.
    airspeed:
        Initial true airspeed, m/s, within [airspeed_min, airspeed_max].
    altitude:
        Initial altitude above sea level, m; held by the autopilot.
    turn_rate_max, accel_max, airspeed_min, airspeed_max:
        Command limits and airspeed envelope, as for the point mass.
    wind_north, wind_east:
        Wind at the start, m/s (the aircraft is trimmed in the air mass).
    gains:
        :class:`AutopilotGains`, or a dict of fields overriding the model's
        defaults (:data:`DEFAULT_GAINS`).
    rate:
        JSBSim's integration rate, Hz; every step ``dt`` must be a whole number
        of JSBSim steps (160 Hz: 2 per 80 Hz communication step).
    frame_altitude:
        Altitude at which the common frame's map scale is exact, m.
    """

    def __init__(self, model: str = "f16", north: float = 0.0, east: float = 0.0,
                 heading: float = 0.0, airspeed: float = 228.6, altitude: float = 7620.0, *,
                 turn_rate_max: float = math.radians(2.0), accel_max: float = 0.6096,
                 airspeed_min: float = 182.88, airspeed_max: float = 243.84,
                 wind_north: float = 0.0, wind_east: float = 0.0, gains=None,
                 rate: float = 160.0, frame_altitude: float = 7620.0) -> None:
        self.model = model
        self._north0 = finite("north", north)
        self._east0 = finite("east", east)
        self._heading0 = wrap_heading(finite("heading", heading))
        self._airspeed0 = finite("airspeed", airspeed)
        self._altitude0 = finite("altitude", altitude)
        self.turn_rate_max = finite("turn_rate_max", turn_rate_max)
        self.accel_max = finite("accel_max", accel_max)
        self.airspeed_min = finite("airspeed_min", airspeed_min)
        self.airspeed_max = finite("airspeed_max", airspeed_max)
        self._wind0 = (finite("wind_north", wind_north), finite("wind_east", wind_east))
        self.rate = finite("rate", rate)
        self.frame_altitude = finite("frame_altitude", frame_altitude)
        for name in ("turn_rate_max", "accel_max", "airspeed_min", "airspeed_max", "rate"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"{name} = {getattr(self, name)!r} is out of range; allowed "
                                 f"range is > 0 (finite)")
        problem = airspeed_envelope_problem(self.airspeed_min, self.airspeed_max,
                                            self._airspeed0)
        if problem is not None:
            name, value, allowed = problem
            raise ValueError(f"{name} = {value!r} is out of range; allowed range is {allowed}")
        if not -300.0 <= self._altitude0 <= 25000.0:
            raise ValueError(f"altitude = {self._altitude0!r} m is out of range; allowed range "
                             f"is [-300, 25000] m")
        if not 10.0 <= self.rate <= 10000.0:
            raise ValueError(f"rate = {self.rate!r} Hz is out of range; allowed range is "
                             f"[10, 10000] Hz")
        base = DEFAULT_GAINS.get(model, AutopilotGains())
        if gains is None:
            self.gains = base
        elif isinstance(gains, AutopilotGains):
            self.gains = gains
        else:
            unknown = sorted(set(gains) - {f.name for f in dataclasses.fields(AutopilotGains)})
            if unknown:
                raise ValueError(f"unknown autopilot gain(s) {unknown}")
            self.gains = dataclasses.replace(base, **gains)
        self.gains.validated()
        self._scale_north, self._scale_east = frame_scales(self.frame_altitude)
        #: JSBSim's log messages during this instance's calls (not printed).
        self.messages: list = []
        self._ap_every = max(1, round(self.rate / AUTOPILOT_RATE))
        self._fdm = None
        _acquire_log()
        self._release = weakref.finalize(self, _release_log)
        self.reset()

    # ------------------------------------------------------------------ set-up
    def _load(self) -> None:
        previous = os.environ.get("JSBSIM_DEBUG")
        os.environ["JSBSIM_DEBUG"] = "0"
        try:
            with tempfile.TemporaryDirectory(prefix="jsbsim_aircraft_") as tmp:
                aircraft_path = prepare_model(self.model, Path(tmp))
                root = data_root()
                fdm = jsbsim.FGFDMExec(str(tmp))
                fdm.set_debug_level(0)
                ok = fdm.load_model_with_paths(self.model, str(aircraft_path),
                                               str(root / "engine"), str(root / "systems"))
                if not ok:
                    self._harvest()
                    raise ValueError(f"JSBSim could not load the aircraft model {self.model!r}: "
                                     + "; ".join(self.messages[-3:]))
        finally:
            if previous is None:
                os.environ.pop("JSBSIM_DEBUG", None)
            else:
                os.environ["JSBSIM_DEBUG"] = previous
        self._fdm = fdm
        self._n_engines = fdm.get_propulsion().get_num_engines()
        pm = fdm.get_property_manager()
        node = lambda name: pm.get_node(name, True)   # noqa: E731
        self._in = {
            "aileron": node("fcs/aileron-cmd-norm"),
            "elevator": node("fcs/elevator-cmd-norm"),
            "rudder": node("fcs/rudder-cmd-norm"),
            "wind_north": node("atmosphere/wind-north-fps"),
            "wind_east": node("atmosphere/wind-east-fps"),
        }
        self._throttle = [node(f"fcs/throttle-cmd-norm[{i}]") for i in range(self._n_engines)]
        self._out = {name: node(prop) for name, prop in (
            ("lat", "position/lat-geod-rad"), ("lon", "position/long-gc-rad"),
            ("h", "position/h-sl-ft"), ("hdot", "velocities/h-dot-fps"),
            ("vn", "velocities/v-north-fps"), ("ve", "velocities/v-east-fps"),
            ("vt", "velocities/vt-fps"), ("psi", "attitude/psi-rad"),
            ("phi", "attitude/phi-rad"), ("theta", "attitude/theta-rad"),
            ("alpha", "aero/alpha-rad"), ("beta", "aero/beta-rad"),
            ("p", "velocities/p-rad_sec"), ("q", "velocities/q-rad_sec"),
            ("r", "velocities/r-rad_sec"), ("psidot", "velocities/psidot-rad_sec"),
        )}

    def reset(self) -> None:
        """Back to the trimmed initial condition: the model is loaded afresh and
        trimmed again, so a reset run repeats the first one bit for bit."""
        self._fdm = None
        self._load()
        fdm = self._fdm
        dt = 1.0 / self.rate
        fdm.set_dt(dt)
        fdm["propulsion/fuel_freeze"] = 1
        lat = REFERENCE_LATITUDE + self._north0 / self._scale_north
        lon = REFERENCE_LONGITUDE + self._east0 / self._scale_east
        fdm["ic/lat-geod-rad"] = lat
        fdm["ic/long-gc-rad"] = lon
        fdm["ic/h-sl-ft"] = self._altitude0 / FT
        # In this order the initial condition is what it should be: the air mass
        # moves with the wind (run_ic sets the atmosphere's wind from it), the nose
        # points along the air-relative velocity (no sideslip) and the ground
        # velocity is the airspeed along the heading plus the wind.  (Setting
        # ic/vt-fps with a wind gave sideslip and a different airspeed.)
        wn, we = self._wind0[0] / FT, self._wind0[1] / FT
        fdm["ic/vw-mag-fps"] = math.hypot(wn, we)
        fdm["ic/vw-dir-deg"] = math.degrees(math.atan2(we, wn))
        fdm["ic/psi-true-rad"] = self._heading0 % (2.0 * math.pi)
        fdm["ic/phi-rad"] = 0.0
        v = self._airspeed0 / FT
        fdm["ic/vn-fps"] = v * math.cos(self._heading0) + wn
        fdm["ic/ve-fps"] = v * math.sin(self._heading0) + we
        fdm["ic/vd-fps"] = 0.0
        for i in range(self._n_engines):
            fdm[f"propulsion/engine[{i}]/set-running"] = 1
        fdm.run_ic()
        try:
            fdm["simulation/do_simple_trim"] = 1
        except jsbsim.TrimFailureError:
            self._harvest()
            detail = "; ".join(m for m in self.messages[-4:]) or "JSBSim gave no detail"
            raise ValueError(
                f"JSBSim trim failed for the {self.model} at altitude "
                f"{self._altitude0 / FT:.0f} ft, airspeed {self._airspeed0 / FT:.1f} ft/s: "
                f"{detail}") from None
        self.trim = Trim(aileron=fdm["fcs/aileron-cmd-norm"],
                         elevator=fdm["fcs/elevator-cmd-norm"],
                         rudder=fdm["fcs/rudder-cmd-norm"],
                         throttle=fdm["fcs/throttle-cmd-norm[0]"],
                         pitch=fdm["attitude/theta-rad"], alpha=fdm["aero/alpha-rad"])
        self.autopilot = Autopilot(self.gains, self.trim, self._altitude0, self._airspeed0,
                                   turn_rate_max=self.turn_rate_max, accel_max=self.accel_max,
                                   airspeed_min=self.airspeed_min,
                                   airspeed_max=self.airspeed_max)
        self._controls = Controls(self.trim.aileron, self.trim.elevator, self.trim.rudder,
                                  self.trim.throttle)
        self._wind = self._wind0
        self._turn_rate = 0.0
        self._accel = 0.0
        self._time = 0.0
        self._failed = None
        self._steps = 0          # steps taken since the trim ...
        self._log = []           # ... and their inputs: dt, both commands, wind (5 each)
        self._clean = True       # JSBSim's state is exactly that of replaying the log
        self._substep = 0        # JSBSim steps since the trim (the autopilot runs every few)
        self._harvest()
        self._read()
        self._heading = self._air_course()

    # ------------------------------------------------------------------ stepping
    def _read(self) -> None:
        o = self._out
        self._lat = o["lat"].get_double_value()
        self._lon = o["lon"].get_double_value()
        self._h = o["h"].get_double_value() * FT
        self._hdot = o["hdot"].get_double_value() * FT
        self._vn = o["vn"].get_double_value() * FT
        self._ve = o["ve"].get_double_value() * FT
        self._vt = o["vt"].get_double_value() * FT
        self._psi = wrap_heading(o["psi"].get_double_value())
        self._phi = o["phi"].get_double_value()
        self._theta = o["theta"].get_double_value()
        self._alpha = o["alpha"].get_double_value()
        self._beta = o["beta"].get_double_value()
        self._p = o["p"].get_double_value()
        self._q = o["q"].get_double_value()
        self._r = o["r"].get_double_value()
        self._psidot = o["psidot"].get_double_value()

    def _air_course(self) -> float:
        """Direction of the horizontal air-relative velocity, clockwise from north."""
        wn, we = self._wind
        return math.atan2(self._ve - we, self._vn - wn)

    def substeps(self, dt: float) -> int:
        """Number of JSBSim steps in ``dt``; ValueError if ``dt`` is not a whole number
        of them."""
        n = round(dt * self.rate)
        if n < 1 or abs(dt * self.rate - n) > 1e-6 * max(1.0, n):
            raise ValueError(f"step size {dt!r} s is not a whole number of JSBSim steps of "
                             f"1/{self.rate:g} s; use a multiple of {1.0 / self.rate!r} s")
        return n

    def step(self, heading_rate_cmd: float, acceleration_cmd: float, wind_north: float,
             wind_east: float, dt: float) -> None:
        """Advance by ``dt`` seconds with the commands and the wind held.

        ValueError (state unchanged) for a non-finite input or a ``dt`` that is
        not a whole number of JSBSim steps; ValueError if the aircraft has left
        the envelope the autopilot can fly (the instance must then be reset)."""
        r_cmd = finite("heading_rate_cmd", heading_rate_cmd)
        a_cmd = finite("acceleration_cmd", acceleration_cmd)
        wn = finite("wind_north", wind_north)
        we = finite("wind_east", wind_east)
        dt = finite("dt", dt)
        if self._failed is not None:
            raise ValueError(self._failed)
        n = self.substeps(dt)
        h = 1.0 / self.rate
        fdm = self._fdm
        self._clean = False
        self._in["wind_north"].set_double_value(wn / FT)
        self._in["wind_east"].set_double_value(we / FT)
        heading_old = self._heading
        v_old = self._vt
        ap = self.autopilot
        every = self._ap_every
        ail, ele, rud = self._in["aileron"], self._in["elevator"], self._in["rudder"]
        throttles = self._throttle
        c = self._controls
        for i in range(n):
            if self._substep % every == 0:
                if i:
                    self._read()
                m = Measurements(self._vt, self._h, self._hdot, self._phi, self._theta,
                                 self._p, self._q, self._r, self._psidot, self._beta)
                c = ap.update(m, r_cmd, a_cmd, every * h)
                ail.set_double_value(c.aileron)
                ele.set_double_value(c.elevator)
                rud.set_double_value(c.rudder)
                for node in throttles:
                    node.set_double_value(c.throttle)
            fdm.run()
            self._substep += 1
        self._read()
        if _PENDING:
            self._harvest()
        self._controls = c
        self._time += n * h
        self._wind = (wn, we)
        self._heading = self._air_course()
        self._turn_rate = wrap_heading(self._heading - heading_old) / dt
        self._accel = (self._vt - v_old) / dt
        # the sum is finite only if every term is (no term can overflow it here)
        total = (self._lat + self._lon + self._h + self._vn + self._ve + self._vt + self._phi
                 + self._theta + self._alpha + self._beta)
        if not math.isfinite(total) or abs(self._phi) > math.radians(80.0) \
                or not -1000.0 < self._h < 30000.0 or self._vt < 30.0:
            self._failed = (f"the {self.model} left the flyable envelope at t = {self._time:.3f} s "
                            f"(altitude {self._h / FT:.0f} ft, airspeed {self._vt / FT:.1f} ft/s, "
                            f"bank {math.degrees(self._phi):.1f} deg); reset the aircraft")
            raise ValueError(self._failed)
        self._log.extend((dt, r_cmd, a_cmd, wn, we))
        self._steps += 1
        self._clean = True

    # ------------------------------------------------------------------ state
    def get_state(self) -> dict:
        """The state as the inputs that lead to it: initial wind, number of steps and
        the inputs of every step (JSBSim has no state API).  The returned dict
        shares the input list with this object; copy it to keep it."""
        return {"initial_wind": list(self._wind0), "steps": self._steps, "inputs": self._log}

    def set_state(self, state: dict) -> None:
        """Restore a state of :meth:`get_state`, exactly: from the trim, JSBSim and
        the autopilot are stepped again with the recorded inputs (runs are
        deterministic), or, when the state lies ahead on the same inputs, only the
        missing steps are flown."""
        try:
            wind0 = tuple(float(w) for w in state["initial_wind"])
            n = int(state["steps"])
            inputs = [float(v) for v in state["inputs"][:5 * n]]
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"not a state of a JSBSim aircraft: {exc}") from None
        if len(wind0) != 2 or n < 0 or len(inputs) != 5 * n:
            raise ValueError("not a state of a JSBSim aircraft: inconsistent step count")
        k = self._steps
        ahead = (self._clean and wind0 == self._wind0 and n >= k
                 and inputs[:5 * k] == self._log[:5 * k])
        if not ahead:
            self._wind0 = wind0
            self.reset()
            k = 0
        for i in range(5 * k, 5 * n, 5):
            dt, r, a, wn, we = inputs[i:i + 5]
            self.step(r, a, wn, we, dt)

    # ------------------------------------------------------------------ outputs
    @property
    def north(self) -> float:
        return (self._lat - REFERENCE_LATITUDE) * self._scale_north

    @property
    def east(self) -> float:
        return (self._lon - REFERENCE_LONGITUDE) * self._scale_east

    @property
    def time(self) -> float:
        """Simulated time since the start (or the last reset), s."""
        return self._time

    def outputs(self) -> dict:
        """All outputs, keyed by :data:`OUTPUT_KEYS` (SI)."""
        return {
            "north": self.north,
            "east": self.east,
            "v_north": self._vn,
            "v_east": self._ve,
            "heading": self._heading,
            "airspeed": self._vt,
            "groundspeed": math.hypot(self._vn, self._ve),
            "turn_rate": self._turn_rate,
            "accel": self._accel,
            "altitude": self._h,
            "bank": self._phi,
            "pitch": self._theta,
            "alpha": self._alpha,
            "beta": self._beta,
            "throttle": self._controls.throttle,
            "yaw": self._psi,
        }

    def property(self, name: str) -> float:
        """Any JSBSim property (for tests and diagnostics)."""
        return self._fdm[name]

    def _harvest(self) -> None:
        """Move JSBSim's log records since the last call into :attr:`messages`."""
        if _PENDING:
            self.messages.extend(_PENDING)
            del _PENDING[:]
            del self.messages[:-100]

    def close(self) -> None:
        """Release the JSBSim instance (idempotent)."""
        self._fdm = None
        self._release()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False

    def __repr__(self) -> str:
        return (f"JSBSimAircraft({self.model!r}, north={self.north!r}, east={self.east!r}, "
                f"altitude={self._h!r})")
