"""Running a campaign: the cases ``cases.csv`` lacks, on a local pool or a Dask cluster.

Each worker process extracts the FMUs once and keeps one master (six FMU instances)
for all its cases: between cases it resets the instances (fmi2Reset) and initialises
them again with the next case's parameters, so nothing is rebuilt or re-extracted per
case.  A worker receives the FMUs as bytes, so cluster workers need the project
installed but not the FMU files.

Every finished case is one row of ``DIR/cases.csv``, appended and flushed as it
arrives; a campaign started again on the same folder runs only the cases without a
row.  A case that fails (invalid scenario, FMU failure, worker process death) is a
row with its ``error``.
"""

from __future__ import annotations

import itertools
import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from .. import system
from ..report import atomic_file
from .campaign import Campaign, CampaignError
from .executor import ExecutorFactory, choose, default_workers  # noqa: F401 (the CLI's)
from .pool import WorkerStartError  # noqa: F401 (the CLI's)
from .runner import fmu_bundle, own_fmu_files
from .store import CasesFile, format_cell, columns, parse_cell


@dataclass
class SweepOutcome:
    rows: dict[int, dict]     #: every row in cases.csv, by case index
    ran: int                  #: cases run this time
    skipped: int              #: cases found done in cases.csv
    interrupted: bool
    wall_time: float
    notes: list[str] = field(default_factory=list)   #: warnings about cases.csv


class OutputError(RuntimeError):
    """A file of the results folder could not be written (disk full, say); the message
    says what is kept and what to do."""


def _unwritable(path: Path, exc: OSError, kept: str) -> OutputError:
    return OutputError(f"cannot write {path}: {exc.strerror or exc}; {kept}: make room "
                       f"(or give another --out) and run the same command again")


def sweep(campaign: Campaign, out_dir: Path, workers: int | None = None,
          scheduler: str | None = None, fmu_dir: Path = system.DEFAULT_FMU_DIR,
          progress: bool = True, max_cases: int | None = None, client=None,
          on_note: Callable[[str], None] | None = None,
          executor: ExecutorFactory | None = None, fmi_version: int = 2) -> SweepOutcome:
    """Run the cases of ``campaign`` that ``out_dir/cases.csv`` lacks.

    ``scheduler`` (a Dask address) or ``client`` runs them on a Dask cluster; else a
    local pool of ``workers`` processes (default one per core); ``executor`` (a
    factory of another :class:`~.executor.Executor`, given the FMUs as bytes) replaces
    both.  ``max_cases`` runs at most that many of the missing cases.  ``on_note``
    gets each warning about the folder's files (what was repaired or left out) before
    any case runs.  ``fmi_version`` (2 or 3): the FMI builds of the FMUs the cases fly
    (the same results)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    header = columns(campaign)
    lock = _lock(out_dir)
    try:
        return _sweep(campaign, out_dir, header, executor or choose(workers, scheduler, client),
                      fmu_dir, progress, max_cases, on_note or (lambda note: None),
                      fmi_version)
    finally:
        lock.close()


def _lock(out_dir: Path):
    """An exclusive lock on ``out_dir``: two sweeps on one folder would run cases twice."""
    import fcntl
    path = out_dir / ".sweep.lock"
    try:
        fh = open(path, "w")
    except OSError as exc:
        raise CampaignError(f"cannot use {path} ({exc.strerror or exc}), the lock that keeps "
                            f"two sweeps off one folder: remove what is there, or use "
                            f"another --out") from None
    try:
        fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        fh.close()
        raise CampaignError(f"another sweep is running on {out_dir}; wait for it or use "
                            f"another --out") from None
    return fh


def _open_folder(campaign, out_dir: Path, header: list, on_note):
    """The results folder made ready for ``campaign``: ``campaign.json`` checked (a
    folder of another campaign is refused) and written if new or changed, ``cases.csv``
    read and repaired.  Returns (the store, its rows of this campaign's cases, the
    notes about what was repaired or left out, each also given to ``on_note``)."""
    meta_path = out_dir / "campaign.json"
    meta = {"campaign": campaign.name, "source": str(campaign.source or ""),
            "fingerprint": campaign.fingerprint(), "cases": campaign.n_cases,
            "columns": header}
    old = None
    if meta_path.exists():
        try:
            old = json.loads(meta_path.read_text(encoding="utf-8"))
            if not isinstance(old, dict):
                raise ValueError("not a JSON object")
        except (OSError, ValueError) as exc:    # UnicodeDecodeError, JSONDecodeError
            raise CampaignError(
                f"{meta_path} is damaged ({exc}); it is not this sweep's: use another "
                f"--out, or delete the file to reuse the folder's cases.csv") from None
        if old.get("fingerprint") != meta["fingerprint"]:
            raise CampaignError(
                f"{out_dir} holds the cases of another campaign ('{old.get('campaign')}', "
                f"other base, seed, [set] or [vary]); use another --out")
    store = CasesFile(out_dir / "cases.csv", header)
    try:
        rows = store.read()
    except OSError as exc:   # writing the repaired file
        raise _unwritable(store.path, exc, "the file is as it was") from None
    notes = list(store.notes)
    beyond = sorted(i for i in rows if not 0 <= i < campaign.n_cases)
    if beyond:   # e.g. samples lowered: kept in the file (raising samples brings them back)
        for i in beyond:
            del rows[i]
        notes.append(f"{store.path} holds {len(beyond)} row(s) of cases beyond this "
                     f"campaign's {campaign.n_cases} (case {beyond[0]}"
                     f"{'' if len(beyond) == 1 else f' to {beyond[-1]}'}; was 'samples' "
                     f"lowered?): kept in the file, left out of this sweep and its report")
    for note in notes:
        on_note(note)
    if old != meta:   # written only when new or changed, and never half-written
        try:
            with atomic_file(meta_path, encoding="utf-8") as fh:
                fh.write(json.dumps(meta, indent=2) + "\n")
        except OSError as exc:
            raise _unwritable(meta_path, exc, "no case was run") from None
    return store, rows, notes


def _sweep(campaign, out_dir, header, executor: ExecutorFactory, fmu_dir, progress,
           max_cases, on_note, fmi: int = 2) -> SweepOutcome:
    store, rows, notes = _open_folder(campaign, out_dir, header, on_note)
    skipped = len(rows)
    todo = campaign.n_cases - skipped
    if max_cases is not None:
        todo = min(todo, max(0, max_cases))
    # the cases are made one at a time as the workers take them (a campaign may have
    # millions); by_index holds those handed out and not yet back
    by_index: dict[int, object] = {}

    def handed_out():
        for spec in itertools.islice(campaign.iter_cases(done=rows), todo):
            by_index[spec.index] = spec
            yield spec
    t0 = time.perf_counter()
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=campaign.n_cases, initial=skipped, unit="case", dynamic_ncols=True,
                   smoothing=0.05, desc=campaign.name)
    counts = {"ok": sum(1 for r in rows.values() if r.get("rendezvous") is True),
              "done": len(rows)}

    def postfix():
        if bar is not None:
            failed = counts["done"] - counts["ok"]
            bar.set_postfix_str(f"rendezvous {counts['ok']}/{counts['done']}, "
                                f"failed {failed}", refresh=False)
    postfix()
    interrupted = False
    ran = 0
    try:
        fh = store.open()
    except OSError as exc:
        raise _unwritable(store.path, exc, "no case was run") from None
    try:
        def on_row(result: dict) -> None:
            nonlocal ran
            spec = by_index.pop(result["case"])
            row = dict(result)
            row.update(spec.inputs)
            row["start_north_of_tanker_ft"] = spec.start_north_ft
            row["start_east_of_tanker_ft"] = spec.start_east_ft
            try:
                store.append(fh, row)
            except OSError as exc:
                raise _unwritable(store.path, exc, f"the {len(rows)} case(s) finished "
                                  f"before are in it") from None
            rows[spec.index] = {k: parse_cell(format_cell(row.get(k))) for k in header}
            ran += 1
            counts["done"] += 1
            counts["ok"] += bool(row.get("rendezvous"))
            if bar is not None:
                postfix()
                bar.update(1)

        if todo:
            bundle = fmu_bundle(fmu_dir, own_fmu_files(campaign.case(0).scenario), fmi)
            executor(bundle).run(handed_out(), on_row)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        fh.close()
        if bar is not None:
            bar.close()
    return SweepOutcome(rows, ran, skipped, interrupted, time.perf_counter() - t0, notes)
