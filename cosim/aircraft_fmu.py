"""Bring your own aircraft FMU: the aircraft ports of the rendezvous system and the
check of a user's FMU against them.

The system talks to an aircraft through fixed ports (PointMassAircraft.fmu's and
JSBSimAircraft.fmu's variable names): the commands and the wind in, the state out,
and the start state as parameters.  A scenario's ``[receiver.fmu]`` or
``[tanker.fmu]`` replaces that aircraft's FMU with any FMI 2.0 co-simulation FMU, with a
map from these ports to the FMU's own variable names (a port left out maps to the
variable of its own name) and further parameters passed through by name.
:func:`check` reads the FMU's model description and refuses, naming the port, the
variable and what was expected (with the closest names), a missing variable, a wrong
causality, a non-Real variable or another unit than the port's.
"""

from __future__ import annotations

import difflib
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

from .report import PLANT_UNITS


class PortMapError(ValueError):
    """A user's aircraft FMU does not fit the aircraft ports; the message names the
    scenario key, the port, the variable and what is expected."""


#: port -> (SI unit, what it carries) of the aircraft's inputs (the system writes them).
INPUT_PORTS = {
    "heading_rate_cmd": ("rad/s", "heading-rate command (+ = clockwise)"),
    "acceleration_cmd": ("m/s2", "longitudinal acceleration command"),
    "wind_north": ("m/s", "wind north component at the aircraft"),
    "wind_east": ("m/s", "wind east component at the aircraft"),
}
_OUTPUT_TEXT = {
    "north": "north position", "east": "east position",
    "v_north": "ground velocity north", "v_east": "ground velocity east",
    "heading": "heading, clockwise from north", "airspeed": "true airspeed",
    "turn_rate": "heading rate (+ = clockwise)",
}
#: port -> (SI unit, what it carries) of the aircraft's outputs (the system reads them).
OUTPUT_PORTS = {name: (PLANT_UNITS[name], text) for name, text in _OUTPUT_TEXT.items()}
#: port -> (SI unit, the scenario key whose value it gets) of the start state: required.
START_PORTS = {
    "initial_north": ("m", "north_ft"), "initial_east": ("m", "east_ft"),
    "initial_heading": ("rad", "heading_deg"), "initial_airspeed": ("m/s", "airspeed_fps"),
}
#: port -> (SI unit, scenario key) of parameters the FMU may take: set when the FMU has
#: the port (mapped, or a variable of the port's name); a scenario that gives the key
#: for an FMU without the port is refused.
OPTIONAL_PORTS = {
    "initial_altitude": ("m", "altitude_ft"),
    "turn_rate_max": ("rad/s", "turn_rate_max_dps"), "accel_max": ("m/s2", "accel_max_fps2"),
    "airspeed_min": ("m/s", "airspeed_min_fps"), "airspeed_max": ("m/s", "airspeed_max_fps"),
    "turn_rate_tau": ("s", "turn_rate_lag_s"), "accel_tau": ("s", "accel_lag_s"),
}
#: Optional ports whose scenario key an FMU without the port may ignore, as the point
#: mass ignores the altitude.
IGNORABLE_PORTS = ("initial_altitude",)
PARAMETER_PORTS = {**START_PORTS, **OPTIONAL_PORTS}
PORTS = (*INPUT_PORTS, *OUTPUT_PORTS, *PARAMETER_PORTS)
#: Aircraft keyword argument (cosim.case.Case.receiver) behind each parameter port.
_KWARG = {"initial_north": "north", "initial_east": "east", "initial_heading": "heading",
          "initial_airspeed": "airspeed", "turn_rate_max": "turn_rate_max",
          "accel_max": "accel_max", "airspeed_min": "airspeed_min",
          "airspeed_max": "airspeed_max", "turn_rate_tau": "turn_rate_tau",
          "accel_tau": "accel_tau"}


@dataclass(frozen=True)
class AircraftFmu:
    """A checked user aircraft FMU: its file, the variable behind every port it has,
    and the parameters passed through (FMU variable -> value, in its units)."""

    file: Path
    ports: dict = field(default_factory=dict)        #: port -> FMU variable
    parameters: dict = field(default_factory=dict)   #: FMU variable -> value

    def variable(self, port: str) -> str:
        return self.ports.get(port, port)

    def start_parameters(self, kw: dict, altitude: float, wind: tuple) -> dict:
        """The FMU's parameter values for aircraft keyword arguments ``kw`` (SI):
        the start-state and optional ports it has, the passed-through parameters,
        and the wind inputs' values at initialization (``wind``: north, east, m/s,
        at the start position, as the 6-DOF plant gets for its trim)."""
        out = {}
        for port in PARAMETER_PORTS:
            if port in self.ports:
                value = altitude if port == "initial_altitude" else kw[_KWARG[port]]
                out[self.ports[port]] = value
        out[self.ports["wind_north"]], out[self.ports["wind_east"]] = wind
        out.update(self.parameters)
        return out


def _closest(name: str, names) -> str:
    close = difflib.get_close_matches(name, list(names), n=3, cutoff=0.5)
    return f"; closest: {', '.join(repr(c) for c in close)}" if close else ""


def _unit(v) -> str | None:
    if getattr(v, "unit", None):
        return v.unit
    dt = getattr(v, "declaredType", None)
    return getattr(dt, "unit", None) if dt is not None else None


def read_description(file: Path, key: str):
    """The model description of the FMU ``file`` (named by scenario ``key``), checked to
    be an FMI 2.0 co-simulation FMU."""
    from fmpy import read_model_description

    if not file.is_file():
        raise PortMapError(f"'{key}' = '{file}': no such FMU file")
    try:
        with zipfile.ZipFile(file) as z:
            text = z.read("modelDescription.xml")
    except zipfile.BadZipFile:
        raise PortMapError(f"'{key}' = '{file}': not an FMU (not a zip archive)") from None
    except KeyError:
        raise PortMapError(f"'{key}' = '{file}': not an FMU (no modelDescription.xml)") from None
    if b'fmiVersion="2.0"' not in text[:4000]:
        raise PortMapError(f"'{key}' = '{file}': not an FMI 2.0 FMU (only FMI 2.0 "
                           f"co-simulation FMUs can fly an aircraft)")
    try:
        md = read_model_description(str(file))
    except Exception as exc:
        raise PortMapError(f"'{key}' = '{file}': its modelDescription.xml is not valid "
                           f"({' '.join(str(exc).split())})") from None
    if md.coSimulation is None:
        raise PortMapError(f"'{key}' = '{file}': the FMU has no co-simulation interface "
                           f"(model exchange only)")
    return md


def _expect(md_vars: dict, fmu_name: str, key: str, port: str, var: str, explicit: bool,
            causality: tuple, unit: str, what: str) -> None:
    """Check that ``var`` can serve ``port``: exists, causality, Real, unit."""
    where = f"'{key}.ports.{port}' = '{var}'" if explicit else \
        f"port '{port}' (not in '{key}.ports', so variable '{var}')"
    need = f"port '{port}' is the aircraft's {what}: a Real {' or '.join(causality)} in {unit}"
    if var not in md_vars:
        fix = "" if explicit else f"; map it: {port} = \"VARIABLE\" in [{key}.ports]"
        raise PortMapError(f"{where}: {fmu_name} has no variable '{var}'"
                           f"{_closest(var, md_vars)} ({need}){fix}")
    v = md_vars[var]
    if v.causality not in causality:
        raise PortMapError(f"{where}: variable '{var}' of {fmu_name} has causality "
                           f"{v.causality}; {need}")
    if v.type != "Real":
        raise PortMapError(f"{where}: variable '{var}' of {fmu_name} is {v.type}; {need}")
    if _unit(v) != unit:
        raise PortMapError(f"{where}: variable '{var}' of {fmu_name} has unit "
                           f"{_unit(v) or 'none'!r}; {need} (the ports are SI)")


def check(section: dict, key: str, base_dir: Path, given: set) -> AircraftFmu:
    """An :class:`AircraftFmu` from the scenario table ``key`` (``receiver.fmu``):
    ``file`` (relative to ``base_dir``), ``ports`` and ``parameters``.  ``given``: the
    aircraft's scenario keys the file sets (an optional port's key given for an FMU
    without that port is an error).  Raises :class:`PortMapError`."""
    if not isinstance(section, dict):
        raise PortMapError(f"'{key}' = {section!r} must be a table: file = \"FILE.fmu\", "
                           f"optional ports = {{...}} and parameters = {{...}}")
    allowed = ("file", "ports", "parameters")
    for k in section:
        if k not in allowed:
            raise PortMapError(f"unknown key '{key}.{k}'{_closest(k, allowed)} "
                               f"(allowed: {', '.join(allowed)})")
    if not isinstance(section.get("file"), str) or not section["file"]:
        raise PortMapError(f"'{key}.file' must be the path of an FMU (relative to the "
                           f"scenario file), not {section.get('file')!r}")
    file = (Path(base_dir) / section["file"]).resolve()
    ports = section.get("ports", {})
    params = section.get("parameters", {})
    for name, table in (("ports", ports), ("parameters", params)):
        if not isinstance(table, dict):
            raise PortMapError(f"'{key}.{name}' = {table!r} must be a table")
    for port, var in ports.items():
        if port not in PORTS:
            raise PortMapError(f"'{key}.ports.{port}': unknown port '{port}'"
                               f"{_closest(port, PORTS)} (ports: {', '.join(PORTS)})")
        if not isinstance(var, str) or not var:
            raise PortMapError(f"'{key}.ports.{port}' = {var!r} must be the name of a "
                               f"variable of the FMU")
    md = read_description(file, f"{key}.file")
    md_vars = {v.name: v for v in md.modelVariables}
    fmu_name = file.name
    resolved = {}
    required = [(p, ("input",), u, t) for p, (u, t) in INPUT_PORTS.items()] + \
        [(p, ("output",), u, t) for p, (u, t) in OUTPUT_PORTS.items()] + \
        [(p, ("parameter",), u, f"start value from '{k}'") for p, (u, k) in START_PORTS.items()]
    for port, causality, unit, what in required:
        var = ports.get(port, port)
        _expect(md_vars, fmu_name, key, port, var, port in ports, causality, unit, what)
        resolved[port] = var
    aircraft_key = key.rsplit(".", 1)[0]
    for port, (unit, scenario_key) in OPTIONAL_PORTS.items():
        if port in ports or port in md_vars:
            _expect(md_vars, fmu_name, key, port, ports.get(port, port), port in ports,
                    ("parameter",), unit, f"value from '{aircraft_key}.{scenario_key}'")
            resolved[port] = ports.get(port, port)
        elif scenario_key in given and port not in IGNORABLE_PORTS:
            raise PortMapError(
                f"'{aircraft_key}.{scenario_key}' is given but {fmu_name} has no port "
                f"'{port}' for it: map it in [{key}.ports] ({port} = \"VARIABLE\") or "
                f"leave '{aircraft_key}.{scenario_key}' out")
    mapped = {}
    for port, var in resolved.items():
        if var in mapped:
            raise PortMapError(f"'{key}.ports': variable '{var}' of {fmu_name} serves both "
                               f"port '{mapped[var]}' and port '{port}'")
        mapped[var] = port
    for name, value in params.items():
        where = f"'{key}.parameters.{name}'"
        if name not in md_vars:
            raise PortMapError(f"{where}: {fmu_name} has no variable '{name}'"
                               f"{_closest(name, md_vars)}")
        v = md_vars[name]
        if name in mapped:
            raise PortMapError(f"{where}: variable '{name}' of {fmu_name} is port "
                               f"'{mapped[name]}', set from the scenario; leave it out here")
        if v.causality != "parameter" or v.variability == "constant":
            raise PortMapError(f"{where}: variable '{name}' of {fmu_name} has causality "
                               f"{v.causality} and variability {v.variability}; only a "
                               f"parameter can be set")
        ok = {"Real": lambda x: isinstance(x, (int, float)) and not isinstance(x, bool),
              "Integer": lambda x: isinstance(x, int) and not isinstance(x, bool),
              "Boolean": lambda x: isinstance(x, bool),
              "String": lambda x: isinstance(x, str)}.get(v.type, lambda x: False)
        if not ok(value):
            unit = f" in {_unit(v)}" if v.type == "Real" and _unit(v) else ""
            raise PortMapError(f"{where} = {value!r}: variable '{name}' of {fmu_name} is "
                               f"{v.type}; give a {v.type}{unit} (values pass through "
                               f"unconverted, in the FMU's declared units)")
    return AircraftFmu(file, resolved, dict(params))
