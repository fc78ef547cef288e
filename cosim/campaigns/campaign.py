"""Campaign files: a base scenario and the keys a sweep varies, expanded into cases.

A campaign is TOML::

    name = "envelope"
    base = "fig2"            # a shipped scenario name, or a scenario file (relative
                             # to the campaign file)
    seed = 7                 # the same file gives the same cases
    samples = 250            # random draws per grid point

    [set]                    # fixed values, applied to the base before any draw
    "simulation.stop_time_s" = 5000.0

    [vary]                   # one distribution per key
    "receiver.heading_deg" = { uniform = [0.0, 360.0] }
    "guidance.kappa" = { normal = [1.0, 0.2], low = 0.1 }
    "tanker.maneuver[0].turn_rate_dps" = { grid = [-1.0, 1.0] }
    "receiver.airspeed_fps" = { choice = [600.0, 700.0, 800.0] }

A key is a dotted path into the scenario file (``receiver.north_ft``,
``tanker.maneuver[0].turn_rate_dps``, ``wind.north_fps[2]``), or one of the derived
keys in :data:`DERIVED` (the receiver's start in polar coordinates around the tanker,
a scale factor on every wind speed).  Every key carries its unit in its name.

The cases are the Cartesian product of the ``grid`` keys, each grid point drawn
``samples`` times for the random keys.  Case ``i`` is grid point ``i % n_grid`` of
sample ``i // n_grid``, and each random key of case ``i`` draws from its own stream
seeded by (seed, i, key): the same file gives the same cases, adding a key leaves the
other keys' draws alone, and raising ``samples`` keeps the cases already there.
"""

from __future__ import annotations

import copy
import difflib
import hashlib
import json
import math
import random
import re
import statistics
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator

from plant_models.wind import airstream_table

from .. import scenario as scenario_mod
from ..scenario import ScenarioError
from ..units import FT, NMI

CAMPAIGN_DIR = Path(__file__).parent   #: the shipped campaign files
NMI_FT = NMI / FT                 #: feet per nautical mile

#: derived keys: not scenario keys, but turned into scenario keys for each case
DERIVED = {
    "receiver.range_nmi": "receiver start: distance from the tanker's start, nmi "
                          "(with receiver.bearing_deg; sets receiver.north_ft/east_ft)",
    "receiver.bearing_deg": "receiver start: bearing from the tanker's start, deg "
                            "clockwise from north (with receiver.range_nmi)",
    "wind.scale_nd": "factor on every wind speed of the scenario (wind.north_fps, "
                     "wind.east_fps, wind.uniform_north_fps, wind.uniform_east_fps)",
    # alternating airstreams (plant_models.wind.airstream_table), all four together:
    # they replace the base's wind table (wind.east_ft, wind.north_fps, wind.east_fps)
    "wind.airstream_fps": "alternating north/south airstreams: peak north wind, ft/s "
                          "(with wind.wavelength_ft, wind.phase_deg, wind.shape_nd; "
                          "sets the wind table)",
    "wind.wavelength_ft": "alternating airstreams: one north and one south airstream, ft",
    "wind.phase_deg": "alternating airstreams: a north airstream is centred at east = "
                      "wavelength x phase / 360",
    "wind.shape_nd": "alternating airstreams: 0 triangle wave (shears as wide as the "
                     "airstreams) to 1 near-square wave (thin shears)",
}
#: The east span the alternating airstreams' table covers, ft (constant beyond): the
#: Table 2 and Fig. 2 flights with the tanker turning either way stay inside it.
AIRSTREAM_SPAN_FT = (-300000.0, 400000.0)
_AIRSTREAM = ("wind.airstream_fps", "wind.wavelength_ft", "wind.phase_deg", "wind.shape_nd")
DISTRIBUTIONS = ("uniform", "normal", "choice", "grid")
_TOP = {"name", "base", "seed", "samples", "set", "vary"}


class CampaignError(ValueError):
    """An invalid campaign: the message names the key, the value and what is allowed."""


# --- key paths -----------------------------------------------------------------------
_TOKEN = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)((?:\[\d+\])*)")


def parse_path(key: str) -> list:
    """``"tanker.maneuver[0].turn_rate_dps"`` -> ``["tanker", "maneuver", 0, "turn_rate_dps"]``."""
    if not isinstance(key, str) or not key:
        raise CampaignError(f"key {key!r} must be a non-empty dotted path")
    out: list = []
    for part in key.split("."):
        m = _TOKEN.fullmatch(part)
        if not m:
            raise CampaignError(f"key '{key}': '{part}' is not a name optionally followed "
                                f"by [index]")
        out.append(m.group(1))
        out.extend(int(i) for i in re.findall(r"\[(\d+)\]", m.group(2)))
    return out


def _check_scenario_path(key: str, tokens: list) -> None:
    """Is ``key`` a scenario key (by the scenario schema)?  Raise CampaignError if not."""
    schema = scenario_mod.schema()
    sections = scenario_mod.tables()
    head = tokens[0]
    if head == "name" and len(tokens) == 1:
        return
    if head not in sections or head == "name":
        raise _unknown(key, head, sections + ["name"], "section")
    if len(tokens) < 2 or not isinstance(tokens[1], str):
        raise CampaignError(f"key '{key}' must name a key inside [{head}]")
    table = schema[head]
    name = tokens[1]
    derived = [d.split(".", 1)[1] for d in DERIVED if d.startswith(head + ".")]
    if name not in table:
        raise _unknown(key, name, sorted(table) + derived, f"key in [{head}]")
    rest = tokens[2:]
    if head == "tanker" and name == "maneuver":
        if len(rest) != 2 or not isinstance(rest[0], int) or not isinstance(rest[1], str):
            raise CampaignError(f"key '{key}': write tanker.maneuver[INDEX].KEY")
        if rest[1] not in schema["maneuver"]:
            raise _unknown(key, rest[1], sorted(schema["maneuver"]), "maneuver key")
        return
    if head == "wind" and name in ("east_ft", "north_fps", "east_fps"):
        if len(rest) > 1 or (rest and not isinstance(rest[0], int)):
            raise CampaignError(f"key '{key}': write wind.{name} or wind.{name}[INDEX]")
        return
    if rest:
        raise CampaignError(f"key '{key}': '{name}' is a single value, not a list")


def _unknown(key: str, name: str, allowed, what: str) -> CampaignError:
    close = difflib.get_close_matches(str(name), [str(a) for a in allowed], n=1, cutoff=0.5)
    hint = f"; did you mean '{close[0]}'?" if close else ""
    return CampaignError(f"key '{key}': unknown {what} '{name}'{hint} "
                         f"(allowed: {', '.join(str(a) for a in allowed)})")


def check_key(key: str) -> list:
    """Validate a campaign key (scenario path or derived key); returns its tokens."""
    tokens = parse_path(key)
    if key in DERIVED:
        return tokens
    _check_scenario_path(key, tokens)
    return tokens


def set_path(data: dict, key: str, value) -> None:
    """Set ``key`` (a scenario path) in the scenario dict ``data``, creating missing
    tables; list elements must already exist in the base."""
    tokens = parse_path(key)
    node = data
    for i, tok in enumerate(tokens[:-1]):
        nxt = tokens[i + 1]
        if isinstance(tok, int):
            if not isinstance(node, list) or tok >= len(node):
                where = ".".join(str(t) for t in tokens[:i])
                n = len(node) if isinstance(node, list) else 0
                raise CampaignError(f"key '{key}': the base scenario has {n} element(s) "
                                    f"in '{where}', so index {tok} does not exist")
            node = node[tok]
        else:
            if tok not in node:
                if isinstance(nxt, int):
                    raise CampaignError(f"key '{key}': the base scenario has no "
                                        f"'{tok}' list to index")
                node[tok] = {}
            node = node[tok]
    last = tokens[-1]
    if isinstance(last, int):
        if not isinstance(node, list) or last >= len(node):
            raise CampaignError(f"key '{key}': index {last} is beyond the base scenario's "
                                f"list of {len(node) if isinstance(node, list) else 0}")
        node[last] = value
    else:
        node[last] = value


# --- distributions -------------------------------------------------------------------
def _num(key: str, what: str, v) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise CampaignError(f"'vary.\"{key}\"': {what} = {v!r} must be a finite number")
    return float(v)


@dataclass(frozen=True)
class Distribution:
    """One varied key: ``kind`` in DISTRIBUTIONS and its parameters."""

    key: str
    kind: str
    values: tuple = ()           #: choice/grid values
    weights: tuple | None = None  #: choice weights
    a: float = 0.0               #: uniform low / normal mean
    b: float = 0.0               #: uniform high / normal standard deviation
    low: float = -math.inf       #: normal truncation
    high: float = math.inf

    @staticmethod
    def from_spec(key: str, spec) -> "Distribution":
        where = f"vary.\"{key}\""
        if not isinstance(spec, dict):
            raise CampaignError(f"'{where}' = {spec!r} must be a table with one of "
                                f"{', '.join(DISTRIBUTIONS)}, e.g. {{ uniform = [0.0, 1.0] }}")
        kinds = [k for k in spec if k in DISTRIBUTIONS]
        extra = [k for k in spec if k not in DISTRIBUTIONS + ("weights", "low", "high")]
        if extra:
            raise _unknown(where, extra[0], list(DISTRIBUTIONS) + ["weights", "low", "high"],
                           "distribution field")
        if len(kinds) != 1:
            raise CampaignError(f"'{where}' must give exactly one of "
                                f"{', '.join(DISTRIBUTIONS)}; it gives {kinds or 'none'}")
        kind = kinds[0]
        arg = spec[kind]
        allowed = {"uniform": set(), "normal": {"low", "high"}, "choice": {"weights"},
                   "grid": set()}[kind]
        for k in spec:
            if k != kind and k not in allowed:
                raise CampaignError(f"'{where}': '{k}' does not apply to {kind} "
                                    f"(allowed with {kind}: {', '.join(sorted(allowed)) or 'nothing'})")
        if kind in ("uniform", "normal"):
            if not isinstance(arg, list) or len(arg) != 2:
                form = "[low, high]" if kind == "uniform" else "[mean, standard_deviation]"
                raise CampaignError(f"'{where}': {kind} = {arg!r} must be {form}")
            a, b = _num(key, kind, arg[0]), _num(key, kind, arg[1])
            if kind == "uniform":
                if not a <= b:
                    raise CampaignError(f"'{where}': uniform = {arg!r}: low must not exceed high")
                return Distribution(key, kind, a=a, b=b)
            if b < 0:
                raise CampaignError(f"'{where}': normal = {arg!r}: the standard deviation "
                                    f"must be >= 0")
            low = _num(key, "low", spec["low"]) if "low" in spec else -math.inf
            high = _num(key, "high", spec["high"]) if "high" in spec else math.inf
            if not low < high:
                raise CampaignError(f"'{where}': low = {low!r} must be below high = {high!r}")
            if b == 0 and not low <= a <= high:
                raise CampaignError(f"'{where}': mean {a!r} is outside [low, high]")
            return Distribution(key, kind, a=a, b=b, low=low, high=high)
        if not isinstance(arg, list) or not arg:
            raise CampaignError(f"'{where}': {kind} = {arg!r} must be a non-empty list of values")
        weights = None
        if "weights" in spec:
            w = spec["weights"]
            if not isinstance(w, list) or len(w) != len(arg):
                raise CampaignError(f"'{where}': weights = {w!r} must be a list of "
                                    f"{len(arg)} numbers, one per choice")
            weights = tuple(_num(key, "weights", x) for x in w)
            if any(x < 0 for x in weights) or sum(weights) <= 0:
                raise CampaignError(f"'{where}': weights = {w!r} must be >= 0 with a "
                                    f"positive sum")
        return Distribution(key, kind, values=tuple(arg), weights=weights)

    @property
    def random(self) -> bool:
        return self.kind != "grid"

    def draw(self, rng: random.Random):
        if self.kind == "uniform":
            return self.a + (self.b - self.a) * rng.random()
        if self.kind == "normal":
            if self.b == 0:
                return self.a
            nd = statistics.NormalDist(self.a, self.b)
            lo = nd.cdf(self.low) if math.isfinite(self.low) else 0.0
            hi = nd.cdf(self.high) if math.isfinite(self.high) else 1.0
            if not hi > lo:
                raise CampaignError(f"'vary.\"{self.key}\"': [low, high] holds no "
                                    f"probability of normal({self.a}, {self.b})")
            u = lo + (hi - lo) * rng.random()
            u = min(max(u, 1e-300), 1.0 - 1e-16)
            return min(max(nd.inv_cdf(u), self.low), self.high)
        if self.kind == "choice":
            return rng.choices(self.values, weights=self.weights)[0]
        raise AssertionError("grid values are not drawn")


# --- campaign --------------------------------------------------------------------------
@dataclass
class CaseSpec:
    """One case: its index, the values of the varied keys and the scenario dict."""

    index: int
    inputs: dict               #: varied key -> value, in campaign order
    scenario: dict             #: a complete scenario file dict
    start_north_ft: float = math.nan   #: receiver start relative to the tanker
    start_east_ft: float = math.nan


@dataclass
class Campaign:
    name: str
    base_name: str                      #: as written in the file
    base: dict                          #: the base scenario dict
    seed: int
    samples: int
    fixed: dict = field(default_factory=dict)          #: [set]: key -> value
    vary: list[Distribution] = field(default_factory=list)
    source: Path | None = None
    #: the base scenario's folder: an aircraft's ``fmu.file`` is relative to it
    base_dir: Path | None = None

    @property
    def grid(self) -> list[Distribution]:
        return [d for d in self.vary if d.kind == "grid"]

    @property
    def n_grid(self) -> int:
        return math.prod(len(d.values) for d in self.grid)

    @property
    def n_cases(self) -> int:
        return self.samples * self.n_grid

    @property
    def keys(self) -> list[str]:
        return [d.key for d in self.vary]

    def fingerprint(self) -> str:
        """Hash of everything that defines the cases except ``samples``: a results
        folder with another fingerprint holds another campaign's cases."""
        text = json.dumps({"base": self.base, "seed": self.seed, "set": self.fixed,
                           "vary": [[d.key, d.kind, list(d.values), d.weights, d.a, d.b,
                                     repr(d.low), repr(d.high)] for d in self.vary]},
                          sort_keys=True, default=repr)
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def case(self, index: int) -> CaseSpec:
        if not 0 <= index < self.n_cases:
            raise IndexError(index)
        g = index % self.n_grid   # grid point; index // n_grid is the sample
        grid_values = {}
        for d, v in zip(self.grid, _grid_point(self.grid, g)):
            grid_values[d.key] = v
        inputs = {}
        for d in self.vary:
            if d.kind == "grid":
                inputs[d.key] = grid_values[d.key]
            else:
                inputs[d.key] = d.draw(random.Random(f"{self.seed}/{index}/{d.key}"))
        data = copy.deepcopy(self.base)
        _absolute_fmu_files(data, self.base_dir)
        values = dict(self.fixed)
        values.update(inputs)
        north, east = apply(data, values)
        data["name"] = f"{self.name} case {index}"
        return CaseSpec(index, inputs, data, north, east)

    def iter_cases(self, done=()) -> Iterator[CaseSpec]:
        """The cases in index order, each made only when asked for (a campaign may
        have millions); ``done``: indices to leave out (the cases already run)."""
        for i in range(self.n_cases):
            if i not in done:
                yield self.case(i)

    def cases(self) -> list[CaseSpec]:
        return list(self.iter_cases())


def _absolute_fmu_files(data: dict, base_dir: Path | None) -> None:
    """An own aircraft FMU's ``fmu.file`` (relative to the base scenario's folder) made
    absolute in a case's scenario dict, so the case reads the same file wherever it runs
    (a worker's folder, a worst case written out for ``rendezvous run``)."""
    for who in ("receiver", "tanker"):
        table = data.get(who, {}).get("fmu") if isinstance(data.get(who), dict) else None
        if isinstance(table, dict) and isinstance(table.get("file"), str):
            table["file"] = str((Path(base_dir or ".") / table["file"]).resolve())


def _grid_point(grid: list[Distribution], g: int) -> tuple:
    """The values of grid point ``g`` (last key fastest)."""
    out = []
    for d in reversed(grid):
        g, r = divmod(g, len(d.values))
        out.append(d.values[r])
    return tuple(reversed(out))


def apply(data: dict, values: dict) -> tuple[float, float]:
    """Set campaign ``values`` (scenario paths and derived keys) in the scenario dict;
    returns the receiver's start relative to the tanker (north_ft, east_ft)."""
    for key, v in values.items():
        if key not in DERIVED:
            set_path(data, key, v)
    rng = values.get("receiver.range_nmi")
    brg = values.get("receiver.bearing_deg")
    if (rng is None) != (brg is None):
        raise CampaignError("receiver.range_nmi and receiver.bearing_deg go together: "
                            "give both (in [set] or [vary])")
    tanker = data.get("tanker", {})
    if rng is not None:
        _derived_number("receiver.range_nmi", rng)
        b = math.radians(_derived_number("receiver.bearing_deg", brg))
        rec = data.setdefault("receiver", {})
        rec["north_ft"] = float(tanker.get("north_ft", 0.0)) + rng * NMI_FT * math.cos(b)
        rec["east_ft"] = float(tanker.get("east_ft", 0.0)) + rng * NMI_FT * math.sin(b)
    given = [k for k in _AIRSTREAM if k in values]
    if given:
        if len(given) != len(_AIRSTREAM):
            missing = [k for k in _AIRSTREAM if k not in values]
            raise CampaignError(f"{', '.join(_AIRSTREAM)} go together: "
                                f"give also {', '.join(missing)} (in [set] or [vary])")
        args = [float(_derived_number(k, values[k])) for k in _AIRSTREAM]
        try:
            bps, north = airstream_table(*args, *AIRSTREAM_SPAN_FT)
        except ValueError as exc:
            raise CampaignError(f"alternating airstreams ({', '.join(_AIRSTREAM)}): "
                                f"{exc}") from None
        wind = data.setdefault("wind", {})
        wind.pop("east_fps", None)
        wind["east_ft"], wind["north_fps"] = bps, north
    scale = values.get("wind.scale_nd")
    if scale is not None:
        _derived_number("wind.scale_nd", scale)
        wind = data.get("wind", {})
        for k in ("north_fps", "east_fps"):
            if isinstance(wind.get(k), list):
                wind[k] = [v * scale if isinstance(v, (int, float)) else v for v in wind[k]]
        for k in ("uniform_north_fps", "uniform_east_fps"):
            if isinstance(wind.get(k), (int, float)) and not isinstance(wind.get(k), bool):
                wind[k] = wind[k] * scale
    rec = data.get("receiver", {})
    try:
        north = float(rec["north_ft"]) - float(tanker.get("north_ft", 0.0))
        east = float(rec["east_ft"]) - float(tanker.get("east_ft", 0.0))
    except (KeyError, TypeError, ValueError):
        north = east = math.nan
    return north, east


def _derived_number(key: str, v):
    """``v``, the value of the derived key ``key``, unchanged if it is a number."""
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise CampaignError(f"'{key}' = {v!r} must be a number")
    return v


def resolve(path_or_name: str | Path) -> Path:
    """A campaign file, or the name of a shipped campaign (``envelope``)."""
    return scenario_mod.resolve_file(path_or_name, CAMPAIGN_DIR, "campaign", CampaignError)


def load(path_or_name: str | Path) -> Campaign:
    path = resolve(path_or_name)
    data = scenario_mod.read_toml(path, "campaign", CampaignError)
    return parse(data, path.parent, default_name=path.stem, source=path)


def _flatten(table: dict, where: str, leaf) -> dict:
    """Dotted keys from a table whose keys may be quoted (``"a.b"``) or nested
    (``a.b = ...`` in TOML makes a nested table); ``leaf(value)`` tells when to stop."""
    out = {}

    def walk(node, prefix):
        for k, v in node.items():
            key = f"{prefix}.{k}" if prefix else k
            if isinstance(v, dict) and not leaf(v):
                walk(v, key)
            else:
                out[key] = v
    if not isinstance(table, dict):
        raise CampaignError(f"'{where}' must be a table of dotted keys")
    walk(table, "")
    return out


def parse(data: dict, base_dir: Path = Path("."), default_name: str = "campaign",
          source: Path | None = None) -> Campaign:
    """Validate a campaign dict; the base scenario is resolved against ``base_dir``."""
    for k in data:
        if k not in _TOP:
            raise _unknown("", k, sorted(_TOP), "top-level key")
    try:   # as a scenario's name: echoed to the terminal and written into files
        name = scenario_mod.check_name(data.get("name", default_name))
    except ScenarioError as exc:
        raise CampaignError(str(exc)) from None
    if "base" not in data:
        raise CampaignError("missing key 'base' (a scenario file or shipped scenario name)")
    base_name = data["base"]
    if not isinstance(base_name, str):
        raise CampaignError(f"'base' = {base_name!r} must be a scenario file or name")
    candidate = Path(base_name) if Path(base_name).is_absolute() else Path(base_dir) / base_name
    try:
        base_path = scenario_mod.resolve(candidate if candidate.is_file() else base_name)
        base = scenario_mod.read_toml(base_path, "scenario")
        scenario_mod.parse(base, default_name=base_path.stem, base_dir=base_path.parent)
    except (ScenarioError, tomllib.TOMLDecodeError) as exc:
        raise CampaignError(f"'base' = {base_name!r}: {exc}") from None
    seed = data.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int):
        raise CampaignError(f"'seed' = {seed!r} must be an integer")
    samples = data.get("samples", 1)
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
        raise CampaignError(f"'samples' = {samples!r} must be an integer >= 1")
    fixed = _flatten(data.get("set", {}), "set", leaf=lambda v: False)
    for key in fixed:
        check_key(key)
    specs = _flatten(data.get("vary", {}), "vary",
                     leaf=lambda v: not v or any(not isinstance(x, dict) for x in v.values()))
    vary = []
    for key, spec in specs.items():
        check_key(key)
        if key in fixed:
            raise CampaignError(f"key '{key}' is both in [set] and [vary]")
        vary.append(Distribution.from_spec(key, spec))
    camp = Campaign(name, base_name, base, seed, samples, fixed, vary, source,
                    base_path.parent)
    if not any(d.random for d in vary) and samples != 1:
        raise CampaignError(f"'samples' = {samples}: no random key is varied, so each grid "
                            f"point would repeat the same case; use samples = 1")
    camp.case(0)   # structural errors (a list index the base lacks) are campaign errors
    return camp
