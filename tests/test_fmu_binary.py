"""The FMUs' own binary as the build makes it (fmus/binary.py): the C compiler it
uses, what it says without one, the run-time configuration it writes."""

from __future__ import annotations

import subprocess
import sys

import pytest

from fmus import binary


def test_without_a_c_compiler_the_build_says_what_to_install(monkeypatch, tmp_path):
    monkeypatch.delenv("CC", raising=False)
    monkeypatch.setattr(binary.shutil, "which", lambda name: None)
    with pytest.raises(binary.CompilerMissing) as exc:
        binary.compile_fmi2(tmp_path)
    text = str(exc.value)
    assert "needs a C compiler" in text and "none of cc, gcc, clang is on PATH" in text
    assert "apt-get install gcc" in text and "set CC" in text
    assert list(tmp_path.iterdir()) == []


def test_rendezvous_build_without_a_compiler_exits_2_with_one_line(tmp_path):
    """The command line, with CC naming no program: exit 2, the reason, nothing built."""
    import os

    env = dict(os.environ, CC="no-such-compiler-here")
    proc = subprocess.run([sys.executable, "-m", "cosim.cli", "build", "--out", str(tmp_path / "f"),
                           "WindField"], capture_output=True, text=True, env=env, timeout=300)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert "CC=no-such-compiler-here is not an executable on PATH" in proc.stderr
    assert "Traceback" not in proc.stderr
    assert not list((tmp_path / "f").glob("*.fmu"))


def test_the_binary_links_no_python_and_exports_the_fmi_functions(tmp_path):
    so = binary.compile_fmi2(tmp_path)
    needed = subprocess.run(["readelf", "-d", str(so)], capture_output=True, text=True).stdout
    assert "libpython" not in needed
    symbols = subprocess.run(["nm", "-D", "--defined-only", str(so)], capture_output=True,
                             text=True).stdout.split()
    exported = {s for s in symbols if s.startswith("fmi2")}
    for name in ("fmi2Instantiate", "fmi2DoStep", "fmi2GetFMUstate", "fmi2FreeFMUstate",
                 "fmi2DeSerializeFMUstate", "fmi2GetRealStatus", "fmi2SetDebugLogging"):
        assert name in exported
    assert not [s for s in symbols if s.startswith(("rt_", "py"))]   # nothing else leaks


def test_the_runtime_configuration_names_this_python():
    text = binary.runtime_config("{guid}", "some_fmu")
    values = dict(line.split("=", 1) for line in text.splitlines()
                  if line and not line.startswith("#") and "=" in line)
    assert values["guid"] == "{guid}" and values["module"] == "some_fmu"
    assert values["python_executable"] == sys.executable
    assert values["python_version"] == f"{sys.version_info.major}.{sys.version_info.minor}"
    assert values["python_library"] == binary.python_library()
