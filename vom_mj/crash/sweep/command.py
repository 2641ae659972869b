"""`vom sweep`: run_sweep (a sweep's cases on an engine into a safely written table, with
progress) and the click command sweep_command (its options, messages and exit status);
sweep_identity names what makes a sweep's rows, so --resume continues only the same sweep."""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import json
import os
import time
from collections.abc import Callable
from pathlib import Path

import click

from ...report import outputs
from . import warp_engine
from .cases import builds_own_model, takes_auto_steps
from .engines import ENGINES
from .progress import progress as show_progress
from .scenarios import is_builtin
from .spec import Sweep, SweepFileError, load_sweep
from .table import ROW_BYTES, TableWriter, _check_suffix, is_sweep_table, journal_path


def sweep_identity(sweep: Sweep, path: str = "plugin", arithmetic: str = "float64") -> str:
    """What makes a sweep's rows: the parsed sweep (and the sweep file's text), the scenario
    file's text when the scenario is a file, the force path, the arithmetic (float32 for the
    warp engine's MuJoCo Warp worlds, whose rows differ from the others' at that precision)
    and the vom-mj version; not the engine otherwise, the threads or the chunking (the table
    is the same whichever run them)."""
    fields = dataclasses.asdict(sweep)
    fields.pop("source")
    doc = {"sweep": fields, "path": path, "version": outputs.program_version()}
    if arithmetic != "float64":
        doc["arithmetic"] = arithmetic
    if not is_builtin(sweep.scenario):
        try:
            doc["scenario_sha256"] = hashlib.sha256(Path(sweep.scenario).read_bytes()).hexdigest()
        except OSError:
            pass
    text = json.dumps(doc, sort_keys=True, default=repr)
    return hashlib.sha256(text.encode()).hexdigest()


def run_sweep(sweep: Sweep, out: Path, threads: int = 1, engine: str = "local",
              path: str = "plugin", progress: bool = True, resume: bool = False,
              limit: int | None = None, echo: Callable[[str], None] | None = None,
              **engine_options) -> TableWriter:
    """Run the cases of `sweep` (the first `limit`, if given) on `engine` and write the table
    to `out`, safely (vom_mj.report.outputs): `out` is checked before anything runs (an existing file
    is replaced only when it is an earlier sweep table), locked for the whole run (a second
    sweep into it is refused), written to a temporary file renamed into place. Rows are
    journaled as each case ends (TableWriter); resume: continue the journal an interrupted
    run of the same sweep left. progress: on stderr, tqdm's bar on a terminal, else a plain
    line every tenth of the cases (vom_mj.crash.sweep.progress). Raises OutputError for a
    refused output, OSError when writing fails (the journal keeps the finished cases)."""
    if limit is not None and limit < 1:
        raise ValueError(f"limit = {limit!r}: allowed is an integer >= 1")
    total = sweep.size if limit is None else min(limit, sweep.size)
    out = Path(out)
    _check_suffix(out)
    estimate = total * ROW_BYTES
    target = outputs.check_target(out, "file", estimate, recognise=is_sweep_table)
    float32 = engine == "warp" and engine_options.get("precision", "float32") == "float32"
    identity = sweep_identity(sweep, path, "float32" if float32 else "float64")
    with outputs.terminate_as_exit(), outputs.created_parents(target.parent), \
            outputs.lock(target):
        outputs.check_target(target, "file", estimate, recognise=is_sweep_table)  # locked now
        outputs.clean_stale(target)
        writer = TableWriter(target, identity=identity, total=total, resume=resume,
                             spec=sweep.source)
        try:
            todo = writer.todo()
            if echo is not None and resume:
                echo(f"resuming: {writer.resumed} of {total} cases already done "
                     f"({writer.journal.name}); running {len(todo)}" if writer.resumed else
                     f"--resume: no earlier rows in {writer.journal.name}; running all "
                     f"{total} cases")
            if todo:
                rows_of = ENGINES[engine](sweep, threads=threads, path=path, indices=todo,
                                          ordered=False, **engine_options)
                with show_progress(total, writer.count, progress) as bar, \
                        contextlib.closing(rows_of):
                    for rows in rows_of:
                        writer.write(rows)
                        bar.update(len(rows))
            writer.close()
        except BaseException:
            writer.discard()
            raise
    return writer


class _Refused(click.ClickException):
    """A refused output (exit 2, as vom_mj.cli documents for bad input)."""

    exit_code = 2


@click.command("sweep")
@click.argument("spec_file", type=click.Path(exists=True, dir_okay=False))
@click.option("--out", type=click.Path(dir_okay=False), default=None,
              help="Table to write (.csv, or .parquet with pyarrow); default out/sweeps/<name>.csv.")
@click.option("--threads", type=click.IntRange(1, 256), default=None,
              help="Rollout threads per process [default: local, the number of cores; "
              "dask, 1 per worker].")
@click.option("--engine", type=click.Choice(list(ENGINES)), default="local", show_default=True,
              help="local: this process; dask: a Dask cluster (a local one unless --scheduler); "
              "warp: batched worlds on MuJoCo Warp (float32; exact forcing; no vehicle contacts).")
@click.option("--device", default=None, metavar="DEVICE",
              help="Warp device of --engine warp: cpu, or cuda:0 on a GPU [default: cpu].")
@click.option("--precision", type=click.Choice(warp_engine.PRECISIONS), default=None,
              help="--engine warp: float32, the worlds on MuJoCo Warp (float32 only); float64, "
              "each case on CPU MuJoCo with the laws as Warp kernels (slow; for checking) "
              "[default: float32].")
@click.option("--workers", type=click.IntRange(1, 1024), default=2, show_default=True,
              help="Worker processes of the local Dask cluster (--engine dask).")
@click.option("--scheduler", default=None, help="Address of a running Dask scheduler.")
@click.option("--path", "path", type=click.Choice(["plugin", "reference"]), default="plugin",
              show_default=True, help="Laws in the C engine plugin or the Python reference "
              "(one case at a time, for checks).")
@click.option("--resume", is_flag=True, help="Continue an interrupted sweep into --out from "
              "its journal (.<table name>.partial.jsonl beside it): only the cases not in it "
              "run, and the table is the one an uninterrupted run writes.")
@click.option("--limit", type=click.IntRange(min=1), default=None, metavar="N",
              help="Run only the first N cases of the sweep.")
def sweep_command(spec_file, out, threads, engine, workers, scheduler, path, resume,
                  limit, device, precision) -> None:
    """Run a parameter sweep: one row of inputs and summary outputs per case.

    Exit status 0 when every case ran, 1 when some failed (the table is still written, with
    their status and reason) or writing failed, 2 for a bad sweep file or a refused --out."""
    try:
        sweep = load_sweep(spec_file)
    except SweepFileError as exc:
        raise click.UsageError(str(exc)) from None
    out = Path(out) if out else Path("out/sweeps") / (Path(spec_file).stem + ".csv")
    options = {}
    if engine == "dask":
        options = {"workers": workers, "address": scheduler}
    for name, value in (("--device", device), ("--precision", precision)):
        if value is not None and engine != "warp":
            raise click.UsageError(f"{name} {value}: only --engine warp takes it")
    if engine == "warp":
        # refused here, before --out is touched (run_warp checks again for library callers)
        options = {"device": device or "cpu", "precision": precision or "float32"}
        warp_engine.check(sweep, path, options["device"])
    elif path == "reference" and takes_auto_steps(sweep):
        # refused before --out is touched: error-controlled steps run in C (plugin path)
        raise click.UsageError('--path reference: this sweep takes error-controlled steps '
                               '(timestep = "auto"), which run in C on the plugin path: '
                               "drop --path reference, or give a fixed timestep")
    elif path == "reference" and builds_own_model(sweep):
        raise click.UsageError(f"--path reference: scenario {sweep.scenario!r} is driven by a "
                               "vehicle, whose cases run on the plugin path only (its contact "
                               "laws run in C there): drop --path reference")
    if threads is None:
        threads = 1 if engine == "dask" else (os.cpu_count() or 1)
    t0 = time.perf_counter()
    try:
        writer = run_sweep(sweep, out, threads=threads, engine=engine, path=path, resume=resume,
                           limit=limit, echo=lambda text: click.echo(text, err=True), **options)
    except outputs.OutputError as exc:
        raise _Refused(str(exc)) from None
    except (KeyboardInterrupt, SystemExit):
        kept = journal_path(out)
        if kept.exists():
            click.echo(f"vom sweep: stopped; the finished cases are kept in {kept}: run the "
                       "same command with --resume to continue", err=True)
        raise
    except OSError as exc:
        where = f"{exc.filename}: " if exc.filename else ""
        kept = journal_path(out)
        raise click.ClickException(
            f"cannot write {where}{exc.strerror or exc}"
            + (f"; the finished cases are kept in {kept}: run again with --resume"
               if kept.exists() else "")) from None
    wall = time.perf_counter() - t0
    ran = writer.count - writer.resumed
    part = f" (the first {writer.total} of {sweep.size}: --limit)" if writer.total < sweep.size \
        else ""
    resumed = f", {writer.resumed} from the journal" if writer.resumed else ""
    click.echo(f"{writer.count} cases ({writer.failed} failed{resumed}){part} in {wall:.1f} s "
               f"({ran / wall:.1f} cases/s): {out}")
    if writer.failed:
        raise click.ClickException(f"{writer.failed} of {writer.count} cases failed; see the "
                                   f"status and reason columns of {out}")
