"""fmus/scratch.py: temporary folders and files removed once their owners are gone."""

import fcntl
import os
import subprocess
import sys
import time

from fmus import scratch

PREFIX = "rendezvous-test-"
# a child that holds a folder (joins it, or makes one) and prints its path
JOIN = ("import sys, time; from fmus import scratch; "
        "h = scratch.Folder.join(sys.argv[1]); print(h.path, flush=True); time.sleep(600)")
MAKE = ("import sys, time; from fmus import scratch; "
        "h = scratch.Folder(sys.argv[1], sys.argv[2]); print(h.path, flush=True); "
        "time.sleep(600)")


def _dead_pid() -> int:
    p = subprocess.Popen(["true"])
    p.wait()
    return p.pid


def _child(code, *args):
    proc = subprocess.Popen([sys.executable, "-c", code, *map(str, args)],
                            stdout=subprocess.PIPE, text=True)
    return proc, proc.stdout.readline().strip()


def _waits_for_a_lock(pid: int) -> bool:
    with open("/proc/locks") as f:     # a waiter: "1: -> FLOCK ADVISORY READ <pid> ..."
        return any(line.split()[1:2] == ["->"] and line.split()[5:6] == [str(pid)]
                   for line in f)


def _end(proc):
    proc.kill()
    proc.wait()
    proc.stdout.close()


def test_a_folder_made_by_a_live_process_is_kept_and_removed_once_it_is_killed(tmp_path):
    proc, path = _child(MAKE, PREFIX, tmp_path)
    try:
        assert os.path.basename(path).startswith(f"{PREFIX}{proc.pid}-")
        assert scratch.remove_stale(PREFIX, tmp_path) == []
        assert os.path.isdir(path)
    finally:
        _end(proc)                                   # SIGKILL: no cleanup ran
    assert os.path.isdir(path)
    assert scratch.remove_stale(PREFIX, tmp_path) == [path]
    assert not os.path.exists(path)


def test_a_folder_held_by_a_live_process_is_kept_though_its_maker_is_dead(tmp_path):
    d = tmp_path / f"{PREFIX}{_dead_pid()}-x"
    (d / "w1").mkdir(parents=True)
    proc, path = _child(JOIN, d)
    try:
        assert path == str(d)
        assert scratch.remove_stale(PREFIX, tmp_path) == []
        assert d.is_dir()
    finally:
        _end(proc)
    assert scratch.remove_stale(PREFIX, tmp_path) == [str(d)]
    assert not d.exists()


def test_a_shared_folder_is_removed_by_the_last_holder_to_leave(tmp_path):
    own = scratch.Folder(PREFIX, tmp_path)          # the maker, as a sweep's parent
    proc, path = _child(JOIN, own.path)              # a worker
    try:
        assert path == own.path
        assert not own.leave()                       # the worker still holds it
        assert os.path.isdir(own.path)
        other = scratch.Folder.join(own.path)        # held again by this process
        assert other is not None
    finally:
        _end(proc)
    assert other.leave()                             # the last one out removes it
    assert not os.path.exists(own.path)
    assert scratch.Folder.join(own.path) is None     # gone: nothing to join


def test_a_folder_removed_while_a_process_waits_to_join_it_is_not_joined(tmp_path):
    d = tmp_path / f"{PREFIX}{_dead_pid()}-x"
    d.mkdir()
    fd = os.open(d, os.O_RDONLY)
    fcntl.flock(fd, fcntl.LOCK_EX)                   # as remove_stale holds it
    proc = subprocess.Popen([sys.executable, "-c", JOIN.replace("print(h.path", "print(h"),
                             str(d)], stdout=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 60             # until the child waits for the lock
        while not _waits_for_a_lock(proc.pid):
            assert time.monotonic() < deadline and proc.poll() is None
            time.sleep(0.02)
        os.rmdir(d)
        os.close(fd)
        assert proc.stdout.readline().strip() == "None"
    finally:
        _end(proc)


def test_old_style_leftovers_of_earlier_versions(tmp_path):
    old = time.time() - scratch.OLD_STYLE_AGE_S - 60
    aged = tmp_path / f"{PREFIX}k2j4_x9a"            # no pid, no lock: a day old
    young = tmp_path / f"{PREFIX}young"
    aged_file = tmp_path / f"{PREFIX}abc.partial"
    for p in (aged, young):
        p.mkdir()
    aged_file.write_text("half")
    for p in (aged, aged_file):
        os.utime(p, (old, old))
    locked = tmp_path / f"{PREFIX}locked"            # an earlier sweep's lock file
    unlocked = tmp_path / f"{PREFIX}unlocked"
    for p in (locked, unlocked):
        p.mkdir()
        (p / ".owner.lock").write_text("")
    code = ("import fcntl, sys, time; f = open(sys.argv[1]); "
            "fcntl.flock(f, fcntl.LOCK_SH); print('held', flush=True); time.sleep(600)")
    proc, said = _child(code, locked / ".owner.lock")
    try:
        assert said == "held"
        removed = scratch.remove_stale(PREFIX, tmp_path)
    finally:
        _end(proc)
    assert sorted(removed) == sorted(map(str, (aged, aged_file, unlocked)))
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([young.name, locked.name])


def test_partial_files_of_dead_processes_are_removed_and_live_ones_kept(tmp_path):
    final = tmp_path / "A.fmu"
    stale = tmp_path / f".A.fmu.{_dead_pid()}-x1.partial"
    alive = tmp_path / f".A.fmu.{os.getppid()}-x2.partial"
    stale.write_text("half")
    alive.write_text("half")
    mine = scratch.partial_file(final)
    assert mine.name.startswith(f".A.fmu.{os.getpid()}-") and mine.name.endswith(".partial")
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([alive.name, mine.name])
    assert scratch.remove_stale(".A.fmu.", tmp_path) == []     # ours and a live one
