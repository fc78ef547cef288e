"""Instantiating and freeing an FMU over and over in one process keeps its memory
bounded: 1,000 cycles (instantiate, set up, initialize, one step, terminate, free) of
the guidance FMU (both builds) and of the point-mass aircraft, in a fresh fmpy process
each.

The first cycles grow the process (about 10 KB per cycle of the guidance FMU over the
first 200: the allocator's pages and the interpreter's free lists and caches filling);
nothing of an instance is kept after it is freed (with ``PYTHONMALLOC=malloc`` under
heaptrack the memory never freed is the same 3.15 MB after 100 and after 600 cycles).
After the warm-up the interpreter's count of allocated blocks grows by less than one
block per cycle (free lists still filling, less and less) and the resident size by
less than a page in 800 cycles."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap

import pytest

CYCLES, WARM_UP = 1000, 200
#: Growth allowed after the warm-up, per cycle: one Python object left behind per
#: cycle (a block) fails, an instance left behind (hundreds of blocks, several KB)
#: fails far more; the free lists' filling (0.2 blocks per cycle, decreasing) passes.
MAX_BLOCKS_PER_CYCLE = 0.5      # memory blocks allocated by the interpreter
MAX_RSS_PER_CYCLE = 1024        # bytes of resident memory (whole pages)

SCRIPT = textwrap.dedent("""
    import gc, json, sys
    from fmpy.fmi2 import FMU2Slave
    from fmpy.fmi3 import FMU3Slave
    unzipped, guid, model = sys.argv[1:4]
    cycles, warm_up, fmi = [int(a) for a in sys.argv[4:7]]
    slave = (FMU2Slave if fmi == 2 else FMU3Slave)(guid=guid, unzipDirectory=unzipped,
                                                   modelIdentifier=model, instanceName="x")

    def rss():
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * 4096

    def cycle():
        slave.instantiate()
        if fmi == 2:
            slave.setupExperiment(startTime=0.0)
            slave.enterInitializationMode()
        else:
            slave.enterInitializationMode(startTime=0.0)
        slave.exitInitializationMode()
        slave.doStep(0.0, 0.0125)
        slave.terminate()
        slave.freeInstance()

    marks = {}
    for n in range(1, cycles + 1):
        cycle()
        if n % 100 == 0:
            gc.collect()
            marks[n] = (sys.getallocatedblocks(), rss())
    print(json.dumps({str(k): v for k, v in marks.items()}))
""")


@pytest.mark.parametrize("name", ["RendezvousGuidance", "PointMassAircraft",
                                  "RendezvousGuidanceFmi3"])
def test_instantiate_free_cycles_keep_memory_bounded(fmus, tmp_path, name):
    fmu = fmus[name]
    script = tmp_path / "cycles.py"
    script.write_text(SCRIPT)
    proc = subprocess.run([sys.executable, str(script), fmu.dir, fmu.md.guid,
                           fmu.md.coSimulation.modelIdentifier, str(CYCLES), str(WARM_UP),
                           fmu.md.fmiVersion[0]],
                          capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    marks = json.loads(proc.stdout.strip().splitlines()[-1])
    (blocks0, rss0), (blocks1, rss1) = marks[str(WARM_UP)], marks[str(CYCLES)]
    after = CYCLES - WARM_UP
    assert (blocks1 - blocks0) / after < MAX_BLOCKS_PER_CYCLE, (blocks0, blocks1)
    assert (rss1 - rss0) / after < MAX_RSS_PER_CYCLE, (rss0, rss1)
