"""GPU throughput of the Warp path (vom_mj.sim.warp_path): occupants per second by number of
worlds, and the float32 accuracy of MuJoCo Warp against the float64 CPU reference path on
head angles.

    .venv/bin/python scripts/bench_warp.py [--worlds 256,1024,4096] [--ms 200] [--h 1e-4]

First the bare batch: each world a free occupant (Bowman's 50th-percentile male with tensed
muscles, each world's law coefficients scaled at random) starting upright with random joint
rates. MuJoCo Warp 4.0.0 is float32 only: "float64" here is the CPU reference path
(laws.reference on CPU MuJoCo), against which the float32 head angles are compared for the
first worlds.

Then `vom sweep --engine warp` as a user runs it, whole pipeline, against the local engine on 2
threads, with the crossover (the number of cases above which the GPU beats the 2 CPU threads):
the side-200 example at 200 ms (the issue's side crashes, the chest forced in six coordinates
by sim.warp_forcing) and the free-200 example, each resampled to --sweep-cases.

Without a CUDA device it prints why it did not run and exits 0 (nothing is measured);
--device cpu smoke-runs the script on Warp's CPU device (slow: minutes for a few cases).
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--worlds", default="256,1024,4096")
    ap.add_argument("--ms", type=float, default=200.0)
    ap.add_argument("--h", type=float, default=1e-4)
    ap.add_argument("--check", type=int, default=2, help="worlds compared with the CPU path")
    ap.add_argument("--sweep-cases", default="256,2048",
                    help="sizes of the `vom sweep --engine warp` runs (the free-200 example "
                    "resampled), for its throughput and the crossover with the local engine")
    ap.add_argument("--cpu-cases", type=int, default=64,
                    help="cases of the local-engine run (2 threads) the crossover is taken from")
    ap.add_argument("--device", default="cuda:0",
                    help="Warp device (cpu: a smoke run of this script, not a measurement)")
    args = ap.parse_args()
    try:
        import warp as wp

        wp.config.quiet = True   # before mujoco_warp's import initialises Warp
        wp.config.log_level = max(wp.config.log_level, wp.LOG_WARNING)   # no kernel timings
        import mujoco_warp  # noqa: F401
    except ImportError as exc:
        print(f"bench_warp: did not run: {exc} (install the gpu extra)")
        return 0
    if args.device.startswith("cuda") and not wp.is_cuda_available():
        print("bench_warp: did not run: no CUDA device on this machine; the GPU throughput is "
              "unmeasured (the Warp path's equivalence is tested on the CPU device by "
              "tests/test_warp.py and tests/test_warp_sweep.py)")
        return 0

    import mujoco

    sys.path.insert(0, "tests")
    import test_warp as t  # the test's occupants and starts (mild, varied, physical_start)

    from vom_mj.laws import kinematics as kin
    from vom_mj.laws import reference as physics
    from vom_mj.sim.warp_path import WarpBatch

    steps = round(args.ms * 1e-3 / args.h)
    print(f"device: {wp.get_device(args.device).name}; {args.ms:g} ms at h = {args.h:g} s "
          f"({steps} RK4 steps); MuJoCo Warp float32")
    print(f"{'worlds':>8} {'set-up s':>9} {'run s':>8} {'occupants/s':>12} {'per minute':>11}")
    for nworld in (int(x) for x in args.worlds.split(",")):
        rng = np.random.default_rng(nworld)
        t0 = time.perf_counter()
        m, _, occs, refs = t.batch(t.mild(rng), nworld, rng, timestep=args.h)
        starts = [t.physical_start(m, occ, rng) for occ in occs]
        wb = WarpBatch(m, occs, refs, starts, device=args.device)
        wb.run(1, every=1)
        wb.set_state(starts)
        wp.synchronize()
        t1 = time.perf_counter()
        res = wb.run(steps, every=steps)
        wp.synchronize()
        run = time.perf_counter() - t1
        print(f"{nworld:>8} {t1 - t0:>9.1f} {run:>8.2f} {nworld / run:>12.0f} "
              f"{60 * nworld / run:>11.0f}")
    head = physics.Layout.of(m, occs[0]).head
    worst = 0.0
    for w in range(min(args.check, nworld)):
        d = mujoco.MjData(m)
        d.qpos[:], d.qvel[:], d.act[:] = starts[w].qpos, starts[w].qvel, starts[w].act
        with physics.Laws(m, occs[w], refs[w]).install():
            for _ in range(steps):
                mujoco.mj_step(m, d)
        want = kin.euler_from_matrix(kin.bowman_matrix(d.xmat[head]))
        d.qpos[:] = res["qpos"][w, -1]
        mujoco.mj_kinematics(m, d)
        got = kin.euler_from_matrix(kin.bowman_matrix(d.xmat[head]))
        worst = max(worst, float(np.degrees(np.max(np.abs(got - want)))))
    print(f"head angles, float32 MuJoCo Warp vs float64 CPU reference, {args.check} worlds: "
          f"max difference {worst:.3g} deg")
    sweep_throughput(args)
    return 0


def sweep_throughput(args) -> None:
    """`vom sweep --engine warp` as a user runs it (build, batched run, summaries, table) on
    the side-200 example (the issue's 200 ms side crashes: the chest forced in six
    coordinates, duration set to 200 ms) and the free-200 one, resampled, against the local
    engine on 2 threads, and the crossover."""
    for name, fixed in (("side-200", (("duration", 0.2),)), ("free-200", ())):
        example_throughput(args, name, fixed)


def example_throughput(args, name: str, fixed: tuple) -> None:
    """One example's throughput and crossover: the number of cases above which the warp
    engine's time (a fixed cost plus a cost per case, fitted to the two largest runs) is below
    the local engine's."""
    import dataclasses
    import tempfile
    from pathlib import Path

    from vom_mj.crash import sweep as sw

    example = sw.load_sweep(Path(__file__).parents[1] / f"examples/sweeps/{name}.toml")
    example = dataclasses.replace(example, fixed=tuple(dict(example.fixed, **dict(fixed)).items()))

    def timed(engine: str, cases: int, **options) -> float:
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            sw.run_sweep(dataclasses.replace(example, samples=cases), Path(tmp) / "t.csv",
                         engine=engine, progress=False, **options)
            return time.perf_counter() - t0

    sizes = [int(x) for x in args.sweep_cases.split(",")]
    timed("warp", min(sizes), device=args.device, threads=os.cpu_count() or 1)  # compile
    warp = {n: timed("warp", n, device=args.device, threads=os.cpu_count() or 1)
            for n in sizes}
    local = timed("local", args.cpu_cases, threads=2)
    cpu_rate = args.cpu_cases / local
    print(f"\nvom sweep, 200 ms crashes (examples/sweeps/{name}.toml resampled), whole "
          f"pipeline: local engine, 2 threads, {args.cpu_cases} cases: {cpu_rate:.1f} "
          "crashes/s")
    for n, t in warp.items():
        print(f"   --engine warp --device {args.device}, {n} cases: {t:.1f} s, "
              f"{n / t:.1f} crashes/s ({60 * n / t:.0f} per minute)")
    t64 = timed("warp", 4, device=args.device, precision="float64")
    print(f"   --engine warp --precision float64 (CPU MuJoCo, laws as Warp kernels on "
          f"{args.device}), 4 cases: {4 / t64:.2f} crashes/s")
    if len(sizes) >= 2:
        (n1, t1), (n2, t2) = sorted(warp.items())[-2:]
        per_case = (t2 - t1) / (n2 - n1)
        fixed = t1 - per_case * n1
        if per_case < 1 / cpu_rate:
            cross = max(fixed, 0.0) / (1 / cpu_rate - per_case)
            print(f"   crossover: the warp engine beats 2 CPU threads above ~{cross:.0f} cases "
                  f"(fixed cost {fixed:.1f} s, {per_case * 1e3:.2f} ms per case)")
        else:
            print(f"   crossover: none (the warp engine's {per_case * 1e3:.2f} ms per case is "
                  f"not below the local engine's {1e3 / cpu_rate:.2f} ms)")


if __name__ == "__main__":
    sys.exit(main())
