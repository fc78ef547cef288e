"""Scenario files: TOML in the note's units (ft, ft/s, deg, deg/s, s), validated and
converted to an SI :class:`~cosim.case.Case`.

Every key carries its unit in its name.  Unknown keys, wrong types and values out of
range raise :class:`ScenarioError`, whose message names the key, the value and what is
allowed (with the closest valid key for a misspelling).
"""

from __future__ import annotations

import difflib
import math
import tomllib
import unicodedata
from dataclasses import dataclass
from pathlib import Path

from guidance_fmu import PARAMETERS, GuidanceParams
from plant_models import MAX_POINTS, FlightPlan, Segment, WindProfile
from plant_models.datalink import LINK_PARAMETERS, NAVIGATION_DEFAULTS, SEED_MAX, LinkParams

from .case import DEFAULT_STEP, Case
from .units import DEG, FPS, FPS2, FT

SCENARIO_DIR = Path(__file__).with_name("scenarios")
PLANTS = ("point-mass", "jsbsim")


class ScenarioError(ValueError):
    """An invalid scenario: the message names the key, the value and what is allowed."""


@dataclass(frozen=True)
class Key:
    """One scenario key: its SI conversion factor and allowed range (in file units)."""

    factor: float | None        # None: not a number
    low: float = -math.inf
    high: float = math.inf
    low_open: bool = False
    required: bool = False
    default: object = None
    note: str = ""              # why the range is what it is, appended to the message

    def describe(self) -> str:
        lo = "(" if self.low_open else "["
        return f"a number in {lo}{self.low:g}, {self.high:g}]{self.note}"


#: Altitudes, ft: the 6-DOF plant's JSBSimAircraft.fmu accepts initial_altitude and
#: frame_altitude in [-300, 25000] m, i.e. [-984.25, 82020.997] ft; the bounds are
#: rounded inwards to whole feet so that every value the message allows is accepted.
#: They hold for both plants (``--plant jsbsim`` can fly any scenario in 6-DOF).
ALTITUDE_FT = Key(FT, -984.0, 82020.0, default=25000.0,
                  note=" ft (the 6-DOF FMU's -300 to 25,000 m)")
#: Start positions, ft: the 6-DOF plant's JSBSimAircraft.fmu accepts initial_north in
#: [-9.9e6, 9.9e6] m and initial_east in [-2e7, 2e7] m (beyond them its frame's latitude
#: and longitude wrap); the bounds, 9,754 km and 19,812 km, are round numbers of feet
#: inside those.  They hold for both plants: the guidance law's outputs stay finite for
#: ranges up to 1e8 m (guidance_fmu/README.md), and no two start positions within
#: them are farther apart than 4.4e7 m.
NORTH_FT = Key(FT, -3.2e7, 3.2e7, required=True,
               note=" ft (the 6-DOF FMU's frame: +-9,900 km, beyond which latitude wraps)")
EAST_FT = Key(FT, -6.5e7, 6.5e7, required=True,
              note=" ft (the 6-DOF FMU's frame: +-20,000 km, beyond which longitude wraps)")
#: Smallest communication step, s.  The FMUs accept any step > 0, but nothing in the
#: system resolves finer than 1e-4 s: the point mass integrates arcs exactly, and
#: 10,000 Hz is the highest integration rate JSBSimAircraft.fmu accepts.  A finer step
#: only multiplies the recorded rows (a 2,000 s run at 1e-4 s is 2e7 rows already).
STEP_MIN_S = 1e-4
#: Largest |wind speed| of the wind table, ft/s: the same bound as the uniform wind.
WIND_MAX_FPS = 1000.0


_AIRCRAFT = {
    "north_ft": NORTH_FT,
    "east_ft": EAST_FT,
    "heading_deg": Key(DEG, -360.0, 360.0, required=True),
    "airspeed_fps": Key(FPS, 0.0, 5000.0, low_open=True, required=True),
    "altitude_ft": ALTITUDE_FT,
    "turn_rate_max_dps": Key(DEG, 0.0, 60.0, low_open=True, default=2.0),
    "accel_max_fps2": Key(FPS2, 0.0, 100.0, low_open=True, default=2.0),
    "airspeed_min_fps": Key(FPS, 0.0, 5000.0, low_open=True, default=600.0),
    "airspeed_max_fps": Key(FPS, 0.0, 5000.0, low_open=True, default=800.0),
    "turn_rate_lag_s": Key(1.0, 0.0, 100.0, default=0.0),
    "accel_lag_s": Key(1.0, 0.0, 100.0, default=0.0),
    "fmu": Key(None),     # bring your own aircraft FMU: cosim.aircraft_fmu
}
_SCHEMA = {
    "simulation": {
        "plant": Key(None, default="point-mass"),
        "step_s": Key(1.0, STEP_MIN_S, 1.0, default=DEFAULT_STEP,
                      note=" s (finer than 1e-4 s resolves nothing more)"),
        "stop_time_s": Key(1.0, 0.0, 1e6, low_open=True, default=1500.0),
    },
    "receiver": _AIRCRAFT,
    "tanker": dict(_AIRCRAFT, maneuver=Key(None)),
    "maneuver": {
        "start_s": Key(1.0, 0.0, 1e6, required=True),
        "duration_s": Key(1.0, 0.0, 1e6, low_open=True, required=True),
        "turn_rate_dps": Key(DEG, -60.0, 60.0, default=0.0),
        "accel_fps2": Key(FPS2, -100.0, 100.0, default=0.0),
    },
    "wind": {
        "east_ft": Key(None, default=()),
        "north_fps": Key(None, default=()),
        "east_fps": Key(None),
        "uniform_north_fps": Key(FPS, -WIND_MAX_FPS, WIND_MAX_FPS, default=0.0),
        "uniform_east_fps": Key(FPS, -WIND_MAX_FPS, WIND_MAX_FPS, default=0.0),
    },
    "rendezvous": {
        "closure_fps": Key(FPS, 0.0, 1000.0, low_open=True, default=1.0),
        "hold_s": Key(1.0, 0.0, 1e5, default=20.0),
        "range_max_ft": Key(FT, 0.0, 1e7, low_open=True, default=100.0),
    },
}
#: [datalink] and [navigation] keys (the note's units) -> (LinkParams field, factor to SI).
LINK_KEYS = {
    "rate_hz": ("rate", 1.0), "latency_s": ("latency", 1.0), "jitter_s": ("jitter", 1.0),
    "loss_nd": ("loss", 1.0), "outage_mean_s": ("outage_mean", 1.0),
    "position_noise_ft": ("position_noise", FT), "velocity_noise_fps": ("velocity_noise", FPS),
    "heading_noise_deg": ("heading_noise", DEG), "airspeed_noise_fps": ("airspeed_noise", FPS),
    "position_bias_north_ft": ("position_bias_north", FT),
    "position_bias_east_ft": ("position_bias_east", FT),
    "velocity_bias_north_fps": ("velocity_bias_north", FPS),
    "velocity_bias_east_fps": ("velocity_bias_east", FPS),
    "heading_bias_deg": ("heading_bias", DEG), "airspeed_bias_fps": ("airspeed_bias", FPS),
    "correlation_time_s": ("correlation_time", 1.0),
}
_LINK_SPECS = {spec.name: spec for spec in LINK_PARAMETERS}


_UNIT_NAMES = {"s": "s", "hz": "Hz", "nd": "", "ft": "ft", "fps": "ft/s", "deg": "deg"}


def _link_schema(defaults: dict) -> dict:
    """The schema of a [datalink] or [navigation] table: each key's range is the link
    model's, in the file's unit; absent keys take the model's (or ``defaults``')."""
    out = {}
    for key, (name, factor) in LINK_KEYS.items():
        spec = _LINK_SPECS[name]
        default = defaults.get(name, spec.default) / factor
        unit = _UNIT_NAMES[key.rsplit("_", 1)[1]]
        out[key] = Key(factor, spec.minimum / factor, spec.maximum / factor, default=default,
                       note=f" {unit}" if unit else "")
    out["seed"] = Key(None, default=defaults.get("seed", 1))
    return out


#: [guidance] keys -> the guidance parameter each sets (guidance_fmu.PARAMETERS, whose
#: unit, range and default are the key's, in the file's unit).
GUIDANCE_KEYS = {
    "kappa": "kappa", "k": "k", "turn_rate_max_dps": "turn_rate_max",
    "accel_max_fps2": "accel_max", "airspeed_min_fps": "airspeed_min",
    "airspeed_max_fps": "airspeed_max", "standoff_behind_ft": "standoff_behind",
    "lookahead_ft": "lookahead_distance", "gain_min": "gain_min", "gain_max": "gain_max",
    "stopping_fraction": "stopping_fraction",
    "speed_time_constant_s": "speed_time_constant", "turnback": "turnback",
    "turnback_margin_s": "turnback_margin", "turnback_gap_ft": "turnback_gap",
    "turnback_intercept_time_s": "turnback_intercept_time",
    "turnback_brake_fraction": "turnback_brake_fraction",
    "turnback_handback_range_ft": "turnback_handback_range",
    "turnback_turn_margin_s": "turnback_turn_margin",
    "turnback_far_range_ft": "turnback_far_range",
}
#: A key's file unit by the end of its name, and the SI unit it converts to (factor).
KEY_UNITS = {"_ft": ("m", FT), "_fps": ("m/s", FPS), "_fps2": ("m/s2", FPS2),
             "_dps": ("rad/s", DEG), "_deg": ("rad", DEG), "_s": ("s", 1.0)}


def key_unit(key: str) -> tuple[str, float]:
    """(SI unit, factor from the file's unit) of a key, by the end of its name; a name
    with no unit ending is a plain number ("1")."""
    return next((v for end, v in KEY_UNITS.items() if key.endswith(end)), ("1", 1.0))


def _inward(x: float, up: bool) -> float:
    """``x`` rounded to the 6 significant digits a message prints, towards the inside
    of the range (``up`` for a lower bound), so that every value it allows is accepted."""
    if x == 0 or not math.isfinite(x):
        return x
    exp = math.floor(math.log10(abs(x))) - 5
    digits = (math.ceil if up else math.floor)(round(x / 10.0 ** exp, 6))
    return float(f"{digits}e{exp}")


def _guidance_schema() -> dict:
    specs = {p.name: p for p in PARAMETERS}
    out = {}
    for key, name in GUIDANCE_KEYS.items():
        spec = specs[name]
        if key == "turnback":        # true / false in the file, 1 / 0 for the law
            out[key] = Key(None)
            continue
        _, factor = key_unit(key)      # its unit is the parameter's (tests/test_layout.py)
        out[key] = Key(factor, _inward(spec.minimum / factor, up=True),
                       _inward(spec.maximum / factor, up=False),
                       low_open=not spec.min_inclusive)
    return out


_SCHEMA["guidance"] = _guidance_schema()
_SCHEMA["datalink"] = _link_schema({})
_SCHEMA["navigation"] = _link_schema(NAVIGATION_DEFAULTS)
_TOP = {"name", "simulation", "receiver", "tanker", "wind", "guidance", "rendezvous",
        "datalink", "navigation"}


def schema() -> dict[str, dict[str, Key]]:
    """The scenario file's schema, table -> key -> :class:`Key` (``maneuver`` is the
    table of each ``[[tanker.maneuver]]``), for the modules that build on it; read only."""
    return _SCHEMA


def tables() -> list[str]:
    """The scenario file's top-level tables, sorted (``name`` is its one other key)."""
    return sorted(_TOP - {"name"})


def _unknown(path: str, key: str, allowed) -> ScenarioError:
    close = difflib.get_close_matches(key, list(allowed), n=1, cutoff=0.5)
    hint = f"; did you mean '{close[0]}'?" if close else ""
    return ScenarioError(f"unknown key '{path}{key}'{hint} (allowed: {', '.join(sorted(allowed))})")


def _number(path: str, value, key: Key) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ScenarioError(f"'{path}' = {value!r} must be {key.describe()}")
    v = float(value)
    low_ok = v > key.low if key.low_open else v >= key.low
    if not (math.isfinite(v) and low_ok and v <= key.high):
        raise ScenarioError(f"'{path}' = {value!r} is out of range: must be {key.describe()}")
    return v


def _section(data, path: str, schema: dict) -> dict:
    """Validate one table: unknown keys, required keys, numeric ranges."""
    if not isinstance(data, dict):
        raise ScenarioError(f"'{path.rstrip('.')}' must be a table, not {data!r}")
    for key in data:
        if key not in schema:
            raise _unknown(path, key, schema)
    out = {}
    for name, key in schema.items():
        if name not in data:
            if key.required:
                raise ScenarioError(f"missing key '{path}{name}' ({key.describe()})")
            out[name] = key.default
        elif key.factor is None:
            out[name] = data[name]
        else:
            out[name] = _number(path + name, data[name], key)
    return out


def _float_list(path: str, value, key: Key = Key(1.0, -1e9, 1e9)) -> list[float]:
    if not isinstance(value, (list, tuple)):
        raise ScenarioError(f"'{path}' = {value!r} must be a list of numbers")
    return [_number(f"{path}[{i}]", v, key) for i, v in enumerate(value)]


_WIND_SPEED = Key(FPS, -WIND_MAX_FPS, WIND_MAX_FPS, note=" ft/s (as the uniform wind)")


def _wind_table(sec: dict) -> tuple[list[float], list[float], list[float] | None]:
    """The wind table as the user wrote it (ft, ft/s), checked in the user's keys."""
    bps = _float_list("wind.east_ft", sec["east_ft"], Key(FT, -1e9, 1e9, note=" ft"))
    north = _float_list("wind.north_fps", sec["north_fps"], _WIND_SPEED)
    east = (None if sec["east_fps"] is None
            else _float_list("wind.east_fps", sec["east_fps"], _WIND_SPEED))
    if len(bps) > MAX_POINTS:
        raise ScenarioError(f"'wind.east_ft' has {len(bps)} breakpoints: at most {MAX_POINTS}")
    for key, values in (("wind.north_fps", north), ("wind.east_fps", east)):
        if values is not None and len(values) != len(bps):
            raise ScenarioError(f"'{key}' has {len(values)} entries but 'wind.east_ft' has "
                                f"{len(bps)}: give one speed per breakpoint")
    for i in range(1, len(bps)):
        if not bps[i] > bps[i - 1]:
            raise ScenarioError(
                f"'wind.east_ft[{i}]' = {bps[i]!r} ft is out of order: the breakpoints must "
                f"be strictly increasing, so above 'wind.east_ft[{i - 1}]' = {bps[i - 1]!r} ft")
    return bps, north, east


def check_name(name) -> str:
    if not isinstance(name, str) or not name.strip():
        raise ScenarioError(f"'name' = {name!r} must be a non-empty string")
    for i, ch in enumerate(name):
        # control, format (e.g. bidirectional overrides), line and paragraph separators:
        # the name is echoed to the terminal and into file contents
        if unicodedata.category(ch) in ("Cc", "Cf", "Cs", "Zl", "Zp"):
            raise ScenarioError(f"'name' = {name!r} must not contain control characters "
                                f"(found {ch!r} at position {i})")
    return name


def _aircraft(sec: dict, path: str) -> dict:
    kw = dict(north=sec["north_ft"] * FT, east=sec["east_ft"] * FT,
              heading=sec["heading_deg"] * DEG, airspeed=sec["airspeed_fps"] * FPS,
              turn_rate_max=sec["turn_rate_max_dps"] * DEG,
              accel_max=sec["accel_max_fps2"] * FPS2,
              airspeed_min=sec["airspeed_min_fps"] * FPS,
              airspeed_max=sec["airspeed_max_fps"] * FPS,
              turn_rate_tau=sec["turn_rate_lag_s"], accel_tau=sec["accel_lag_s"])
    if not kw["airspeed_min"] < kw["airspeed_max"]:
        raise ScenarioError(f"'{path}airspeed_min_fps' = {sec['airspeed_min_fps']!r} must be "
                            f"below '{path}airspeed_max_fps' = {sec['airspeed_max_fps']!r}")
    if not kw["airspeed_min"] <= kw["airspeed"] <= kw["airspeed_max"]:
        raise ScenarioError(
            f"'{path}airspeed_fps' = {sec['airspeed_fps']!r} is out of range: must be in "
            f"[{sec['airspeed_min_fps']:g}, {sec['airspeed_max_fps']:g}] "
            f"(the aircraft's airspeed limits)")
    return kw


def _link(data, name: str) -> LinkParams:
    """A [datalink] or [navigation] table as the link model's SI parameters."""
    sec = _section(data, f"{name}.", _SCHEMA[name])
    seed = sec.pop("seed")      # an FMI Integer: not a float
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= SEED_MAX:
        raise ScenarioError(f"'{name}.seed' = {seed!r} is out of range: must be an "
                            f"integer in [0, {SEED_MAX}]")
    # keys not given take the model's defaults as they are (not through the file unit)
    kw = {LINK_KEYS[k][0]: sec[k] * LINK_KEYS[k][1] for k in data if k in LINK_KEYS}
    try:
        if name == "navigation":
            return LinkParams.navigation(seed=seed, **kw)
        return LinkParams(seed=seed, **kw)
    except ValueError as exc:       # not reached: the ranges above are the model's
        raise ScenarioError(f"'{name}': {exc}") from None


@dataclass
class Scenario:
    """A validated scenario: the SI case plus what only the file form carries."""

    case: Case
    plant: str
    receiver_altitude_ft: float
    tanker_altitude_ft: float
    source: dict


def parse(data: dict, default_name: str = "scenario", base_dir: Path | None = None) -> Scenario:
    """Validate a scenario given as the dict TOML parsing produced; an aircraft's
    ``fmu.file`` is relative to ``base_dir`` (the scenario file's folder; default: the
    current folder)."""
    for key in data:
        if key not in _TOP:
            raise _unknown("", key, _TOP)
    name = check_name(data.get("name", default_name))
    sim = _section(data.get("simulation", {}), "simulation.", _SCHEMA["simulation"])
    if sim["plant"] not in PLANTS:
        raise ScenarioError(f"'simulation.plant' = {sim['plant']!r} is not allowed: "
                            f"must be one of {', '.join(PLANTS)}")
    if "receiver" not in data:
        raise ScenarioError("missing table [receiver]")
    if "tanker" not in data:
        raise ScenarioError("missing table [tanker]")
    rec = _section(data["receiver"], "receiver.", _SCHEMA["receiver"])
    tnk = _section(data["tanker"], "tanker.", _SCHEMA["tanker"])
    own_fmus = {who: _own_fmu(sec.pop("fmu"), who, data[who], base_dir)
                for who, sec in (("receiver", rec), ("tanker", tnk))}
    maneuvers = tnk.pop("maneuver")
    if maneuvers is None:
        maneuvers = []
    if not isinstance(maneuvers, list):
        raise ScenarioError(f"'tanker.maneuver' = {maneuvers!r} must be an array of tables "
                            f"([[tanker.maneuver]]; leave it out for no maneuver)")
    segments = []
    for i, m in enumerate(maneuvers):
        sec = _section(m, f"tanker.maneuver[{i}].", _SCHEMA["maneuver"])
        segments.append(Segment(sec["start_s"], sec["duration_s"],
                                sec["turn_rate_dps"] * DEG, sec["accel_fps2"] * FPS2))
    try:
        plan = FlightPlan(segments)
    except ValueError as exc:
        raise ScenarioError(f"'tanker.maneuver': {exc}") from None

    wind_sec = _section(data.get("wind", {}), "wind.", _SCHEMA["wind"])
    bps, north, east = _wind_table(wind_sec)
    try:
        wind = WindProfile([b * FT for b in bps], [v * FPS for v in north],
                           None if east is None else [v * FPS for v in east],
                           wind_sec["uniform_north_fps"] * FPS,
                           wind_sec["uniform_east_fps"] * FPS)
    except ValueError as exc:
        raise ScenarioError(f"'wind': {exc}") from None

    g_sec = _section(data.get("guidance", {}), "guidance.", _SCHEMA["guidance"])
    if g_sec["turnback"] is not None:
        if not isinstance(g_sec["turnback"], bool):
            raise ScenarioError(f"'guidance.turnback' = {g_sec['turnback']!r} must be true "
                                f"or false (turn back instead of waiting ahead of the tanker)")
        g_sec["turnback"] = float(g_sec["turnback"])
    g_kw = {GUIDANCE_KEYS[k]: v * (_SCHEMA["guidance"][k].factor or 1.0)
            for k, v in g_sec.items() if v is not None}
    try:
        guidance = GuidanceParams(**g_kw)
    except ValueError as exc:
        raise ScenarioError(f"'guidance': {exc}") from None

    links = {name: _link(data[name], name) for name in ("datalink", "navigation")
             if name in data}
    rdv = _section(data.get("rendezvous", {}), "rendezvous.", _SCHEMA["rendezvous"])
    if "altitude_ft" not in data["receiver"]:
        # as in practice: the receiver 1,000 ft below the tanker unless told otherwise
        rec["altitude_ft"] = tnk["altitude_ft"] - 1000.0
        if rec["altitude_ft"] < ALTITUDE_FT.low:
            raise ScenarioError(
                f"'receiver.altitude_ft' not given: its default, 'tanker.altitude_ft' - 1000 "
                f"= {rec['altitude_ft']:g} ft, is out of range: must be "
                f"{ALTITUDE_FT.describe()}; give 'receiver.altitude_ft'")
    case = Case(receiver=_aircraft(rec, "receiver."), tanker=_aircraft(tnk, "tanker."),
                flight_plan=plan, wind=wind, guidance=guidance, step=sim["step_s"],
                stop_time=sim["stop_time_s"], closure_threshold=rdv["closure_fps"] * FPS,
                hold_time=rdv["hold_s"], range_max=rdv["range_max_ft"] * FT, name=name,
                plant=sim["plant"], receiver_altitude=rec["altitude_ft"] * FT,
                tanker_altitude=tnk["altitude_ft"] * FT,
                receiver_fmu=own_fmus["receiver"], tanker_fmu=own_fmus["tanker"],
                datalink=links.get("datalink"), navigation=links.get("navigation"))
    return Scenario(case, sim["plant"], rec["altitude_ft"], tnk["altitude_ft"], data)


def _own_fmu(section, who: str, given: dict, base_dir: Path | None):
    """The checked ``[who.fmu]`` table (:mod:`cosim.aircraft_fmu`), or None."""
    if section is None:
        return None
    from .aircraft_fmu import PortMapError, check
    try:
        return check(section, f"{who}.fmu", base_dir or Path.cwd(), set(given))
    except PortMapError as exc:
        raise ScenarioError(str(exc)) from None


def resolve_file(path_or_name: str | Path, folder: Path, what: str, error) -> Path:
    """The ``what`` file a user named: a path, or the bare name of one shipped in
    ``folder``. A file at the path wins; then a shipped file of that name, so that a
    folder named like a shipped one (an output folder ``fig2``, say) does not hide it;
    then anything else at the path, for :func:`read_toml` to say what it is."""
    p = Path(path_or_name)
    if p.is_file():
        return p
    shipped = folder / f"{p.name.removesuffix('.toml')}.toml"
    if p.name == str(path_or_name) and shipped.is_file():
        return shipped
    if p.exists():
        return p
    if shipped.is_file():
        return shipped
    names = sorted(f.stem for f in folder.glob("*.toml"))
    close = difflib.get_close_matches(p.stem, names, n=1)
    hint = f"; did you mean '{close[0]}'?" if close else ""
    raise error(f"{what} '{path_or_name}' not found: not a file and not a shipped "
                f"{what}{hint} (shipped: {', '.join(names)})")


def resolve(path_or_name: str | Path) -> Path:
    """A scenario path, or the name of a shipped scenario (``fig2``, ``table2_square``)."""
    return resolve_file(path_or_name, SCENARIO_DIR, "scenario", ScenarioError)


def load(path_or_name: str | Path) -> Scenario:
    """Read and validate a scenario file (or a shipped scenario by name)."""
    path = resolve(path_or_name)
    return parse(read_toml(path, "scenario", ScenarioError), default_name=path.stem,
                 base_dir=path.parent)


def read_toml(path: Path, what: str, error=ScenarioError) -> dict:
    """The TOML file ``path`` (a ``what`` file) as a dict; anything that keeps it from
    being read (a folder, unreadable, not UTF-8, not TOML, nested too deep) raises
    ``error`` with one line saying so.  A UTF-8 byte-order mark at the start is
    skipped."""
    if path.is_dir():
        raise error(f"{path}: is a folder, not a {what} file (give a .toml file)")
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise error(f"{path}: cannot read the {what} file: {exc.strerror or exc}") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise error(f"{path}: not a UTF-8 text file (byte {exc.object[exc.start]:#04x} at "
                    f"offset {exc.start}); save the {what} as UTF-8 TOML") from None
    text = text.removeprefix("\ufeff")     # a byte-order mark, as some editors write
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{path}: not valid TOML: {exc}") from None
    except RecursionError:
        raise error(f"{path}: not valid TOML: arrays or tables nested too deeply "
                    f"(a {what} needs at most a few levels)") from None


def shipped() -> list[str]:
    """Names of the scenarios shipped in cosim/scenarios/."""
    return sorted(f.stem for f in SCENARIO_DIR.glob("*.toml"))
