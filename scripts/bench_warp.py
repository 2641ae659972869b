"""GPU throughput of the Warp path (vom_mj.sim.warp_path): occupants per second by number of
worlds, and the float32 accuracy of MuJoCo Warp against the float64 CPU reference path on
head angles.

    .venv/bin/python scripts/bench_warp.py [--worlds 256,1024,4096] [--ms 200] [--h 1e-4]

Each world is a free occupant (Bowman's 50th-percentile male with tensed muscles, each world's
law coefficients scaled at random) starting upright with random joint rates: forced crashes
(the side and frontal scenarios) are refused on the Warp path, which has no exact forcing, so
this measures the free-occupant equivalent of a crash of the same length and step. MuJoCo
Warp 4.0.0 is float32 only: "float64" here is the CPU reference path (laws.reference on CPU
MuJoCo), against which the float32 head angles are compared for the first worlds.

Without a CUDA device it prints why it did not run and exits 0 (nothing is measured).
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--worlds", default="256,1024,4096")
    ap.add_argument("--ms", type=float, default=200.0)
    ap.add_argument("--h", type=float, default=1e-4)
    ap.add_argument("--check", type=int, default=2, help="worlds compared with the CPU path")
    args = ap.parse_args()
    try:
        import warp as wp

        wp.config.quiet = True   # before mujoco_warp's import initialises Warp
        import mujoco_warp  # noqa: F401
    except ImportError as exc:
        print(f"bench_warp: did not run: {exc} (install the gpu extra)")
        return 0
    if not wp.is_cuda_available():
        print("bench_warp: did not run: no CUDA device on this machine; the GPU throughput is "
              "unmeasured (the Warp path's equivalence is tested on the CPU device by "
              "tests/test_warp.py)")
        return 0

    import mujoco

    sys.path.insert(0, "tests")
    import test_warp as t  # the test's occupants and starts (mild, varied, physical_start)

    from vom_mj.laws import kinematics as kin
    from vom_mj.laws import reference as physics
    from vom_mj.sim.warp_path import WarpBatch

    steps = round(args.ms * 1e-3 / args.h)
    print(f"device: {wp.get_device('cuda:0').name}; {args.ms:g} ms at h = {args.h:g} s "
          f"({steps} RK4 steps); MuJoCo Warp float32")
    print(f"{'worlds':>8} {'set-up s':>9} {'run s':>8} {'occupants/s':>12} {'per minute':>11}")
    for nworld in (int(x) for x in args.worlds.split(",")):
        rng = np.random.default_rng(nworld)
        t0 = time.perf_counter()
        m, _, occs, refs = t.batch(t.mild(rng), nworld, rng, timestep=args.h)
        starts = [t.physical_start(m, occ, rng) for occ in occs]
        wb = WarpBatch(m, occs, refs, starts, device="cuda:0")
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
    return 0


if __name__ == "__main__":
    sys.exit(main())
