"""The whole rendezvous system as one FMU made with fmu-manipulation-toolbox's
``fmucontainer`` (its own C container, not fmpy's).

:func:`configuration` writes what ``fmucontainer`` reads: a folder with one copy of an
FMU per instance, named after it (``receiver.fmu``, ``wind_receiver.fmu``, ...), and a
JSON description of the container: the instances, the system's connections
(:func:`cosim.system.connections`), every scenario value as a start value, and one
output per recorded variable, named ``instance_variable`` (``receiver_north``,
``guidance_range``, ...: the container names its own internal copies of the connected
values ``instance.variable``).  :func:`build` makes the container with the toolbox's
Python API.  Then::

    fmpy simulate fig2_system.fmu --step-size 0.0125 --output-interval 0.0125

The container steps the instances in parallel (Jacobi) at the scenario's step, as
:class:`cosim.master.Master` does.  It initializes instance by instance in the order of
its links between FMUs and does not read the FMUs' declared dependencies: an instance
it finds in a loop of links (the guidance, both aircraft: each feeds its wind field,
which feeds it back) is initialized without the values it gets from that loop.  So the
aircraft start in calm air and the guidance's first commands are those for inputs not
yet passed on; ``docs/interop.md`` says what that changes against ``rendezvous run``.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

from ..case import Case


def output_name(ref: str) -> str:
    """The container's output for the system's ``instance.variable``."""
    return ref.replace(".", "_", 1)


def _start(value) -> str:
    if isinstance(value, bool):
        return "1" if value else "0"
    if isinstance(value, int):
        return str(value)
    return repr(float(value))


def configuration(case: Case, fmu_dir: Path, folder: Path, name: str = "system") -> Path:
    """Write ``folder``/``name``.json and the instances' FMUs beside it (see the
    module's text); the JSON file's path."""
    from ..system import components, connections
    from .container import exposed_outputs

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    fmus, start = [], []
    for comp in components(case, Path(fmu_dir)):
        shutil.copyfile(comp.fmu, folder / f"{comp.name}.fmu")
        fmus.append(f"{comp.name}.fmu")
        start += [[f"{comp.name}.fmu", key, _start(value)]
                  for key, value in comp.parameters.items()]

    def port(ref):
        inst, var = ref.split(".", 1)
        return [f"{inst}.fmu", var]

    data = {
        "name": f"{name}.fmu",
        "step_size": case.step,
        "auto_link": False, "auto_input": False, "auto_output": False,
        "auto_parameter": False, "auto_local": False,
        "fmu": fmus,
        "link": [port(c.source) + port(c.target) for c in connections(case)],
        "output": [port(ref) + [output_name(ref)] for ref in exposed_outputs()],
        "start": start,
    }
    path = folder / f"{name}.json"
    path.write_text(json.dumps(data, indent=1) + "\n")
    return path


def build(case: Case, fmu_dir: Path, folder: Path, name: str = "system") -> Path:
    """The container ``folder``/``name``.fmu, made by fmu-manipulation-toolbox from
    :func:`configuration` (ImportError if the toolbox is not installed)."""
    from fmu_manipulation_toolbox.assembly import Assembly

    description = configuration(case, fmu_dir, folder, name)
    Assembly(description.name, fmu_directory=Path(folder)).make_fmu()
    return Path(folder) / f"{name}.fmu"
