"""Benchmark (not a test): the cost of one crash on each path, sweep throughput, memory.

    .venv/bin/python scripts/bench.py [--repeats 5] [--cases 1000] [--quick] [--simulation-run]

Prints medians of `repeats` runs (each figure says what ran):
0. where the time of one 200 ms `side` crash goes, on one thread, side by side in this process
   (`time_split`): the bare-MuJoCo floor (the same tree, no plugin, RK4, the same steps), the
   forcing (vom.forcing alone on that tree), the laws (vom.occupant alone), both (the side
   model), the same RK4 steps in the C stepper (plugins/stepper/), error-controlled steps
   (timestep = "auto": its accepted and rejected steps, the cost per try against a fixed step)
   and Python's share (Simulation.run against the C calls, for auto and fixed steps); ratios
   against the issue-9 targets: auto <= 10 ms, laws <= 1.3x the floor per step;
1. one 200 ms side-impact run (scenario `side`, its own step size) in this process with the
   Python reference laws and with the engine plugin, as the sweep runs it (mujoco.rollout with
   the sweep's run flags; forced motion in C by vom.forcing on the plugin path, through
   vom_mj.sim.forcing's mjcb_control reading a stage-time table on the reference path), their
   ratio and steps per second; the same for a 200 ms crash without forced motion;
2. one 200 ms crash free of forced motion (built-in sweep scenario `free`, same step), plugin
   laws only, rolled out natively: wall time per crash; and one side case of the example
   sweep examples/sweeps/side-200.toml as a sweep thread runs it: its Python setup (scenario,
   excitation, initial state, model with the forcing tables), its rollout, the whole case;
3. sweep throughput (crashes per second, the whole pipeline: build, roll out, summarise, write
   the table) with 1 and 2 threads: 200 ms `free` crashes, 200 ms `side` crashes (a random
   delta-v), and the example sweep examples/sweeps/side-200.toml (200 cases of 150 ms);
4. RSS after 100 and after `cases` cases of one streamed sweep: the example side sweep
   resampled to `cases` cases (memory must not grow with the number of cases), and that
   run's throughput;
5. the GPU path (scripts/bench_warp.py, run as a subprocess): worlds per second, float32
   accuracy, `vom sweep --engine warp` throughput and the crossover with 2 CPU threads on a
   CUDA device, or the line saying it did not run where there is none.
The floors of issue 4 on a 2-core machine: plugin >= 5x reference; one 200 ms crash <= 50 ms;
>= 40 crashes/s on 2 threads. Other work on the machine slows every figure: the load average
is printed at the start and the end.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import mujoco
import mujoco.rollout
import numpy as np

from vom_mj.crash import scenario as scenario_lib
from vom_mj.crash import sweep as sw
from vom_mj.crash.sweep.cases import _RUN_FLAGS
from vom_mj.crash.sweep.engines import _capture_warnings
from vom_mj.sim import timers

DURATION = 0.2
EXAMPLE = Path(__file__).resolve().parent.parent / "examples" / "sweeps" / "side-200.toml"


def rss_mb() -> float:
    """Current resident set size (MB) from /proc."""
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    return float("nan")


def peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def median_time(fn, repeats: int) -> tuple[float, list[float]]:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), times


def side_simulation(path: str):
    scn = scenario_lib.load("side", [f"duration={DURATION}", "comparison=false", "video=false"])
    prep = scenario_lib.prepare(scn)
    if path == "plugin":
        return scn, prep.sim
    sim = prep.forcing.simulation(scn.occupant, prep.drive.posture, timestep=scn.timestep,
                                  path="reference")
    return scn, sim


def one_run(path: str):
    """A fresh 200 ms side run on `path` (construction excluded from the timing)."""
    scn, sim = side_simulation(path)
    state = (sim.d.qpos.copy(), sim.d.qvel.copy(), sim.d.act.copy())

    def run():
        sim.set_state(*state, time=0.0)
        sim.run(scn.duration)

    return scn, sim, run


def rollout_case(setup: sw.CaseSetup):
    """A callable that rolls the case out once on this thread (its hooks installed) as a
    sweep does: sweep.run_case's run flags, MuJoCo's diagnostic timers off
    (vom_mj.sim.timers)."""
    roller = mujoco.rollout.Rollout(nthread=0)
    setup.model.opt.disableflags |= _RUN_FLAGS
    data = mujoco.MjData(setup.model)

    def run():
        with timers.paused(), \
                setup.callbacks() if setup.callbacks is not None else contextlib.nullcontext():
            roller.rollout(setup.model, data, setup.state[None], nstep=setup.nstep)

    return run


def free_run(path: str):
    """A fresh 200 ms free-motion run (scenario `free` defaults) through Simulation.run."""
    from vom_mj.sim.simulate import Simulation

    scen = sw.scenario_object("free")
    v = scen._values({"duration": DURATION})
    occ = scen.occupant(v)
    sim = Simulation(occ, scen.posture(occ, v), timestep=v["timestep"], path=path)
    state = (sim.d.qpos.copy(), sim.d.qvel.copy(), sim.d.act.copy())

    def run():
        sim.set_state(*state, time=0.0)
        sim.run(DURATION)

    return run


def sweep_of(scenario: str, cases: int, extra: str = "") -> sw.Sweep:
    """A seeded random sweep of `cases` 200 ms crashes."""
    if scenario == "free":
        params = {"head_roll_rate": {"distribution": "uniform", "low": 20.0, "high": 60.0},
                  "muscle_level": {"distribution": "uniform", "low": 0.0, "high": 1.0}}
        fixed = {"duration": DURATION}
    else:
        params = {"excitation.delta_v": {"distribution": "uniform", "low": 15.0, "high": 23.0,
                                         "unit": "mph"}}
        fixed = {"duration": DURATION}
    return sw.parse_sweep({"scenario": scenario, "method": "random", "samples": cases,
                           "seed": 1, "set": fixed, "parameters": params, "moments": "none"})


def throughput(sweep: sw.Sweep, threads: int, repeats: int) -> tuple[float, list[float]]:
    def go():
        with tempfile.TemporaryDirectory() as tmp:
            w = sw.run_sweep(sweep, Path(tmp) / "t.csv", threads=threads, progress=False)
            assert w.failed == 0, f"{w.failed} cases failed"

    med, times = median_time(go, repeats)
    return sweep.size / med, [sweep.size / t for t in times]


def memory_sweep(sweep: sw.Sweep, threads: int) -> dict[str, float]:
    """RSS after 100 and after all cases of one streamed sweep, and its throughput."""
    marks = {}
    with tempfile.TemporaryDirectory() as tmp:
        writer = sw.TableWriter(Path(tmp) / "t.csv")
        done = 0
        t0 = time.perf_counter()
        with _capture_warnings():
            for rows in sw.run_local(sweep, threads=threads):
                writer.write(rows)
                done += len(rows)
                if done >= 100 and "after_100" not in marks:
                    marks["after_100"] = rss_mb()
        marks["rate"] = done / (time.perf_counter() - t0)
        marks["after_all"] = rss_mb()
        writer.close()
        assert writer.failed == 0, f"{writer.failed} cases failed"
    marks["peak"] = peak_rss_mb()
    return marks


def example_case_costs(sweep: sw.Sweep, cases: int) -> dict[str, float]:
    """Medians over `cases` cases of the example sweep (each case new: its own delta-v and
    pulse) of the Python setup, the rollout and the whole case (sweep.run_case), one thread."""
    adapter = sw.scenario_object(sweep.scenario)
    with timers.paused():
        return _example_case_costs(sweep, cases, adapter)


def _example_case_costs(sweep, cases, adapter):
    for i in range(3):  # warm: files parsed, the occupants' specs built
        sw.run_case(sweep, i)
    setup_t, roll_t, case_t = [], [], []
    for i in range(3, 3 + cases):
        t0 = time.perf_counter()
        setup = adapter.setup(sweep.settings(i))
        setup_t.append(time.perf_counter() - t0)
        roll = rollout_case(setup)
        t0 = time.perf_counter()
        roll()
        roll_t.append(time.perf_counter() - t0)
    for i in range(3 + cases, 3 + 2 * cases):
        t0 = time.perf_counter()
        row = sw.run_case(sweep, i)
        case_t.append(time.perf_counter() - t0)
        assert row["status"] == "ok", row["reason"]
    return {"setup": statistics.median(setup_t), "rollout": statistics.median(roll_t),
            "case": statistics.median(case_t), "nstep": setup.nstep}


def _rollout_runner(m: mujoco.MjModel, qpos, qvel, act, nstep: int):
    """A callable rolling model m out for nstep steps from (qpos, qvel, act) at t = 0 with
    mujoco.rollout on this thread (the sweep's run flags, timers off); returns its wall time."""
    m.opt.disableflags |= _RUN_FLAGS
    d = mujoco.MjData(m)
    d.qpos[:], d.qvel[:], d.act[:] = qpos, qvel, act
    state = np.empty(mujoco.mj_stateSize(m, mujoco.mjtState.mjSTATE_FULLPHYSICS))
    mujoco.mj_getState(m, d, state, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    roller = mujoco.rollout.Rollout(nthread=0)

    def run() -> float:
        with timers.paused():
            t0 = time.perf_counter()
            roller.rollout(m, d, state[None], nstep=nstep)
            return time.perf_counter() - t0

    return run


def time_split(repeats: int) -> dict[str, float]:
    """Section 0: the time of one 200 ms side crash split by what runs (see the docstring).
    Every model is the side scenario's tree (root element 1 on x-y-z slides and yaw, pitch,
    roll hinges, RK4 at the scenario's step) from the same start. The variants run round-robin
    (one repeat of each in turn), so a change of the machine's load falls on all of them;
    medians, in s."""
    from vom_mj.model import mjcf as model_stage
    from vom_mj.model.plugin import add_forcing
    from vom_mj.sim import adaptive

    scn = scenario_lib.load("side", [f"duration={DURATION}", "comparison=false", "video=false"])
    prep = scenario_lib.prepare(scn)
    sim, occ, h = prep.sim, scn.occupant, scn.timestep
    steps = round(DURATION / h)
    options = {"root": 1, "root_joint": "bowman", "timestep": h}

    def model(laws: bool, forcing: bool) -> mujoco.MjModel:
        spec = model_stage.build_spec(occ, forces="plugin" if laws else "reference",
                                      refs=sim.laws.refs if laws else None, drawn=False,
                                      **options)
        if forcing:
            add_forcing(spec, prep.forcing, (steps + 1) * h, timestep=h, model=sim.m)
        return spec.compile()

    auto_scn = scenario_lib.load("side", [f"duration={DURATION}", "comparison=false",
                                          "video=false", 'timestep="auto"'])
    auto = scenario_lib.prepare(auto_scn).sim
    starts = {id(s_): (s_.d.qpos.copy(), s_.d.qvel.copy(), s_.d.act.copy()) for s_ in (sim, auto)}
    start = starts[id(sim)]
    runners = {}
    for key, laws, forcing in (("floor", False, False), ("forcing", False, True),
                               ("laws", True, False), ("both", True, True)):
        m = model(laws, forcing)
        act = start[2] if m.na == sim.m.na else np.zeros(m.na)
        runners[key] = _rollout_runner(m, start[0], start[1], act, steps)
    last = {}

    def stepper(key, sim_, **options_):
        sim_.m.opt.disableflags |= _RUN_FLAGS  # like for like with rollout

        def run() -> float:
            sim_.set_state(*starts[id(sim_)], time=0.0)
            with timers.paused():
                last[key] = adaptive.run_adaptive(sim_.m, sim_.d, DURATION, **options_)
            return last[key].c_seconds

        return run

    def simulation_run(sim_):
        def run() -> float:
            sim_.set_state(*starts[id(sim_)], time=0.0)
            with timers.paused():
                t0 = time.perf_counter()
                sim_.run(DURATION)
                return time.perf_counter() - t0

        return run

    runners["stepper_fixed"] = stepper("stepper_fixed", sim, h0=h, fixed=True, method="rk43")
    runners["auto"] = stepper("auto", auto, tolerance=auto_scn.tolerance)
    # side's own tolerance (its auto_tolerance, 1e-6) against the 5e-8 default, frontal's
    runners["auto_default"] = stepper("auto_default", auto, tolerance=adaptive.DEFAULT_TOLERANCE)
    runners["python_auto"] = simulation_run(auto)
    runners["python_fixed"] = simulation_run(sim)
    times = {key: [] for key in runners}
    for k in range(repeats + 1):  # the first round warms up
        for key, run in runners.items():
            elapsed = run()
            if k:
                times[key].append(elapsed)
    out = {key: statistics.median(v) for key, v in times.items()}
    out.update(default_accepted=last["auto_default"].history.accepted,
               default_rejected=last["auto_default"].history.rejections,
               default_tolerance=adaptive.DEFAULT_TOLERANCE)
    out.update(steps=steps, h=h, accepted=last["auto"].history.accepted,
               rejected=last["auto"].history.rejections, tolerance=auto_scn.tolerance,
               evaluations=adaptive.EVALUATIONS[adaptive.DEFAULT_METHOD],
               method=adaptive.DEFAULT_METHOD)
    return out


def print_split(t: dict[str, float], repeats: int) -> None:
    steps, ms = t["steps"], 1e3
    per = {k: t[k] / steps * 1e6 for k in ("floor", "forcing", "laws", "both", "stepper_fixed")}
    print(f"\n0. where the time goes: one {DURATION * 1e3:.0f} ms side crash, one thread, the "
          f"side tree (n = 3, root element 1 on slides and hinges), RK4 at h = {t['h'] * 1e3:g} "
          f"ms ({steps} steps), mujoco.rollout unless said; medians of {repeats}, round-robin:")
    print(f"   floor: bare MuJoCo, no plugin      {t['floor'] * ms:7.1f} ms  ({per['floor']:5.1f} us/step)")
    print(f"   + forcing alone (vom.forcing)      {t['forcing'] * ms:7.1f} ms  ({per['forcing']:5.1f} "
          f"us/step; forcing costs {(t['forcing'] - t['floor']) / steps * 1e6:.1f} us/step)")
    print(f"   + laws alone (vom.occupant)        {t['laws'] * ms:7.1f} ms  ({per['laws']:5.1f} "
          f"us/step; laws/floor {t['laws'] / t['floor']:.2f}x   (target <= 1.3x))")
    print(f"   laws + forcing (the side model)    {t['both'] * ms:7.1f} ms  ({per['both']:5.1f} "
          f"us/step; {t['both'] / t['floor']:.2f}x the floor)")
    print(f"   the same steps in the C stepper    {t['stepper_fixed'] * ms:7.1f} ms  "
          f"({per['stepper_fixed']:5.1f} us/step; {t['stepper_fixed'] / t['both']:.2f}x rollout)")
    tries = t["accepted"] + t["rejected"]
    evals = tries * t["evaluations"] + 1
    fixed_eval = t["stepper_fixed"] / (4 * steps + 1)
    print(f"   error-controlled (timestep auto: {t['method']}, tolerance {t['tolerance']:g}): "
          f"{t['auto'] * ms:.1f} ms, {t['accepted']} accepted + {t['rejected']} rejected steps "
          f"= {evals} evaluations against the fixed run's {4 * steps + 1}; "
          f"{t['auto'] / evals * 1e6:.2f} us an evaluation ({t['auto'] / evals / fixed_eval:.2f}x "
          f"a fixed step's: the step control's own cost); {t['both'] / t['auto']:.2f}x the speed "
          f"of the fixed rollout   (target <= 10 ms: {'met' if t['auto'] <= 0.010 else 'missed'})")
    print(f"   the same at the default tolerance {t['default_tolerance']:g} (frontal's; side's own "
          f"is its auto_tolerance): {t['auto_default'] * ms:.1f} ms, {t['default_accepted']} + "
          f"{t['default_rejected']} steps, {t['both'] / t['auto_default']:.2f}x the speed of the fixed "
          f"rollout")
    print(f"   Python: Simulation.run auto {t['python_auto'] * ms:.1f} ms ({(t['python_auto'] - t['auto']) * ms:.1f} "
          f"ms outside C), Simulation.run fixed (mujoco.rollout in chunks, vom run's path) "
          f"{t['python_fixed'] * ms:.1f} ms ({t['python_fixed'] / t['both']:.1f}x the rollout)")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--cases", type=int, default=1000)
    ap.add_argument("--quick", action="store_true", help="fewer sweep cases (a smoke run)")
    ap.add_argument("--simulation-run", action="store_true",
                    help="also time side runs through Simulation.run (slow: analytic forcing)")
    args = ap.parse_args()
    r = max(args.repeats, 1)
    print(f"command: {' '.join([Path(sys.executable).name] + sys.argv)}")
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f}; "
          f"MuJoCo {mujoco.__version__}; medians of {r} repeats")

    # 0. Where the time of one side crash goes.
    print_split(time_split(r), r)

    # 1. One side run per path, in this process.
    scn = scenario_lib.load("side", [f"duration={DURATION}", "comparison=false", "video=false"])
    prep = scenario_lib.prepare(scn)
    steps = round(scn.duration / scn.timestep)
    t = {}
    rss_before = rss_mb()
    for path in ("reference", "plugin"):
        t[path] = median_time(rollout_case(
            sw.setup_from_simulation(prep.sim, prep.forcing, steps, path)), r)[0]
    rss_one = rss_mb()
    how = ("the engine plugin vom.forcing (C) on the plugin path, vom_mj.sim.forcing's mjcb_control "
           "(a stage-time table) on the reference path" if sw.native_forcing() else
           "vom_mj.sim.forcing's mjcb_control reading a stage-time table")
    print(f"\n1. side, {scn.duration * 1e3:.0f} ms at h = {scn.timestep * 1e3:g} ms (the scenario's "
          f"step; {steps} RK4 steps), mujoco.rollout on one thread, forced motion through {how}:")
    for path, label in (("reference", "Python reference"), ("plugin", "engine plugin")):
        print(f"   {label:17s} {t[path] * 1e3:9.1f} ms  ({steps / t[path]:8.0f} steps/s)")
    print(f"   ratio reference/plugin: {t['reference'] / t['plugin']:.1f}x   (floor >= 5x)")
    print(f"   RSS of the process: {rss_before:.0f} MB before, {rss_one:.0f} MB after these runs")
    free1 = sweep_of("free", 1)
    tf = {path: median_time(rollout_case(sw.scenario_object("free").setup(
        free1.settings(0), path=path)), r)[0] for path in ("reference", "plugin")}
    print("   the same 200 ms crash without forced motion (scenario free):")
    for path, label in (("reference", "Python reference"), ("plugin", "engine plugin")):
        print(f"   {label:17s} {tf[path] * 1e3:9.1f} ms  ({steps / tf[path]:8.0f} steps/s)")
    print(f"   ratio reference/plugin: {tf['reference'] / tf['plugin']:.1f}x")
    if args.simulation_run:
        _, _, run_p = one_run("plugin")
        _, _, run_r = one_run("reference")
        tp, tr = median_time(run_p, r)[0], median_time(run_r, r)[0]
        print(f"   side through Simulation.run (vom run's path, analytic forcing): reference "
              f"{tr * 1e3:.0f} ms, plugin {tp * 1e3:.0f} ms, ratio {tr / tp:.1f}x")

    # 2. The same length of crash without forced motion, native rollout.
    free = sweep_of("free", 1)
    setup = sw.scenario_object("free").setup(free.settings(0), path="plugin")
    data = mujoco.MjData(setup.model)
    roller = mujoco.rollout.Rollout(nthread=0)

    setup.model.opt.disableflags |= _RUN_FLAGS

    def native():
        with timers.paused():
            roller.rollout(setup.model, data, setup.state[None], nstep=setup.nstep)

    native()
    t_native, _ = median_time(native, r)
    print(f"\n2. free-motion crash ({setup.nstep} steps, plugin laws, mujoco.rollout, "
          f"1 thread): {t_native * 1e3:.1f} ms per crash ({setup.nstep / t_native:.0f} "
          "steps/s)   (floor <= 50 ms)")
    print(f"   side 200 ms crash, plugin laws and forcing in C (section 1): "
          f"{t['plugin'] * 1e3:.1f} ms per crash   (floor <= 50 ms)")
    example = sw.load_sweep(EXAMPLE)
    k = 10 if args.quick else max(20, 4 * r)
    c = example_case_costs(example, k)
    print(f"   one case of {EXAMPLE.relative_to(EXAMPLE.parents[2])} ({c['nstep']} steps, its "
          f"own delta-v, pulse, muscle levels), 1 thread, medians of {k} cases: Python setup "
          f"{c['setup'] * 1e3:.1f} ms, rollout {c['rollout'] * 1e3:.1f} ms, whole case "
          f"(setup, rollout, summary) {c['case'] * 1e3:.1f} ms")

    # 3. Sweep throughput.
    n = 40 if args.quick else 100
    print(f"\n3. sweep throughput, {n} cases of {DURATION * 1e3:.0f} ms, whole pipeline "
          "(build, roll out, summarise, write):")
    for threads in (1, 2):
        rate, rates = throughput(sweep_of("free", n), threads, r)
        print(f"   free, {threads} thread{'s' if threads > 1 else ' '}: {rate:6.1f} crashes/s  "
              f"(runs: {', '.join(f'{x:.1f}' for x in rates)})"
              + ("   (floor >= 40 on 2 threads)" if threads == 2 else ""))
    side_n = 20 if args.quick else 100
    forced = "native" if sw.native_forcing() else "by the Python hook, one case at a time"
    for threads in (1, 2):
        rate, rates = throughput(sweep_of("side", side_n), threads, r)
        plural = "s" if threads > 1 else " "
        print(f"   side ({side_n} cases, forcing {forced}), {threads} thread{plural}: "
              f"{rate:6.1f} crashes/s  (runs: {', '.join(f'{x:.1f}' for x in rates)})")
    ex = dataclasses.replace(example, samples=40) if args.quick else example
    for threads in (1, 2):
        rate, rates = throughput(ex, threads, r)
        plural = "s" if threads > 1 else " "
        print(f"   {EXAMPLE.name} ({ex.size} cases of 150 ms), {threads} thread{plural}: "
              f"{rate:6.1f} crashes/s  (runs: {', '.join(f'{x:.1f}' for x in rates)})"
              + ("   (floor >= 40 on 2 threads)" if threads == 2 else ""))

    # 4. Memory of a long sweep.
    cases = 200 if args.quick else args.cases
    marks = memory_sweep(dataclasses.replace(example, samples=cases), threads=2)
    print(f"\n4. RSS during one {cases}-case sweep ({EXAMPLE.name} resampled to {cases} cases, "
          f"2 threads): after 100 cases {marks['after_100']:.0f} MB, after {cases} cases "
          f"{marks['after_all']:.0f} MB; peak RSS of this process {marks['peak']:.0f} MB; "
          f"that run: {marks['rate']:.1f} crashes/s")

    # 5. The GPU path: measured by scripts/bench_warp.py where there is a CUDA device.
    print("\n5. GPU path (MuJoCo Warp):", flush=True)
    subprocess.run([sys.executable, str(Path(__file__).with_name("bench_warp.py"))],
                   check=False)
    print(f"\nload average at the end: {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    np.seterr(all="ignore")
    sys.exit(main())
