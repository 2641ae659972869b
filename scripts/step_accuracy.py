"""Accuracy of error-controlled steps (timestep = "auto"): per library scenario, the largest
head-angle difference of an auto run against a fixed h = 0.025 ms run and against the
scenario's own fixed step, the accepted and rejected steps and the run times.

    .venv/bin/python scripts/step_accuracy.py [--tolerance 1e-6 ...] [--only side ...]
                                              (default: each scenario's own auto_tolerance)
                                              [--norm rms] [--repeats 3] [--markdown]

Head angles: the head's inertial yaw, pitch and roll in Bowman's conventions (SPEC §2;
vom_mj.laws.kinematics.euler_from_matrix of the head's Bowman matrix), degrees, made
continuous (record.body_euler); the auto run is resampled onto the reference's times
(sim.adaptive.resample, cubic Hermite), the fixed run compared at its own times. Run times
are Simulation.run medians (the stepper in C for auto; mujoco.rollout in chunks for fixed, as
`vom run` takes them), one thread. Every auto run is checked with check_prescription.
Not a test: a measurement (the README's "timestep = auto" table comes from it).
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

import mujoco
import numpy as np

from vom_mj.crash import scenario as scenario_lib
from vom_mj.report.record import body_euler
from vom_mj.sim import adaptive
from vom_mj.sim.simulate import PrescriptionDeviation, check_prescription

REFERENCE_STEP = 2.5e-5


def head_angles(m: mujoco.MjModel, qpos: np.ndarray) -> np.ndarray:
    """Head yaw, pitch, roll (deg, Bowman, continuous) for each row of qpos."""
    return np.degrees(body_euler(m, qpos, "head"))


EXTRA_SETS: list[str] = []  # --set KEY=VALUE for every run (e.g. duration=0.2)


def prepared(name: str, sets: list[str]):
    scn = scenario_lib.load(name, ["comparison=false", "video=false", *EXTRA_SETS, *sets])
    return scn, scenario_lib.prepare(scn)


def timed_run(sim, duration: float, repeats: int, **options):
    """(trajectory of the last run, median wall time s) of `repeats` runs from the start."""
    start = (sim.d.qpos.copy(), sim.d.qvel.copy(), sim.d.act.copy(), sim.d.time)
    times, traj = [], None
    for _ in range(repeats):
        sim.set_state(*start)
        t0 = time.perf_counter()
        traj = sim.run(duration, **options)
        times.append(time.perf_counter() - t0)
    return traj, statistics.median(times)


def measure(name: str, tolerance: float | None, repeats: int, norm: str, method: str,
            pi: bool = False) -> dict:
    """One scenario's row; tolerance None: the scenario's own (auto_tolerance or the default)."""
    scn, fixed = prepared(name, [])
    _, ref = prepared(name, [f"timestep={REFERENCE_STEP!r}"])
    rtraj = ref.sim.run(scn.duration)
    h_ref = head_angles(ref.sim.m, rtraj.qpos)
    ftraj, t_fixed = timed_run(fixed.sim, scn.duration, repeats)
    ratio = round(scn.timestep / REFERENCE_STEP)
    h_fixed = head_angles(fixed.sim.m, ftraj.qpos)
    try:
        _, auto = prepared(name, ["timestep=\"auto\""] +
                           ([] if tolerance is None else [f"tolerance={tolerance!r}"]))
    except scenario_lib.ScenarioError as exc:  # a kind that cannot take auto steps
        return {"scenario": name, "skipped": str(exc).split(": ", 2)[-1]}
    if getattr(auto.sim, "tolerance", None) is None:
        return {"scenario": name, "skipped": f"{type(auto.sim).__name__} takes fixed steps only"}
    atraj, t_auto = timed_run(auto.sim, scn.duration, repeats, norm=norm, method=method,
                              pi=pi)
    try:
        worst = max(check_prescription(auto.forcing, auto.sim.m, atraj, where=name).values())
    except PrescriptionDeviation as exc:
        worst = exc.peak if exc.peak is not None else exc.deviation
    on_ref = atraj.resampled(auto.sim.m, rtraj.time)
    on_fixed = atraj.resampled(auto.sim.m, ftraj.time)
    h_auto = head_angles(auto.sim.m, on_ref.qpos)
    return {"scenario": name, "tolerance": auto.scenario.tolerance,
            "duration_ms": scn.duration * 1e3, "fixed_h_ms": scn.timestep * 1e3,
            "auto_vs_ref": float(np.abs(h_auto - h_ref).max()),
            "auto_vs_fixed": float(np.abs(head_angles(auto.sim.m, on_fixed.qpos) - h_fixed).max()),
            "fixed_vs_ref": float(np.abs(h_fixed - h_ref[::ratio]).max()),
            "accepted": atraj.history.accepted, "rejected": atraj.history.rejections,
            "fixed_steps": len(ftraj.time) - 1, "auto_ms": t_auto * 1e3, "fixed_ms": t_fixed * 1e3,
            "prescription": worst}


HEAD = ("scenario", "tolerance", "ms", "fixed h", "auto vs 0.025 ms", "auto vs fixed", "fixed vs 0.025 ms",
        "accepted", "rejected", "fixed steps", "auto run", "fixed run", "forcing dev")


def row_cells(r: dict) -> list[str]:
    return [r["scenario"], f"{r['tolerance']:g}", f"{r['duration_ms']:.0f}", f"{r['fixed_h_ms']:g} ms",
            f"{r['auto_vs_ref']:.4f} deg", f"{r['auto_vs_fixed']:.4f} deg",
            f"{r['fixed_vs_ref']:.4f} deg", str(r["accepted"]), str(r["rejected"]),
            str(r["fixed_steps"]), f"{r['auto_ms']:.1f} ms", f"{r['fixed_ms']:.1f} ms",
            f"{r['prescription']:.1e}"]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tolerance", type=float, nargs="+", default=[None],
                    help="tolerances to measure (default: each scenario's own)")
    ap.add_argument("--only", nargs="+", default=None, help="scenario names (default: all)")
    ap.add_argument("--norm", default=adaptive.NORMS[adaptive.DEFAULT_NORM],
                    choices=adaptive.NORMS)
    ap.add_argument("--method", default=adaptive.DEFAULT_METHOD, choices=adaptive.METHODS)
    ap.add_argument("--spacing", type=float, default=None,
                    help="knot spacing (s) of the auto runs' sampled forcing, every kind "
                         "(default: adaptive.knot_spacing, by kind)")
    ap.add_argument("--pi", action="store_true", help="PI step control (default: the error "
                    "ratio alone, which rejected as few steps here)")
    ap.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                    help="a scenario setting for every run (e.g. duration=0.2)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--markdown", action="store_true", help="print a markdown table")
    args = ap.parse_args()
    if args.spacing is not None:
        adaptive.FORCING_SPACING = adaptive.ANALYTIC_SPACING = args.spacing
    EXTRA_SETS[:] = args.sets
    names = args.only or scenario_lib.builtin_names()
    skipped = []
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f}; MuJoCo "
          f"{mujoco.__version__}; pair {args.method}, error norm {args.norm}, forcing knots every "
          + (f"{args.spacing * 1e6:g} us" if args.spacing is not None else
             f"{adaptive.ANALYTIC_SPACING * 1e6:g} us (analytic), "
             f"{adaptive.FORCING_SPACING * 1e6:g} us (other)")
          + f"; run times: medians of {args.repeats}")
    for tol in args.tolerance:
        rows = [measure(name, tol, max(args.repeats, 1), args.norm, args.method,
                        args.pi) for name in names]
        skipped = [r for r in rows if "skipped" in r]
        rows = [r for r in rows if "skipped" not in r]
        which = "each scenario's own" if tol is None else f"{tol:g}"
        print(f"\ntolerance {which}: largest head-angle difference (yaw, pitch, roll), steps, "
              "Simulation.run time")
        if args.markdown:
            print("| " + " | ".join(HEAD) + " |")
            print("|" + "---|" * len(HEAD))
            for r in rows:
                print("| " + " | ".join(row_cells(r)) + " |")
        else:
            widths = [max(len(h), *(len(row_cells(r)[i]) for r in rows)) for i, h in enumerate(HEAD)]
            print("  ".join(h.ljust(w) for h, w in zip(HEAD, widths)))
            for r in rows:
                print("  ".join(c.ljust(w) for c, w in zip(row_cells(r), widths)))
        worst = max(r["auto_vs_ref"] for r in rows)
        dev = max(r["prescription"] for r in rows)
        print(f"worst auto vs 0.025 ms: {worst:.4f} deg (target 0.01 deg: "
              f"{'met' if worst <= 0.01 else 'missed'}); worst forcing deviation {dev:.2g} "
              "(check_prescription allows 1e-6 (1 + max |q|))")
        for r in skipped:
            print(f"not measured: {r['scenario']} ({r['skipped']})")
    print(f"\nload average at the end: {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
