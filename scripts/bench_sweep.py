"""Benchmark (not a test): sweeps that compile once against a compile per case.

    .venv/bin/python scripts/bench_sweep.py [--repeats 3] [--cases 40] [--memory 10000] [--quick]

Prints, side by side in one process (medians of `repeats` runs; the load average at the start
and the end, since other work on the machine slows every figure):
1. where one case's Python set-up goes (side, 200 ms, a random delta-v; one thread, medians
   over cases): the scenario (load: settings, pint; prepare: excitation, initial posture), the
   elastic references and start state, the plugins' config text and forcing tables, and the
   model: a compile per case (spec copy, forcing, compile, MjData) or compile once (config
   written into this thread's model, mj_resetData re-reading it); the whole set-up both ways
   and their ratio; the rollout of the same case and the summary;
2. whole-pipeline throughput (run_sweep: build, roll out, summarise, write the CSV), 200 ms
   side impacts and 200 ms free releases, 1 and 2 threads, both ways and their ratio;
3. RSS of one streamed sweep of `memory` short side cases (20 ms) compiled once: after 1,000
   cases and at the end, and their ratio (flat: within 5%);
4. error-controlled steps (timestep = "auto", the default tolerance and 1e-6) against the
   fixed 0.1 ms, whole pipeline, 200 ms side impacts and free releases, 1 and 2 threads
   (--auto: this section alone);
5. each library scenario's sweep case on auto steps (SETUP_SWEEPS: side over delta-v; side,
   frontal, oblique-chest and nbdl-12g over the N-T muscle level, sled-30mph (vehicle-driven)
   over its pulse's length, at their own durations):
   the Python set-up of a case (compiled once, one thread, medians over cases) and the whole
   pipeline's crashes/s on 2 threads (--setups: this section alone).
"""

from __future__ import annotations

import argparse
import contextlib
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import mujoco
import mujoco.rollout
import numpy as np

from vom_mj.crash import sweep as sw
from vom_mj.crash.sweep import compiled, vehicle
from vom_mj.crash.sweep import scenarios as sc
from vom_mj.crash.sweep.engines import _capture_warnings
from vom_mj.sim import timers


def rss_mb() -> float:
    with open("/proc/self/status", encoding="ascii") as fh:
        for line in fh:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    return float("nan")


def side(cases: int, duration: float = 0.2, **sets) -> sw.Sweep:
    return sw.parse_sweep({"scenario": "side", "method": "random", "samples": cases, "seed": 1,
                           "set": {"duration": duration, **sets}, "moments": "none",
                           "parameters": {
                               "excitation.delta_v": {"distribution": "uniform", "low": 15.0,
                                                      "high": 23.0, "unit": "mph"}}})


def free(cases: int, **sets) -> sw.Sweep:
    return sw.parse_sweep({"scenario": "free", "method": "random", "samples": cases, "seed": 1,
                           "set": {"duration": 0.2, **sets}, "moments": "none", "parameters": {
                               "head_roll_rate": {"distribution": "uniform", "low": 20.0,
                                                  "high": 60.0},
                               "muscle_level": {"distribution": "uniform", "low": 0.1,
                                                "high": 1.0}}})


def median_ms(samples) -> float:
    return statistics.median(samples) * 1e3


def setup_profile(cases: int) -> dict[str, float]:
    """Medians (ms) of each part of a side case's set-up, one thread, every case new."""
    from vom_mj.model.mjcf import kinematic_model
    from vom_mj.model.plugin import config

    sweep = side(3 * cases + 3)
    adapter = sw.scenario_object("side")
    for i in range(3):  # warm: files parsed, the occupant's spec and the template built
        adapter.setup(sweep.settings(i))
        adapter.setup(sweep.settings(i), build=compiled.setup_forced_once)
    t: dict[str, list[float]] = {}

    def clock(name, fn, *args, **kw):
        t0 = time.perf_counter()
        out = fn(*args, **kw)
        t.setdefault(name, []).append(time.perf_counter() - t0)
        return out

    roller = mujoco.rollout.Rollout(nthread=0)
    for i in range(3, 3 + cases):
        st = sweep.settings(i)
        doc = clock("load", adapter.load, st)
        prep = clock("prepare", adapter.lib.prepare, doc, simulation=False)
        occ, steps = prep.scenario.occupant, round(prep.scenario.duration / prep.scenario.timestep)
        opts = {"root": 1, "root_joint": "free", **prep.forcing.model_options()}
        refs, qpos, qvel = clock("start", sc._start, occ, prep.posture, opts["root"],
                                 opts["root_joint"])
        joints = kinematic_model(occ, **opts)
        clock("config", config, occ, refs)
        clock("tables", compiled.forcing_tables, prep.forcing, joints, steps,
              prep.scenario.timestep)
        kw = {"timestep": prep.scenario.timestep, "joints": joints, **opts}
        clock("model_each", sc.setup_forced, occ, refs, qpos, qvel, prep.forcing, steps, **kw)
        setup = clock("model_once", compiled.setup_forced_once, occ, refs, qpos, qvel,
                      prep.forcing, steps, **kw)
        setup.model.opt.disableflags |= sw.cases._RUN_FLAGS
        with timers.paused():
            states, sensors = clock("rollout", roller.rollout, setup.model, setup.data,
                                    setup.state[None], nstep=setup.nstep + 1)
        traj = np.vstack([setup.state[None], states[0, :setup.nstep]])
        clock("summary", sw.summarize, setup, traj, sensors[0], moments="none")
    for i in range(3 + cases, 3 + 3 * cases, 2):
        clock("setup_each", adapter.setup, sweep.settings(i))
        clock("setup_once", adapter.setup, sweep.settings(i + 1),
              build=compiled.setup_forced_once)
    return {k: median_ms(v) for k, v in t.items()}


def throughput(sweep: sw.Sweep, threads: int, repeats: int, once: bool) -> float:
    rates = []
    for _ in range(repeats):
        with tempfile.TemporaryDirectory() as tmp, \
                (contextlib.nullcontext() if once else compiled.compile_per_case()):
            t0 = time.perf_counter()
            w = sw.run_sweep(sweep, Path(tmp) / "t.csv", threads=threads, progress=False)
            rates.append(sweep.size / (time.perf_counter() - t0))
            assert w.failed == 0, f"{w.failed} cases failed"
    return statistics.median(rates)


def memory(cases: int, threads: int = 2) -> dict[str, float]:
    sweep = side(cases, duration=0.02)
    marks: dict[str, float] = {}
    with tempfile.TemporaryDirectory() as tmp:
        writer = sw.TableWriter(Path(tmp) / "t.csv", total=cases)
        done, t0 = 0, time.perf_counter()
        with _capture_warnings():
            for rows in sw.run_local(sweep, threads=threads, ordered=False):
                writer.write(rows)
                done += len(rows)
                if done >= min(1000, cases) and "first" not in marks:
                    marks["first"], marks["first_n"] = rss_mb(), done
        marks["rate"] = done / (time.perf_counter() - t0)
        marks["last"] = rss_mb()
        writer.close()
        assert writer.failed == 0
    return marks


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--cases", type=int, default=40, help="cases per throughput run")
    ap.add_argument("--memory", type=int, default=10_000, help="cases of the memory sweep")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--auto", action="store_true", help="section 4 alone")
    ap.add_argument("--setups", action="store_true", help="section 5 alone")
    args = ap.parse_args()
    r, n = max(1, args.repeats), (10 if args.quick else args.cases)
    mem_cases = 1200 if args.quick else args.memory
    print(f"command: {' '.join([Path(sys.executable).name] + sys.argv)}")
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f}; "
          f"MuJoCo {mujoco.__version__}")

    if args.auto or args.setups:
        (auto_section if args.auto else setups_section)(n, r)
        print(f"\nload average at the end: {os.getloadavg()[0]:.2f}")
        return 0
    p = setup_profile(10 if args.quick else 30)
    print("\n1. one side case (200 ms, 2,000 RK4 steps), one thread, medians over cases (ms):")
    print(f"   scenario: load {p['load']:.2f}, prepare (excitation, initial posture) "
          f"{p['prepare']:.2f}; references and start state {p['start']:.2f}; plugin config "
          f"{p['config']:.2f}; forcing tables {p['tables']:.2f}")
    print(f"   model: compile per case {p['model_each']:.2f}  | compile once {p['model_once']:.2f}"
          f"  (ratio {p['model_each'] / p['model_once']:.1f}x; both include config and tables)")
    print(f"   whole set-up: compile per case {p['setup_each']:.2f}  | compile once "
          f"{p['setup_once']:.2f}  (ratio {p['setup_each'] / p['setup_once']:.2f}x)")
    print(f"   rollout {p['rollout']:.1f}, summary {p['summary']:.2f}: the rollout is "
          f"{p['rollout'] / (p['setup_once'] + p['rollout'] + p['summary']):.0%} of a "
          "compiled-once case")

    print(f"\n2. whole pipeline (build, roll out, summarise, write the CSV), {n} cases of 200 ms, "
          f"medians of {r} runs, crashes/s:")
    print("   sweep   threads  compile per case  compile once  ratio")
    for label, make in (("side", side), ("free", free)):
        sweep = make(n)
        for threads in (1, 2):
            each = throughput(sweep, threads, r, once=False)
            once = throughput(sweep, threads, r, once=True)
            print(f"   {label:6s}  {threads:7d}  {each:16.1f}  {once:12.1f}  {once / each:5.2f}x")

    m = memory(mem_cases)
    print(f"\n3. RSS of one streamed sweep of {mem_cases} side cases of 20 ms (compiled once, "
          f"2 threads): {m['first']:.0f} MB after {m['first_n']} cases, {m['last']:.0f} MB "
          f"after {mem_cases} ({m['last'] / m['first'] - 1:+.1%}); {m['rate']:.0f} cases/s")
    auto_section(n, r)
    setups_section(n, r)
    print(f"\nload average at the end: {os.getloadavg()[0]:.2f}")
    return 0


# (label, scenario, swept setting, low, high, unit) of section 5
SETUP_SWEEPS = (
    ("side, delta-v", "side", "excitation.delta_v", 15.0, 23.0, "mph"),
    ("side, N-T muscle", "side", "neck.nt.muscle_bending.level", 0.5, 10.0, "ft*lbf"),
    ("frontal, N-T muscle", "frontal", "neck.nt.muscle_bending.level", 0.5, 10.0, "ft*lbf"),
    ("oblique-chest, N-T muscle", "oblique-chest", "neck.nt.muscle_bending.level", 0.5, 10.0,
     "ft*lbf"),
    ("nbdl-12g, N-T muscle", "nbdl-12g", "neck.nt.muscle_bending.level", 0.5, 10.0, "ft*lbf"),
    # a vehicle-driven scenario (sweep.vehicle: a compile per case, the settling kept)
    ("sled-30mph, pulse length", "sled-30mph", "excitation.pulse.duration", 80.0, 120.0, "ms"),
)


def setup_sweep(scenario: str, key: str, low: float, high: float, unit: str,
                cases: int) -> sw.Sweep:
    return sw.parse_sweep({"scenario": scenario, "method": "random", "samples": cases, "seed": 1,
                           "set": {"timestep": "auto"}, "moments": "none", "parameters": {
                               key: {"distribution": "uniform", "low": low, "high": high,
                                     "unit": unit}}})


def setups_section(n: int, r: int) -> None:
    print(f"\n5. a sweep case of each library scenario on auto steps (compiled once): its "
          f"Python set-up (one thread, the median over {max(n, 20)} cases after 5) and the "
          f"whole pipeline on 2 threads ({n} cases, medians of {r} runs):")
    print("   sweep                       set-up ms  crashes/s")
    for label, scenario, key, low, high, unit in SETUP_SWEEPS:
        sweep = setup_sweep(scenario, key, low, high, unit, max(n, 20) + 5)
        adapter = sw.scenario_object(scenario)
        times = []
        for i in range(sweep.size):
            t0 = time.perf_counter()
            adapter.setup(sweep.settings(i), build=compiled.setup_forced_once,
                          own_model=vehicle.setup_case)
            times.append(time.perf_counter() - t0)
        rate = throughput(setup_sweep(scenario, key, low, high, unit, n), 2, r, once=True)
        print(f"   {label:26s}  {median_ms(times[5:]):9.2f}  {rate:9.1f}")


def auto_section(n: int, r: int) -> None:
    from vom_mj.sim.adaptive import DEFAULT_TOLERANCE

    print(f"\n4. error-controlled steps against fixed 0.1 ms steps, whole pipeline, {n} cases of "
          f"200 ms (compiled once), medians of {r} runs, crashes/s:")
    print("   (auto, own: the scenario's own tolerance, side's auto_tolerance 1e-6, free's "
          f"default {DEFAULT_TOLERANCE:g})")
    print(f"   sweep   threads  fixed 0.1 ms  auto, own  ratio  auto {DEFAULT_TOLERANCE:g}  ratio"
          "  auto 1e-6  ratio")
    for label, make in (("side", side), ("free", free)):
        for threads in (1, 2):
            fixed = throughput(make(n), threads, r, once=True)
            own = throughput(make(n, timestep="auto"), threads, r, once=True)
            strict = throughput(make(n, timestep="auto", tolerance=DEFAULT_TOLERANCE), threads,
                                r, once=True)
            loose = throughput(make(n, timestep="auto", tolerance=1e-6), threads, r, once=True)
            print(f"   {label:6s}  {threads:7d}  {fixed:12.1f}  {own:9.1f}  {own / fixed:5.2f}x"
                  f"  {strict:9.1f}  {strict / fixed:5.2f}x  {loose:9.1f}  {loose / fixed:5.2f}x")


if __name__ == "__main__":
    np.seterr(all="ignore")
    sys.exit(main())
