"""The Python API: load a scenario, fly it on either engine and plant, get the time
series as a numpy structured array and the summary as a dict.

A thin layer over :mod:`cosim.scenario` (loading and validation), :mod:`cosim.engines`
(the ``fmi`` and ``reference`` engines) and :mod:`cosim.report` (the summary); the
``rendezvous run`` command flies its case through :func:`simulate`, so the command
line and a script give the same results.

The time series follow FMPy's convention (what ``fmpy.simulate_fmu`` returns): a
structured array with a ``time`` field and one field per recorded
``instance.variable``, in SI units as the FMUs declare them (:attr:`Run.units`), so
``fmpy.util.plot_result`` and ``fmpy.util.write_csv`` take it as it is.
"""

from __future__ import annotations

import csv
import dataclasses
import math
import numbers
from collections.abc import Mapping
from functools import cached_property
from pathlib import Path

import numpy as np

from guidance_fmu import interface

from . import engines, report, scenario as scenario_mod
from .case import Case, Result
from .scenario import Scenario, ScenarioError

__all__ = ["COUPLINGS", "Run", "ScenarioError", "load", "own_fmus", "run", "simulate",
           "to_array", "units", "read_cases"]

#: Master couplings of the ``fmi`` engine (see :mod:`cosim.master`).
COUPLINGS = ("jacobi", "gauss-seidel")
#: Recorded variables the FMUs declare Integer (kept as ``int32``, as FMPy does).
INTEGER_VARIABLES = ("mode",)


def load(scenario) -> Scenario:
    """A validated :class:`~cosim.scenario.Scenario` from a file path, a shipped
    scenario's name (``"fig2"``, ``"table2_square"``), or a dict in the file's form
    (keys in the note's units, as in docs/scenarios.md).  An invalid one
    raises :class:`ScenarioError` naming the key, the value and what is allowed.

    Paths inside a dict (an aircraft's ``fmu.file``) are relative to the current
    folder; inside a file, relative to the file."""
    if isinstance(scenario, Scenario):
        return scenario
    if isinstance(scenario, Mapping):
        _check_keys(scenario, "")
        return scenario_mod.parse(dict(scenario))
    if isinstance(scenario, (str, Path)):
        return scenario_mod.load(scenario)
    raise TypeError(f"scenario = {scenario!r}: give a file path, a shipped scenario's name "
                    f"or a dict")


def _check_keys(value, where: str) -> None:
    """Every key of a scenario dict (and of the tables and arrays of tables in it) is
    a string, as in a file; TypeError naming the first one that is not."""
    if isinstance(value, Mapping):
        for key, item in value.items():
            if not isinstance(key, str):
                inside = f" in '{where.rstrip('.')}'" if where else ""
                raise TypeError(f"scenario key {key!r}{inside} is not a string: the keys are "
                                f"the scenario file's names, such as 'receiver' or "
                                f"'north_ft'")
            _check_keys(item, f"{where}{key}.")
    elif isinstance(value, (list, tuple)):
        for i, item in enumerate(value):
            _check_keys(item, f"{where.rstrip('.')}[{i}].")


def _check_record_every(record_every) -> None:
    """``record_every`` must be a positive integer: TypeError or ValueError naming it."""
    if isinstance(record_every, bool) or not isinstance(record_every, numbers.Integral):
        raise TypeError(f"record_every = {record_every!r} must be a positive integer (keep "
                        f"every n-th communication point; 1 keeps all)")
    if record_every < 1:
        raise ValueError(f"record_every = {record_every!r} is out of range: must be an "
                         f"integer >= 1 (keep every n-th communication point; 1 keeps all)")


def _check_fmi_version(fmi_version) -> None:
    """``fmi_version`` must be one the master runs: TypeError or ValueError naming it."""
    from .slave import VERSIONS
    allowed = " or ".join(map(str, VERSIONS))
    if isinstance(fmi_version, bool) or not isinstance(fmi_version, numbers.Integral):
        raise TypeError(f"fmi_version = {fmi_version!r} must be an integer: {allowed} (the "
                        f"FMI version of the FMUs the fmi engine flies)")
    if fmi_version not in VERSIONS:
        raise ValueError(f"fmi_version = {fmi_version!r} is out of range: must be {allowed} "
                         f"(the FMI version of the FMUs the fmi engine flies)")


def own_fmus(case: Case) -> list[str]:
    """The scenario keys of ``case``'s own aircraft FMUs (``"receiver.fmu"``,
    ``"tanker.fmu"``; :mod:`cosim.aircraft_fmu`): the aircraft only the ``fmi`` engine
    flies, whatever the plant."""
    return [f"{who}.fmu" for who in ("receiver", "tanker") if getattr(case, f"{who}_fmu")]


def simulate(case: Case, engine: str = "fmi", coupling: str = "jacobi",
             fmu_dir: str | Path = "fmus", build: bool = True, progress=None,
             on_master=None, record_every: int = 1, fmi_version: int = 2) -> Result:
    """Fly ``case`` (SI, its plant as given) on ``engine``; the raw
    :class:`~cosim.case.Result` with SI columns (what :func:`run` wraps).

    ``coupling``: ``jacobi`` or ``gauss-seidel`` (the fmi engine's master);
    ``build``: build the FMUs into ``fmu_dir`` first if any is missing or stale;
    ``progress(t, range_m)`` about once per simulated second; ``on_master(master)``
    as soon as the fmi engine's master exists; ``record_every``: keep every n-th
    communication point (a positive integer; the last one is always kept);
    ``fmi_version``: 2 or 3, the FMI version of the FMUs the fmi engine flies (the
    FMI 3.0 builds run under fmpy's FMI 3.0 API, with the same results)."""
    _check_record_every(record_every)
    _check_fmi_version(fmi_version)
    if coupling not in COUPLINGS:
        raise ValueError(f"coupling = {coupling!r}; allowed: {', '.join(map(repr, COUPLINGS))}")
    if engine not in engines.ENGINES:
        raise ValueError(f"engine = {engine!r}; allowed: {', '.join(map(repr, engines.ENGINES))}")
    own = own_fmus(case)
    if engine == "reference" and own:
        raise ScenarioError(f"engine 'reference' flies the project's own models in-process "
                            f"and cannot fly an aircraft FMU ('{own[0]}'); use engine 'fmi'")
    order = None
    if coupling == "gauss-seidel":
        from .system import GAUSS_SEIDEL_ORDER as order
    return engines.simulate_with(case, engine, Path(fmu_dir), order=order, progress=progress,
                                 on_master=on_master, build=build,
                                 record_every=int(record_every), fmi=int(fmi_version))


def run(scenario, engine: str = "fmi", plant: str | None = None, coupling: str = "jacobi",
        fmu_dir: str | Path = "fmus", build: bool = True, progress=None,
        record_every: int = 1, fmi_version: int = 2) -> "Run":
    """Load ``scenario`` (see :func:`load`) and fly it to rendezvous or its stop time.

    ``engine``: ``fmi`` (the FMUs under the fmpy master) or ``reference`` (the same
    models in-process); ``plant``: ``point-mass`` or ``jsbsim`` for both aircraft
    (default: the scenario's); the other arguments as in :func:`simulate`.  An FMU
    failure does not raise: the :class:`Run` holds what was recorded and its
    ``error``."""
    _check_record_every(record_every)
    _check_fmi_version(fmi_version)
    sc = load(scenario)
    if plant is not None and plant not in scenario_mod.PLANTS:
        raise ValueError(f"plant = {plant!r}; allowed: {', '.join(map(repr, scenario_mod.PLANTS))}")
    case = dataclasses.replace(sc.case, plant=plant or sc.plant)
    result = simulate(case, engine, coupling, fmu_dir, build, progress,
                      record_every=record_every, fmi_version=fmi_version)
    return Run(sc, case, engine, result)


def _si_units() -> dict:
    out = {name: unit for name, unit, _ in interface.OUTPUTS}
    out.update(report.PLANT_UNITS)
    out.update({name: "" for name in INTEGER_VARIABLES}, time="s")
    return out


_SI_UNITS = _si_units()


def units(names) -> dict:
    """``name -> SI unit`` of recorded names (``time``, ``instance.variable``), as the
    FMUs declare it (``""`` for the integer ``mode``, ``"1"`` non-dimensional)."""
    return {n: _SI_UNITS.get(n.rsplit(".", 1)[-1], "") for n in names}


def to_array(columns: dict) -> np.ndarray:
    """Recorded columns (``name -> list``, ``time`` first) as a structured array in
    FMPy's convention: float64 fields, ``int32`` for Integer variables."""
    names = list(columns)
    if "time" in columns:
        names.remove("time")
        names.insert(0, "time")
    dtype = [(n, np.int32 if n.rsplit(".", 1)[-1] in INTEGER_VARIABLES else np.float64)
             for n in names]
    k = len(columns[names[0]]) if names else 0
    out = np.empty(k, dtype=dtype)
    for n in names:
        out[n] = columns[n]
    return out


@dataclasses.dataclass
class Run:
    """One flown scenario: what went in, the raw result, and views of it."""

    scenario: Scenario     #: the validated scenario
    case: Case             #: the case flown (SI; ``case.plant`` the plant used)
    engine: str            #: ``fmi`` or ``reference``
    result: Result         #: the raw result: SI columns as lists, end state, timing

    @property
    def plant(self) -> str:
        return self.case.plant

    @property
    def rendezvous(self) -> bool:
        return self.result.rendezvous

    @property
    def error(self) -> str | None:
        """Why the run stopped early (an FMU failure, Ctrl-C), or None."""
        return self.result.error

    @cached_property
    def series(self) -> np.ndarray:
        """The time series: a numpy structured array, ``time`` and one field per
        recorded ``instance.variable``, SI (see :attr:`units`)."""
        return to_array(self.result.columns)

    @property
    def units(self) -> dict:
        """``field -> SI unit`` of :attr:`series`."""
        return units(self.result.columns)

    @cached_property
    def summary(self) -> dict:
        """summary.json's fields as a plain dict, in the note's units (``time_s``,
        ``final_distance_ft``, ...; see docs/command-line.md)."""
        return report.run_summary(self.case.name, self.plant, self.result)

    def save(self, out_dir: str | Path) -> Path:
        """Write ``results.csv`` (the note's units) and ``summary.json`` into
        ``out_dir`` as ``rendezvous run`` does; returns the folder."""
        out_dir = Path(out_dir)
        out_dir.mkdir(parents=True, exist_ok=True)
        report.write_csv(out_dir / "results.csv", self.result.columns)
        report.write_summary(out_dir / "summary.json", self.summary)
        return out_dir



# --- campaign results ------------------------------------------------------------------
def _cell(text: str):
    """A cases.csv cell as written by the sweep: '' (none), true/false, int, float, text."""
    if text == "":
        return None
    if text in ("true", "false"):
        return text == "true"
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def _column_dtype(values: list):
    present = [v for v in values if v is not None]
    if present and all(isinstance(v, bool) for v in present):
        return np.bool_, False
    if present and all(isinstance(v, int) and not isinstance(v, bool) for v in present):
        return (np.int64, 0) if len(present) == len(values) else (np.float64, math.nan)
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in present):
        return np.float64, math.nan
    width = max((len(str(v)) for v in present), default=1)
    return f"U{max(width, 1)}", ""


def _is_cases_header(header: list[str]) -> bool:
    """``case`` first, then (after the varied keys and the start) every summary field
    in order, as the sweep writes its header."""
    fields = list(report.SUMMARY_FIELDS)
    if not header or header[0] != "case" or len(set(header)) != len(header):
        return False
    try:
        i = header.index(fields[0])
    except ValueError:
        return False
    return header[i:i + len(fields)] == fields


def read_cases(path: str | Path) -> np.ndarray:
    """A campaign's results, one record per case, read from a sweep folder (or its
    ``cases.csv``): a numpy structured array with the file's columns (``case``, the
    varied keys, the start, the summary fields, ``cpu_time_s``, ``worker``), sorted by
    case.  Numbers are float64 (an empty cell: NaN), integers int64, ``rendezvous``
    bool, text (``error``, ``worker``) str; a torn last line is left out.  A file that
    is not a cases file (not UTF-8 CSV, or without the header's ``case`` column and
    summary fields) raises ValueError."""
    path = Path(path)
    if path.is_dir():
        path = path / "cases.csv"
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no cases file (run rendezvous sweep first)")
    not_cases = f"path = '{path}': not a cases file (a sweep's cases.csv"
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise ValueError(f"{not_cases} is UTF-8 text; byte {exc.object[exc.start]:#04x} at "
                         f"offset {exc.start} is not)") from None
    if text and not text.endswith("\n"):
        text = text[: text.rfind("\n") + 1]   # a line being written, or torn
    try:
        rows = list(csv.reader(text.splitlines()))
    except csv.Error as exc:
        raise ValueError(f"{not_cases} is CSV: {exc})") from None
    if not rows:
        return np.empty(0, dtype=[("case", np.int64)])
    header, body = rows[0], [r for r in rows[1:] if len(r) == len(rows[0])]
    if not _is_cases_header(header):
        shown = ",".join(header)
        shown = shown if len(shown) <= 60 else shown[:57] + "..."
        raise ValueError(f"{not_cases} starts with the header 'case,...' and holds the "
                         f"summary fields {', '.join(report.SUMMARY_FIELDS[:3])}, ...; its "
                         f"first line is {shown!r})")
    cells = [[_cell(c) for c in r] for r in body]
    if "case" in header:
        i = header.index("case")
        cells.sort(key=lambda r: r[i])
    fields, fills = [], []
    for j, name in enumerate(header):
        dtype, fill = _column_dtype([r[j] for r in cells])
        fields.append((name, dtype))
        fills.append(fill)
    out = np.empty(len(cells), dtype=fields)
    for j, (name, _) in enumerate(fields):
        out[name] = [fills[j] if r[j] is None else r[j] for r in cells]
    return out
