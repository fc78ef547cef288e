"""Compiled code is used only when it is ours (fmus/trusted.py): a damaged cached library
is compiled again, never mapped; a folder another user made first (in a sticky temporary
folder every user can write, as /tmp) is refused or avoided, its library never loaded."""

from __future__ import annotations

import os
import shutil
import stat
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

import pytest

from cosim import stepper_library
from fmus import binary, trusted

#: the user the tests plant folders as
OTHER_UID = 65534


def _damage(path: Path, how: str) -> None:
    size = path.stat().st_size
    if how == "truncated":          # its ELF header is whole: mapped, it gave SIGBUS
        os.truncate(path, 8000)
    elif how == "zeroed":
        path.write_bytes(bytes(size))
    else:                           # another library in its place
        src = path.parent / "other.c"
        src.write_text("int rendezvous_other_library;\n")
        subprocess.run([binary.find_compiler(), "-shared", "-fPIC", "-o", str(path), str(src)],
                       check=True)
        src.unlink()


def _env(tmp_path: Path, **extra) -> dict:
    env = dict(os.environ, XDG_CACHE_HOME=str(tmp_path / "cache"),
               TMPDIR=str(tmp_path / "tmp"))
    env.pop(stepper_library.LOOP_ENV, None)
    env.pop("CC", None)
    env.update(extra)
    (tmp_path / "tmp").mkdir(exist_ok=True)
    return env


_PREPARE = "from cosim import stepper_library; print(stepper_library.prepare())"


def _prepare(env: dict) -> subprocess.CompletedProcess:
    """``stepper_library.prepare()`` (the library loaded as a run loads it) in a new process."""
    return subprocess.run([sys.executable, "-c", _PREPARE], capture_output=True, text=True,
                          env=env, timeout=300)


@pytest.mark.parametrize("how", ["truncated", "zeroed", "another library"])
def test_a_damaged_cached_step_loop_is_compiled_again_before_it_is_loaded(tmp_path, how):
    env = _env(tmp_path)
    first = _prepare(env)
    lib = tmp_path / "cache" / "rendezvous-fmi" / stepper_library.library_name()
    assert first.returncode == 0 and first.stdout == f"C, {lib}\n", first.stderr
    good = lib.read_bytes()
    _damage(lib, how)
    assert lib.read_bytes() != good
    again = _prepare(env)
    assert again.returncode == 0, (again.returncode, again.stderr)   # -7: SIGBUS
    assert again.stdout == f"C, {lib}\n"
    assert lib.read_bytes() == good and trusted.verified(lib)


def test_rendezvous_build_with_damaged_caches_ships_a_whole_binary_and_loads_the_loop(
        tmp_path):
    """The cached FMU binary zeroed, the step loop truncated: the build compiles both
    again, the FMU carries the whole binary (it carried the zeroed one), the step loop
    loads (exit 135 after "built 1 FMU(s)")."""
    env = _env(tmp_path)
    build_cache = tmp_path / "tmp" / f"rendezvous_fmu_binary_{os.getuid()}"
    fmu_binary = binary.compile_fmi2(trusted.private_folder(build_cache))
    loop = stepper_library.compile_library(tmp_path / "cache" / "rendezvous-fmi")
    good = fmu_binary.read_bytes()
    _damage(fmu_binary, "zeroed")
    _damage(loop, "truncated")
    proc = subprocess.run([sys.executable, "-m", "cosim.cli", "build", "--out",
                           str(tmp_path / "f"), "WindField"], capture_output=True, text=True,
                          env=env, timeout=300)
    assert proc.returncode == 0, (proc.returncode, proc.stdout, proc.stderr)
    assert f"master's step loop: C, {loop}\n" in proc.stdout and trusted.verified(loop)
    with zipfile.ZipFile(tmp_path / "f" / "WindField.fmu") as z:
        assert z.read(f"binaries/{binary.PLATFORM}/WindField.so") == good


# ------------------------------------------------------------------ private folders
def test_a_private_folder_is_made_0700_and_an_open_one_of_ours_is_closed(tmp_path):
    made = trusted.private_folder(tmp_path / "a" / "b")
    assert stat.S_IMODE(made.stat().st_mode) == 0o700
    opened = tmp_path / "open"
    opened.mkdir()
    opened.chmod(0o777)
    trusted.private_folder(opened)
    assert stat.S_IMODE(opened.stat().st_mode) == 0o700


def test_a_symbolic_link_or_a_file_is_refused_as_a_folder_for_code(tmp_path):
    (tmp_path / "real").mkdir(mode=0o700)
    (tmp_path / "link").symlink_to(tmp_path / "real")
    with pytest.raises(trusted.UnsafeFolder, match=r"link for compiled code: it is a "
                                                   r"symbolic link, not a folder of your "
                                                   r"own; set X"):
        trusted.private_folder(tmp_path / "link", "set X")
    (tmp_path / "file").write_text("")
    with pytest.raises(trusted.UnsafeFolder, match="it is not a folder"):
        trusted.private_folder(tmp_path / "file")


def test_a_folder_in_a_parent_anyone_can_rename_it_in_is_refused(tmp_path):
    parent = tmp_path / "open"
    parent.mkdir()
    parent.chmod(0o777)             # writable by all, not sticky
    with pytest.raises(trusted.UnsafeFolder, match="writable by every user and not sticky"):
        trusted.private_folder(parent / "code")
    parent.chmod(0o1777)            # as /tmp: accepted
    assert trusted.private_folder(parent / "code") == parent / "code"


@pytest.mark.parametrize("who", ["library", "record"])
def test_a_library_or_record_others_can_write_is_compiled_again(tmp_path, who):
    lib = stepper_library.compile_library(tmp_path)
    good = lib.read_bytes()
    target = lib if who == "library" else trusted.record_path(lib)
    target.chmod(0o666)
    assert not trusted.verified(lib)
    assert stepper_library.compile_library(tmp_path).read_bytes() == good and trusted.verified(lib)


# ------------------------------------------------------- folders planted by another user
def _as_other(*cmd: str) -> subprocess.CompletedProcess:
    return subprocess.run(["setpriv", f"--reuid={OTHER_UID}", f"--regid={OTHER_UID}",
                           "--clear-groups", *cmd], capture_output=True, text=True)


@pytest.fixture
def shared_tmp():
    """A sticky folder every user can write (mode 1777, as /tmp), made for the test, and
    the planted library: its constructor writes ``marker`` when it is loaded."""
    if os.geteuid() != 0 or not shutil.which("setpriv"):
        pytest.skip("planting a folder as another user needs root and setpriv")
    for base in (tempfile.gettempdir(), "/tmp"):
        shared = Path(tempfile.mkdtemp(prefix="rendezvous-shared-", dir=base))
        shared.chmod(0o1777)
        if _as_other("test", "-w", str(shared)).returncode == 0:
            break
        shutil.rmtree(shared)       # its parents are closed to the other user
    else:
        pytest.fail("no temporary folder the other user can reach")
    marker = shared / "marker"
    src = shared / "planted.c"
    src.write_text('#include <stdio.h>\n__attribute__((constructor)) static void run(void)\n'
                   f'{{ FILE *f = fopen("{marker}", "w"); if (f) fclose(f); }}\n')
    planted = shared / "planted.so"
    subprocess.run([binary.find_compiler(), "-shared", "-fPIC", "-o", str(planted), str(src)],
                   check=True)
    # the marker proves a load: loading the planted library writes it
    subprocess.run([sys.executable, "-c", f"import ctypes; ctypes.CDLL({str(planted)!r})"],
                   check=True)
    assert marker.exists()
    marker.unlink()
    try:
        yield shared, planted, marker
    finally:
        shutil.rmtree(shared)


def _plant(folder: Path, planted: Path, name: str) -> None:
    """``folder`` made by the other user, holding ``planted`` as ``name`` with a record
    of its true SHA-256 (a record alone proves nothing)."""
    res = _as_other("sh", "-c", 'mkdir -p "$1" && cp "$2" "$1/$3" && cd "$1" && '
                    'sha256sum "$3" > "$3.sha256"', "sh", str(folder), str(planted), name)
    assert res.returncode == 0, res.stderr
    assert folder.stat().st_uid == OTHER_UID


def test_rendezvous_build_refuses_a_compile_folder_planted_by_another_user(tmp_path,
                                                                          shared_tmp):
    shared, planted, marker = shared_tmp
    folder = shared / f"rendezvous_fmu_binary_{os.getuid()}"
    _plant(folder, planted, f"fmi2_python_{binary._digest(binary.FMI2_SOURCES)}.so")
    env = _env(tmp_path, TMPDIR=str(shared))
    proc = subprocess.run([sys.executable, "-m", "cosim.cli", "build", "--out",
                           str(tmp_path / "f"), "WindField"], capture_output=True, text=True,
                          env=env, timeout=300)
    assert proc.returncode == 2, (proc.stdout, proc.stderr)
    assert "Traceback" not in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
    assert (f"refusing to use {folder} for compiled code: it belongs to user id "
            f"{OTHER_UID}") in proc.stderr
    assert "set TMPDIR to a folder of your own" in proc.stderr
    assert not (tmp_path / "f").exists() or not list((tmp_path / "f").glob("*.fmu"))
    assert not marker.exists()


@pytest.mark.parametrize("planted_in", ["cache", "temp", "both"])
def test_the_step_loop_never_loads_a_library_planted_by_another_user(tmp_path, shared_tmp,
                                                                     planted_in):
    """Planted in the cache folder: the loop is compiled into this user's private temp
    folder instead.  Planted in the temp folder (the cache unusable, or planted too): the
    master uses its Python loop and says why."""
    shared, planted, marker = shared_tmp
    cache = shared / "cache"
    fallback = shared / f"rendezvous-fmi-{os.getuid()}"
    if planted_in in ("cache", "both"):
        _plant(cache / "rendezvous-fmi", planted, stepper_library.library_name())
    else:
        cache.write_text("")        # a file: the cache folder cannot be made
    if planted_in in ("temp", "both"):
        _plant(fallback, planted, stepper_library.library_name())
    env = _env(tmp_path, TMPDIR=str(shared), XDG_CACHE_HOME=str(cache))
    proc = _prepare(env)
    assert proc.returncode == 0, proc.stderr
    refused = f"belongs to user id {OTHER_UID}"
    if planted_in == "cache":
        assert proc.stdout == f"C, {fallback / stepper_library.library_name()}\n"
        assert stat.S_IMODE(fallback.stat().st_mode) == 0o700
    else:
        said = proc.stdout
        assert said.startswith("Python (the C loop is not available: ")
        assert f"refusing to use {fallback} for compiled code: it {refused}" in said
        if planted_in == "both":
            assert f"refusing to use {cache / 'rendezvous-fmi'} for compiled code" in said
    assert not marker.exists()
