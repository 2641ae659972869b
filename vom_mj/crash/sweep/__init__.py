"""Parameter sweeps: many crashes of one scenario, one summary row per case.

A sweep file (TOML) names a scenario and the parameters to vary, as a full grid or a seeded
random sample; `vom sweep FILE` runs every case with `mujoco.rollout` on a pool of threads
(locally), on a Dask cluster (`--engine dask`) or as batched MuJoCo Warp worlds (`--engine
warp`: warp_engine, forced scenarios included), and writes one table of the inputs and
summary outputs of every case (see `summarize`; the table's columns carry their units,
angles in degrees: `table_column`). A case that fails (a bad parameter, a divergence) gets
status `failed` and its reason; the others go on, and `vom sweep` exits with status 1. Each
row is written to the journal `.<table>.partial.jsonl` beside the table as its
case ends, so memory does not grow with the number of cases and a killed sweep continues with
`--resume` (only the cases missing from the journal run); the table is then written from the
journal in case order, to a temporary file renamed into place, so an interrupted and resumed
sweep writes the same bytes as an uninterrupted one. The output is checked, locked and staged
through vom_mj.report.outputs (an existing file is replaced only when it is an earlier sweep table).
A malformed file is rejected before any case runs; at most MAX_CASES cases per sweep
(`--limit N` runs the first N).

Sweep file::

    scenario = "side"            # a built-in name (vom run --list, or "free") or a file
    method = "random"            # "grid" (default) or "random"
    samples = 200                # random: number of cases
    seed = 1                     # random: the sample is a function of (seed, case index)
    moments = "auto"             # per-law peak moments: auto, reference (exact, slow), none
    chunk = 16                   # cases per task (progress and Dask granularity)
    [set]                        # fixed settings of every case (the scenario's --set keys)
    duration = "150 ms"
    [parameters]                 # varied settings (--set keys), optional `unit`
    "neck.nt.muscle_bending.level" = { values = [0.0, 8.0, 16.0], unit = "ft*lbf" }
    "excitation.delta_v" = { distribution = "uniform", low = 15, high = 23, unit = "mph" }

Grid parameters take `values = [...]` or `low`, `high`, `num` (and `spacing = "log"`); random
ones take `distribution` = uniform (low, high), loguniform (low, high), normal (mean, std) or
choice (values). Random case i draws from numpy's PCG64 seeded with (seed, i), so a case's
inputs do not depend on the engine, the threads or how cases are grouped. With `unit`, a
number x reaches the scenario as the text "x unit"; the table column is 'in.<key> (<unit>)'.

Scenarios: those of vom_mj.crash.scenario (forced motion: in C by the plugin vom.forcing, so their
cases run side by side; through the Python mjcb_control one at a time where the plugin lacks
it or on the reference path), and the built-in `free` (the default occupant released from a
perturbed posture, no forcing).

Speed: a case is its rollout (C, GIL released) plus its Python setup (scenario, excitation,
initial state, the plugins' config and forcing tables). On the plugin path with native forcing
a sweep compiles once (vom_mj.crash.sweep.compiled): each thread keeps one compiled model and
MjData per structure (tree, masses, active muscles, forced coordinates, table sizes) and
writes each case's config text into it, which the plugins re-read at mj_resetData; the tables
equal those of a compile per case byte for byte. The setup reuses what cases share (parsed
files, pint conversions, occupants, initial postures, stop checks, the occupant's spec and a
kinematic model, per process and bounded), and run_local keeps every thread busy across
chunks, so on 2 cores the threads overlap one case's setup with another's rollout
(scripts/bench.py, scripts/bench_sweep.py).
"""
from __future__ import annotations

from .cases import run_case, summarize
from .command import run_sweep, sweep_command, sweep_identity
from .engines import run_chunk, run_local
from .free import FreeRelease
from .scenarios import (
    CaseSetup,
    add_summary_sensors,
    full_state,
    native_forcing,
    scenario_object,
    setup_from_simulation,
)
from .spec import Parameter, Sweep, SweepFileError, load_sweep, parse_sweep
from .table import (
    JOURNAL,
    TABLE_HEAD,
    TableWriter,
    is_sweep_table,
    journal_path,
    table_column,
    table_row,
)

# The public API: the sweep file, the engines, the table and the command, and the pieces
# scripts/bench.py and the tests use (run_case, run_local, scenario_object,
# setup_from_simulation, ...). Private helpers are imported from their module.
__all__ = [
    "JOURNAL",
    "TABLE_HEAD",
    "CaseSetup",
    "FreeRelease",
    "Parameter",
    "Sweep",
    "SweepFileError",
    "TableWriter",
    "add_summary_sensors",
    "full_state",
    "is_sweep_table",
    "journal_path",
    "load_sweep",
    "native_forcing",
    "parse_sweep",
    "run_case",
    "run_chunk",
    "run_local",
    "run_sweep",
    "scenario_object",
    "setup_from_simulation",
    "summarize",
    "sweep_command",
    "sweep_identity",
    "table_column",
    "table_row",
]
