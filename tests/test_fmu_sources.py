"""The FMUs' ``sources/`` folder is valid FMI sources: fmpy's compile step
(``fmpy.build.build_platform_binary``, behind ``fmpy compile``; CMake and a C
compiler) builds the binary from it, and the FMU with that binary gives the same
outputs, to the bit, as with the shipped one."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
from fmpy import read_model_description, simulate_fmu
from fmpy.build import build_platform_binary

from fmu_support import BuiltFmu
from fmus import binary as fmu_binary
from test_native_host import H, INPUTS, _fmpy_run


def _recompiled(unzipped, tmp_path) -> Path:
    """A copy of the unpacked FMU whose binaries folder fmpy compiled from sources/."""
    copy = tmp_path / "recompiled"
    shutil.copytree(unzipped, copy)
    shutil.rmtree(copy / "binaries")
    (tmp_path / "build").mkdir()
    build_platform_binary(copy, build_dir=tmp_path / "build")
    return copy


def test_fmi2_sources_compile_with_fmpy_and_run_the_same(fmus, tmp_path):
    fmu = fmus["WindField"]
    md = read_model_description(fmu.dir)
    (files,) = [s.sourceFiles for s in md.buildConfigurations[0].sourceFileSets]
    assert files == list(fmu_binary.FMI2_SOURCES)
    copy = _recompiled(fmu.dir, tmp_path)
    built = copy / "binaries" / "linux64" / "WindField.so"
    assert built.is_file() and built.read_bytes() != \
        (Path(fmu.dir) / "binaries" / "linux64" / "WindField.so").read_bytes()
    rows = _fmpy_run(BuiltFmu(fmu.path, str(copy)), INPUTS["WindField"], 80, H)
    assert rows == _fmpy_run(fmu, INPUTS["WindField"], 80, H)


def test_fmi3_sources_compile_with_fmpy_and_run_the_same(tmp_path):
    from fmpy import extract

    from fmus.build import build_fmus
    name = "RendezvousGuidanceFmi3"
    (path,) = build_fmus(tmp_path / "fmus", [name])
    unzipped = Path(extract(str(path), unzipdir=str(tmp_path / "unzipped")))
    md = read_model_description(str(unzipped))
    (files,) = [s.sourceFiles for s in md.buildConfigurations[0].sourceFileSets]
    assert files == list(fmu_binary.FMI3_SOURCES)
    copy = _recompiled(unzipped, tmp_path)
    assert (copy / "binaries" / "x86_64-linux" / f"{name}.so").is_file()
    runs = [simulate_fmu(str(d), stop_time=0.5, step_size=H, output_interval=H)
            for d in (unzipped, copy)]
    assert len(runs[0]) == len(runs[1]) > 10
    for field in runs[0].dtype.names:
        assert np.array_equal(runs[0][field], runs[1][field]), field
