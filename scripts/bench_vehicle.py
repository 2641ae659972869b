#!/usr/bin/env python3
"""Benchmark: a 150 ms crash driven by the pulse alone (frontal-pulse: the seated occupant, the
sedan's seat, belts and seven surfaces, the vehicle forced) against today's forced `side` run,
both on the plugin path, one thread, in one process; medians of repeated runs from the same
start state (the settling is done once, before the timing). Issue 12's number: the pulse-driven
run within 3x the forced run's cost.

    .venv/bin/python scripts/bench_vehicle.py [--repeats 9]
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

from vom_mj.crash import scenario as S


def timings(name: str, duration: float, repeats: int) -> tuple[float, int]:
    prep = S.prepare(S.load(name, [f"duration={duration}"]))
    d = prep.sim.d
    start = (d.qpos.copy(), d.qvel.copy(), d.act.copy(), d.plugin_state.copy())
    out = []
    for _ in range(repeats):
        d.qpos[:], d.qvel[:], d.act[:], d.plugin_state[:] = start
        d.time = 0.0
        t = time.perf_counter()
        traj = prep.sim.run(duration)
        out.append(time.perf_counter() - t)
    return statistics.median(out), traj.time.size - 1


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeats", type=int, default=9)
    args = parser.parse_args()
    print(f"machine: {os.cpu_count()} cores; load {os.getloadavg()[0]:.2f}")
    base, steps = timings("side", 0.15, args.repeats)
    pulse, psteps = timings("frontal-pulse", 0.15, args.repeats)
    print(f"side (forced chest), 150 ms, {steps} steps: {base * 1e3:.1f} ms "
          f"({base / steps * 1e6:.1f} us/step)")
    print(f"frontal-pulse (vehicle pulse alone), 150 ms, {psteps} steps: {pulse * 1e3:.1f} ms "
          f"({pulse / psteps * 1e6:.1f} us/step)")
    print(f"ratio {pulse / base:.2f} (issue 12: <= 3)")


if __name__ == "__main__":
    main()
