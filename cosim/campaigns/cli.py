"""``rendezvous sweep``: run a campaign locally or on a Dask cluster, then report."""

from __future__ import annotations

import sys
import time
from pathlib import Path

import click

from ..cli_common import (EXIT_FAILED as EXIT_INFRASTRUCTURE, EXIT_INTERRUPTED,
                          EXIT_NOT_MET as EXIT_SOME_FAILED, EXIT_OK as EXIT_ALL_RENDEZVOUS,
                          default_out_dir, fail as _fail, fmi_version_option, fmus_option,
                          prepare_out_dir)


@click.command(short_help="Run a campaign of many cases, locally or on Dask.")
@click.argument("campaign_file", metavar="CAMPAIGN")
@click.option("--workers", type=click.IntRange(min=1),
              help="local worker processes (default: one per core)")
@click.option("--scheduler", metavar="ADDRESS",
              help="run on the Dask cluster whose scheduler is at ADDRESS "
                   "(tcp://HOST:PORT) instead of locally")
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path),
              help="results folder (default results/CAMPAIGN/: the shipped name, or the "
                   "file's name without .toml); a folder that holds some of the "
                   "campaign's cases is resumed")
@fmus_option()
@fmi_version_option()
@click.option("--worst", "n_worst", type=click.IntRange(min=0), default=10, show_default=True,
              help="how many worst cases to list and write as scenario files")
@click.option("--max-cases", type=click.IntRange(min=0),
              help="run at most this many of the missing cases now (the rest on a later run)")
@click.option("--quiet", is_flag=True, help="no progress bar")
def sweep(campaign_file: str, workers: int | None, scheduler: str | None,
          out_dir: Path | None, fmu_dir: Path, fmi_version: int, n_worst: int,
          max_cases: int | None, quiet: bool) -> None:
    """Run every case of CAMPAIGN (a campaign TOML file or a shipped name, such as
    envelope) and write cases.csv, map.png, histograms.png, summary.json and the worst
    cases as scenario files.  Run it again on the same --out to resume.

    Exit status: 0 every case reached rendezvous, 1 the campaign is done but some cases
    did not, 2 invalid campaign or arguments, 3 the FMUs could not be built, the
    scheduler could not be reached or the results could not be written (disk full),
    130 interrupted (finished cases are kept)."""
    from .. import system
    from . import campaign as campaign_mod, report as sweep_report, sweep as sweep_mod
    try:
        camp = campaign_mod.load(campaign_file)
    except campaign_mod.CampaignError as exc:
        _fail(str(exc))
    if scheduler is not None and workers is not None:
        _fail("--workers applies to the local pool; with --scheduler the cluster's workers "
              "run the cases")
    given = out_dir is not None
    out_dir = out_dir or default_out_dir(campaign_file, "campaign")
    prepare_out_dir(out_dir, given)   # before any case: results must be savable
    where = f"Dask scheduler {scheduler}" if scheduler else \
        f"{workers or sweep_mod.default_workers()} local worker process(es)"
    click.echo(f"campaign {camp.name}: {camp.n_cases} cases on {where}; results in {out_dir}/")
    t0 = time.perf_counter()
    try:
        outcome = sweep_mod.sweep(camp, out_dir, workers=workers, scheduler=scheduler,
                                  fmu_dir=fmu_dir, progress=not quiet, max_cases=max_cases,
                                  on_note=lambda note: click.echo(f"warning: {note}", err=True),
                                  fmi_version=fmi_version)
    except (campaign_mod.CampaignError, system.MissingFmu) as exc:
        _fail(str(exc))
    except sweep_mod.OutputError as exc:
        _fail(str(exc), EXIT_INFRASTRUCTURE)
    except OSError as exc:   # the scheduler cannot be reached (timeouts are OSErrors)
        _fail(f"{'scheduler ' + scheduler if scheduler else 'worker pool'}: "
              f"{type(exc).__name__}: {exc}", EXIT_INFRASTRUCTURE)
    except sweep_mod.WorkerStartError as exc:
        _fail(str(exc), EXIT_INFRASTRUCTURE)
    except Exception as exc:   # pragma: no cover - FMU build failure and the like
        from fmus.build import BuildError
        if isinstance(exc, BuildError):
            _fail(f"could not build the FMUs into {fmu_dir}: {exc}", EXIT_INFRASTRUCTURE)
        raise
    wall = time.perf_counter() - t0
    click.echo(f"ran {outcome.ran} case(s) in {wall:.1f} s"
               + (f"; {outcome.skipped} were already in {out_dir / 'cases.csv'}"
                  if outcome.skipped else ""))
    try:
        click.echo(sweep_report.write_report(camp, outcome.rows, out_dir, n_worst))
    except OSError as exc:
        what = exc.strerror or exc
        if exc.filename and exc.strerror:
            what = f"{exc.filename}: {exc.strerror}"
        _fail(f"cannot write the report into {out_dir} ({what}); cases.csv holds the "
              f"{len(outcome.rows)} finished case(s): fix that (free space, a file in the "
              f"way) and run the same command again to write the report", EXIT_INFRASTRUCTURE)
    click.echo(f"  outputs in {out_dir}/: cases.csv, map.png, histograms.png, summary.json"
               + (", worst/" if outcome.rows and n_worst else ""))
    if outcome.interrupted:
        click.echo(f"interrupted: {len(outcome.rows)} of {camp.n_cases} cases are in "
                   f"cases.csv; run the same command again to resume", err=True)
        sys.exit(EXIT_INTERRUPTED)
    if len(outcome.rows) < camp.n_cases:
        click.echo(f"{camp.n_cases - len(outcome.rows)} case(s) not run yet (--max-cases); "
                   f"run the same command again to continue")
    failed = [r for r in outcome.rows.values() if sweep_report.status(r) != "rendezvous"]
    sys.exit(EXIT_SOME_FAILED if failed else EXIT_ALL_RENDEZVOUS)


COMMANDS = (sweep,)
