"""`vom sweep --engine warp`: a sweep's cases as batched worlds of one model on MuJoCo Warp
(vom_mj.sim.warp_path.WarpBatch), each summarised into the row the CPU engines write.

Cases are taken in blocks of at most `worlds`; within a block the cases whose occupants build
the same model (laws.warp_params.structure, the step and the number of steps) run as one
batch, each world with its own law coefficients, muscle levels, elastic references and start
(built by the scenario's reference-path setup, as run_case builds a case). Each world's
trajectory (every step) is then summarised by the CPU engines' own code: its recorded qpos,
qvel and act are set, row by row, into the case's plugin-path model (the one run_case rolls
out, with the summary and per-law moment sensors), mj_forward computes the sensors there, and
cases.summarize makes the row. So the table has the same columns and the same summary; the
numbers differ from the CPU engines' by MuJoCo Warp's float32 arithmetic (README.md, GPU path).
precision="float64" (`--precision float64`) runs each case instead on CPU MuJoCo in float64
with the laws as the same Warp kernels (MuJoCo Warp has no float64): the CPU engines' table to
float64 accuracy, slowly, to check the Warp laws through the whole sweep.

Forced scenarios (the library's sweepable ones) run with their exact forcing on the Warp path
(sim.warp_forcing), each world its own prescription; a float32 world's forced coordinates are
held to their prescription to FLOAT32_PRESCRIPTION_TOL. Refused before any case runs
(click.UsageError): a scenario whose model the Warp path cannot run (vehicle contacts; an
integrator other than RK4 for forced motion), the reference force path, a missing engine
plugin library (the summary sensors are computed by it), warp-lang or mujoco-warp not
installed, and an unknown Warp device.
"""

from __future__ import annotations

import contextlib
import itertools
import pickle
from collections.abc import Iterator, Sequence
from concurrent.futures import ThreadPoolExecutor
from types import SimpleNamespace

import click
import mujoco
import numpy as np

from ...sim.simulate import thread_rollout
from . import cases
from .scenarios import FULL, full_states, sensors_at
from .spec import Sweep
from .stage_table import tabulated

MAX_WORLDS = 256   # worlds per batch at most: bounds the recorded trajectories' memory
# How far a float32 world's forced coordinate may leave its prescription (SI, times 1 + max |q|):
# MuJoCo Warp integrates the exact accelerations in float32 (measured: 1.3e-8 m over 10 ms of
# `side`); the CPU engines' 1e-6 leaves float32 round-off too little room over 1,500 steps.
FLOAT32_PRESCRIPTION_TOL = 1e-5


def check(sweep: Sweep, path: str = "plugin", device: str = "cpu") -> None:
    """Refuse, with the reason and what to use instead, a sweep the warp engine cannot run."""
    if path != "plugin":
        raise click.UsageError(f"--engine warp with --path {path}: the laws run as Warp "
                               "kernels (checked against the reference in tests/test_warp.py); "
                               "the reference path runs on --engine local")
    from ...model import registration

    if not registration.library_path().exists():
        raise click.UsageError("--engine warp computes the summary sensors with the engine "
                               "plugin, whose library is not built (make plugins)")
    wp = _warp()
    try:
        wp.get_device(device)
    except (RuntimeError, ValueError):
        have = ", ".join(str(d) for d in wp.get_devices())
        raise click.UsageError(f"--device {device}: not a Warp device here (there are: "
                               f"{have})") from None
    _check_model(sweep)


def _check_model(sweep: Sweep) -> None:
    """Refuse a scenario whose model the Warp path cannot run (vehicle contacts, other
    integrators; warp_path.check_model), judged on the first case that builds."""
    from ...laws.warp_params import Unsupported
    from ...sim.warp_forcing import check_integrator
    from ...sim.warp_path import check_model

    if cases.builds_own_model(sweep):
        raise click.UsageError(f"--engine warp: scenario {sweep.scenario!r} is driven by a "
                               "vehicle (its seat, belts and contacts run in the engine "
                               "plugin), which the Warp path has no kernels for: use --engine "
                               "local")
    if cases.takes_auto_steps(sweep):
        raise click.UsageError(f"--engine warp: scenario {sweep.scenario!r} takes "
                               "error-controlled steps (timestep = \"auto\"), which MuJoCo "
                               "Warp has no stepper for: give a fixed timestep, or use "
                               "--engine local")
    for index in range(min(sweep.size, 8)):
        setup = cases._setup_case(sweep, index, "reference")
        if isinstance(setup, str):
            continue  # a bad case fails in its row
        try:
            check_model(setup.model, setup.laws.occ)
            if setup.forcing is not None:
                check_integrator(setup.model)
        except Unsupported as exc:
            raise click.UsageError(f"--engine warp: scenario {sweep.scenario!r}: {exc}: use "
                                   "--engine local") from None
        return


def _warp():
    """warp, imported quietly (no banner, no kernel-load timings on stderr: the sweep's
    progress line is the report), or the refusal naming the install."""
    try:
        import mujoco_warp  # noqa: F401
        import warp as wp
    except ImportError as exc:
        raise click.UsageError(f"--engine warp needs warp-lang and mujoco-warp ({exc.name} is "
                               "not installed): pip install 'vom-mj[gpu]'") from None
    wp.config.quiet = True
    wp.config.log_level = max(wp.config.log_level, wp.LOG_WARNING)
    return wp


def _key(setup) -> bytes:
    """What must be equal for two cases to be worlds of one batch: the occupant's model
    structure (law coefficients blanked), the step, the number of steps and the forced
    coordinates (each world has its own prescription of them)."""
    from ...laws.warp_params import structure

    forced = None if setup.forcing is None else setup.forcing.names
    return pickle.dumps((structure(setup.laws.occ), float(setup.model.opt.timestep),
                         setup.nstep, forced))


def _run_group(sweep: Sweep, group: list[tuple[int, object]], device: str,
               pool: ThreadPoolExecutor | None) -> list[dict]:
    """Rows of the cases of one batch (index, reference-path setup), in that order; the
    worlds' summaries on `pool`'s threads where there is one (their rollouts release the GIL)."""
    from ...laws.warp_params import Unsupported
    from ...sim.warp_path import WarpBatch

    first = group[0][1]
    try:
        forcings = None if first.forcing is None else [s.forcing for _, s in group]
        batch = WarpBatch(first.model, [s.laws.occ for _, s in group],
                          [s.laws.refs for _, s in group], [s.data for _, s in group],
                          device=device, forcings=forcings, nstep=first.nstep)
    except Unsupported as exc:
        raise click.UsageError(f"--engine warp: {exc}: use --engine local") from None
    traj = batch.run(first.nstep, every=1)

    def row(w: int) -> dict:
        return _row(sweep, group[w][0], traj["qpos"][w], traj["qvel"][w], traj["act"][w],
                    prescription_tol=FLOAT32_PRESCRIPTION_TOL)

    return list(pool.map(row, range(len(group))) if pool is not None else
                map(row, range(len(group))))


def _row(sweep: Sweep, index: int, qpos: np.ndarray, qvel: np.ndarray, act: np.ndarray,
         prescription_tol: float | None = None) -> dict:
    """Case `index`'s row from its Warp trajectory (one row per step, the start first): the
    trajectory checked and summarised as run_case does, the sensors computed on the case's
    plugin-path model at each recorded state (what rollout records at that step).

    The sensors come from one mujoco.rollout call of one step from every recorded state, with
    the Euler integrator (scenarios.sensors_at: its mj_forward computes the sensors at the
    start state, as every integrator's does; only the discarded step after it is cheaper than
    RK4's): 2,000 states in ~14 ms, where a Python loop of mj_forward took ~26 ms. The
    plugin-path setup is this thread's compiled template (cases._setup_case), valid until its
    next case of the same structure: it is used up here, before the next case's. A forced case's coordinates are
    checked against its prescription (cases._check_forced) to prescription_tol (default: the
    CPU engines' 1e-6 SI, relative to 1 + max |q|)."""
    setup = cases._setup_case(sweep, index, "plugin")
    if isinstance(setup, str):
        return cases._row_failed(sweep, index, setup)
    m = setup.model
    m.opt.disableflags |= cases._RUN_FLAGS   # as run_case: changes no number, skips work
    d = setup.data if setup.data is not None else mujoco.MjData(m)
    states = full_states(m, setup.state, np.arange(qpos.shape[0]) * m.opt.timestep, qpos, qvel,
                         act)
    # Row 0 is the start the world was given: the case's own float64 state (the recorded one is
    # its float32 rounding, which vom.forcing would report as off the prescription at t = 0).
    states[0] = setup.state
    try:
        cases._check_trajectory(m, states)
        if setup.forcing is not None:
            cases._check_forced(setup.forcing, m, states, tol=prescription_tol)
        sensors = sensors_at(m, d, states, thread_rollout())
        out = cases.summarize(setup, states, sensors, moments=sweep.moments)
    except cases.CaseFailed as exc:
        return cases._row_failed(sweep, index, str(exc))
    return {"case": index, "status": "ok", "reason": "", **sweep.inputs(index), **out}


def _row_float64(sweep: Sweep, index: int, device: str) -> dict:
    """Case `index`'s row in float64: its reference-path model on CPU MuJoCo (RK4, float64),
    the laws evaluated at every stage by the Warp kernel on `device` (sim.warp_path.
    install_cpu: process-wide hooks, so one case at a time), then summarised as _row does.
    MuJoCo Warp 4.0.0 has no float64, so this is how the Warp laws are held to the CPU
    engines' table to 1e-8; it is slow (a kernel launch per evaluation), for checking."""
    from ...sim.warp_path import install_cpu

    setup = cases._setup_case(sweep, index, "reference")
    if isinstance(setup, str):
        return cases._row_failed(sweep, index, setup)
    m, d = setup.model, setup.data
    m.opt.disableflags |= cases._RUN_FLAGS
    traj = np.empty((setup.nstep + 1, setup.state.size))
    traj[0] = setup.state
    with contextlib.ExitStack() as hooks:
        hooks.enter_context(cases._HOOKS)
        hooks.enter_context(install_cpu(m, setup.laws.occ, setup.laws.refs, device=device))
        if setup.forcing is not None:  # the CPU engines' exact forcing (mjcb_control)
            table = tabulated(setup.forcing, float(m.opt.timestep), setup.nstep + 1)
            hooks.enter_context(table.install(SimpleNamespace(m=m, d=d)))
        mujoco.mj_setState(m, d, setup.state, FULL)
        for k in range(1, setup.nstep + 1):
            mujoco.mj_step(m, d)
            mujoco.mj_getState(m, d, traj[k], FULL)
    nq, nv, na = m.nq, m.nv, m.na
    return _row(sweep, index, traj[:, 1:1 + nq], traj[:, 1 + nq:1 + nq + nv],
                traj[:, 1 + nq + nv:1 + nq + nv + na])


def _block_rows(sweep: Sweep, block: list[int], device: str,
                pool: ThreadPoolExecutor | None,
                precision: str = "float32") -> Iterator[list[dict]]:
    """The rows of a block of cases, one batch at a time (the cases that cannot be built
    first): each list in case order. float64: one case at a time (_row_float64)."""
    if precision == "float64":
        for i in block:
            yield [_row_float64(sweep, i, device)]
        return
    failed, groups = [], {}
    for i in block:
        setup = cases._setup_case(sweep, i, "reference")
        if isinstance(setup, str):
            failed.append(cases._row_failed(sweep, i, setup))
        else:
            groups.setdefault(_key(setup), []).append((i, setup))
    if failed:
        yield failed
    for group in groups.values():
        yield _run_group(sweep, group, device, pool)


PRECISIONS = ("float32", "float64")


def run_warp(sweep: Sweep, threads: int = 1, path: str = "plugin",
             indices: Sequence[int] | None = None, ordered: bool = True, device: str = "cpu",
             worlds: int = MAX_WORLDS, precision: str = "float32") -> Iterator[list[dict]]:
    """The cases `indices` (default: all) as batched worlds on MuJoCo Warp's `device` ("cpu",
    "cuda:0"), at most `worlds` at once (see the module docstring). Refuses at the call,
    before any case runs, what it cannot run (check). threads: the threads that summarise a
    batch's worlds (the worlds themselves run on the device).

    precision: float32, the worlds on MuJoCo Warp (float32 only in 4.0.0); float64, each case
    on CPU MuJoCo with the laws as Warp kernels on `device` (_row_float64: for checking).

    ordered: rows come block by block in case order; ordered=False (run_sweep's): each
    batch's rows as the batch ends."""
    check(sweep, path, device)
    if worlds < 1:
        raise ValueError(f"worlds = {worlds!r}: allowed is an integer >= 1")
    if precision not in PRECISIONS:
        raise ValueError(f"precision = {precision!r}: allowed values are "
                         f"{', '.join(PRECISIONS)}")
    todo = range(sweep.size) if indices is None else indices

    def rows() -> Iterator[list[dict]]:
        pool = ThreadPoolExecutor(threads) if threads > 1 else None
        try:
            it = iter(todo)
            while block := list(itertools.islice(it, worlds)):
                if ordered:
                    done = [r for part in _block_rows(sweep, block, device, pool, precision)
                            for r in part]
                    yield sorted(done, key=lambda row: block.index(row["case"]))
                else:
                    yield from _block_rows(sweep, block, device, pool, precision)
        finally:
            if pool is not None:
                pool.shutdown(wait=True)

    return rows()
