"""Sweeps with error-controlled steps (timestep = "auto"): the C stepper's sensors at every
accepted step, a hard free-release case against a fine fixed-step run, a forced library
scenario on its prescription, the extremes found between accepted steps (between.py), and
the refusals (a tolerance without "auto", the reference path, the warp engine)."""

from __future__ import annotations

import csv
import dataclasses
import math

import click
import mujoco
import numpy as np
import pytest
from click.testing import CliRunner

from vom_mj.cli import main
from vom_mj.crash import sweep as sw
from vom_mj.crash.sweep import between, cases
from vom_mj.crash.sweep.scenarios import FULL, scenario_object
from vom_mj.sim import adaptive
from vom_mj.sim.simulate import thread_rollout

FREE_200 = "examples/sweeps/free-200.toml"
HEAD_REL = [f"head_rel_{a}_{e}" for a in ("yaw", "pitch", "roll") for e in ("min", "max")]


def free_sweep(**sets) -> sw.Sweep:
    base = sw.load_sweep(FREE_200)
    return dataclasses.replace(base, fixed=tuple({**dict(base.fixed), **sets}.items()))


def free_release_steps(duration: float):
    """A free release (50 rad/s head roll, muscles at half) on auto steps, with its sensors."""
    setup = scenario_object("free").setup({"timestep": "auto", "duration": duration,
                                           "head_roll_rate": 50.0, "muscle_level": 0.5})
    m, d = setup.model, mujoco.MjData(setup.model)
    mujoco.mj_setState(m, d, setup.state, FULL)
    return setup, adaptive.run_adaptive(m, d, setup.duration, setup.tolerance, sensors=True)


def test_stepper_records_the_sensors_of_every_accepted_step():
    # the rows' sensordata must be what mj_forward gives at the recorded states: summary head
    # sensors and the plugin's per-law moment sensors (stops entered within 30 ms here)
    setup, steps = free_release_steps(0.03)
    m = setup.model
    assert steps.sensordata.shape == (steps.time.size, m.nsensordata) and steps.time.size > 20
    check = mujoco.MjData(m)
    worst = 0.0
    for k in range(steps.time.size):
        check.time = steps.time[k]
        check.qpos[:], check.qvel[:], check.act[:] = steps.qpos[k], steps.qvel[k], steps.act[k]
        mujoco.mj_forward(m, check)
        scale = 1.0 + np.abs(check.sensordata)
        worst = max(worst, float(np.max(np.abs(steps.sensordata[k] - check.sensordata) / scale)))
    assert worst < 1e-9
    assert np.max(np.abs(steps.sensordata)) > 1.0  # the moments are there, not zeros


def test_auto_case_of_a_hard_free_release_matches_a_fine_fixed_run():
    # free-200 case 12 (roll rate ~43 rad/s into the neck stops), 100 ms: the head-relative
    # extremes against h = 12.5 us. Measured: auto 0.0007 deg (40 ms a case), the fixed 0.1 ms
    # default 0.0177 deg, so 0.005 deg tells them apart.
    auto = cases.run_case(free_sweep(timestep="auto", duration=0.1), 12)
    fine = cases.run_case(free_sweep(timestep=1.25e-5, duration=0.1), 12)
    assert auto["status"] == "ok" and fine["status"] == "ok"
    worst = max(abs(auto[k] - fine[k]) for k in HEAD_REL)
    assert math.degrees(worst) < 0.005
    assert auto["head_omega_peak"] == pytest.approx(fine["head_omega_peak"], rel=1e-3)
    assert auto["nh.M_stop_peak"] == pytest.approx(fine["nh.M_stop_peak"], rel=0.02)
    assert 100 < auto["steps.accepted"] < 1000 and auto["steps.rejected"] >= 0


def test_auto_sweep_runs_forced_side_on_its_prescription():
    # the library's side impact (six forced coordinates, tables on the variable steps' knots):
    # every accepted step on the prescription (cases._check_forced), and the summary near a
    # fine fixed run's
    sweep = sw.parse_sweep({"scenario": "side", "method": "grid", "moments": "none",
                            "set": {"duration": 0.03},
                            "parameters": {"timestep": {"values": ["auto", 2.5e-5]}}})
    auto, fine = (cases.run_case(sweep, i) for i in range(2))
    assert auto["status"] == "ok" and fine["status"] == "ok", (auto["reason"], fine["reason"])
    assert auto["steps.accepted"] < 300
    worst = max(abs(auto[k] - fine[k]) for k in HEAD_REL)
    assert math.degrees(worst) < 0.005


def _side_impacts(**sets) -> sw.Sweep:
    # 200 ms side impacts at random speed changes (scripts/bench_sweep.py's sweep)
    return sw.parse_sweep({"scenario": "side", "method": "random", "samples": 4, "seed": 1,
                           "set": {"duration": 0.2, **sets}, "moments": "none",
                           "parameters": {"excitation.delta_v": {
                               "distribution": "uniform", "low": 15.0, "high": 23.0,
                               "unit": "mph"}}})


def test_extremes_between_accepted_steps_are_found(monkeypatch):
    # case 3 on side's own tolerance (1e-6) holds its head-to-chest extremes to an h = 25 us run
    fine = cases.run_case(_side_impacts(timestep=2.5e-5), 3)
    auto = cases.run_case(_side_impacts(timestep="auto"), 3)
    assert math.degrees(max(abs(auto[k] - fine[k]) for k in HEAD_REL)) < 0.005
    # What the added rows are for, on a looser tolerance (longer steps): each case's extremes
    # against those of its own motion between the steps (the steps' cubic Hermite every 20 us,
    # the sensors there). Where an accepted step lands beside an extreme depends on round-off
    # (a change of the forcing's sums moved side-1e-6's case 3 from 0.012 to 0.002 deg), so the
    # four cases are taken together. Measured: the steps alone 0.0026-0.0045 deg short, with the
    # added rows 0.00012-0.0002 deg.
    sweep = _side_impacts(timestep="auto", tolerance=1e-5)
    real = between.refined
    seen = {}

    def spy(m, d, steps, traj, sensors, values, roller):
        seen.update(m=m, d=d, steps=steps, traj=traj, roller=roller)
        return real(m, d, steps, traj, sensors, values, roller)

    def alone_rows(m, d, steps, traj, sensors, values, roller):
        return steps.time, traj, sensors

    from vom_mj.crash.sweep.scenarios import full_states, sensors_at

    miss_added, miss_alone = [], []
    for i in range(4):
        monkeypatch.setattr(between, "refined", spy)
        with_rows = cases.run_case(sweep, i)
        setup = cases._setup_case(sweep, i, "plugin")
        m, steps = seen["m"], seen["steps"]
        t = np.arange(0.0, steps.time[-1], 2e-5)
        dense = full_states(m, seen["traj"][0], t, *adaptive.resample(m, steps, t))
        truth = cases.summarize(setup, dense, sensors_at(m, seen["d"], dense, seen["roller"]),
                                moments="none", times=t)
        monkeypatch.setattr(between, "refined", alone_rows)
        alone = cases.run_case(sweep, i)
        assert with_rows["status"] == alone["status"] == "ok"
        assert with_rows["steps.accepted"] == alone["steps.accepted"]
        for k in HEAD_REL:  # the added rows can only widen the steps' own extremes
            assert (with_rows[k] <= alone[k]) if k.endswith("_min") else (with_rows[k] >= alone[k])
        miss_added.append(math.degrees(max(abs(with_rows[k] - truth[k]) for k in HEAD_REL)))
        miss_alone.append(math.degrees(max(abs(alone[k] - truth[k]) for k in HEAD_REL)))
    assert max(miss_alone) > 0.002 and max(miss_added) < min(0.001, 0.2 * max(miss_alone))


def test_added_rows_are_the_interpolated_states_with_their_own_sensors():
    setup, steps = free_release_steps(0.05)
    m = setup.model
    traj = np.repeat(setup.state[None], steps.time.size, axis=0)
    traj[:, 0], traj[:, 1:1 + m.nq] = steps.time, steps.qpos
    traj[:, 1 + m.nq:1 + m.nq + m.nv] = steps.qvel
    traj[:, 1 + m.nq + m.nv:1 + m.nq + m.nv + m.na] = steps.act
    values = cases.channels(setup, traj, steps.sensordata)
    spans = between.intervals(values, steps.time.size)
    assert spans == sorted(set(spans)) and all(b == a + 1 for a, b in spans)
    times, rows, sensed = between.refined(m, mujoco.MjData(m), steps, traj, steps.sensordata,
                                          values, thread_rollout())
    assert times.size == steps.time.size + between.POINTS * len(spans)
    assert np.all(np.diff(times) > 0) and np.isin(steps.time, times).all()
    np.testing.assert_array_equal(rows[:, 0], times)
    added = ~np.isin(times, steps.time)
    qpos, qvel, act = adaptive.resample(m, steps, times[added])
    np.testing.assert_array_equal(rows[added, 1:1 + m.nq], qpos)
    np.testing.assert_array_equal(rows[added, 1 + m.nq:1 + m.nq + m.nv], qvel)
    np.testing.assert_array_equal(rows[added, 1 + m.nq + m.nv:1 + m.nq + m.nv + m.na], act)
    check = mujoco.MjData(m)
    worst = 0.0
    for k in np.flatnonzero(added):  # each added row's sensors are mj_forward's at its state
        mujoco.mj_setState(m, check, rows[k], FULL)
        mujoco.mj_forward(m, check)
        worst = max(worst, float(np.max(np.abs(sensed[k] - check.sensordata)
                                        / (1.0 + np.abs(check.sensordata)))))
    assert worst < 1e-12
    assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4  # put back


def test_auto_sweep_on_two_threads_gives_the_one_thread_rows():
    # the stepper releases the GIL and keeps nothing global: threads side by side give the
    # same numbers, to the digit
    sweep = free_sweep(timestep="auto", duration=0.03)

    def rows(threads):
        got = [r for chunk in sw.run_local(sweep, threads=threads, indices=range(4)) for r in chunk]
        return [(r["case"], r["head_rel_roll_max"], r["steps.accepted"]) for r in got]

    assert rows(2) == rows(1)


def test_tolerance_without_auto_and_auto_off_the_plugin_path_are_refused():
    free = scenario_object("free")
    key, message = free.check({"tolerance": 1e-6})
    assert key == "tolerance" and 'only with timestep = "auto"' in message
    key, message = free.check({"timestep": "auto", "tolerance": 0.5})
    assert key == "tolerance" and "allowed range is [1e-12, 0.01]" in message
    with pytest.raises(ValueError, match="plugin path only"):
        free.setup({"timestep": "auto", "duration": 0.01}, path="reference")


def test_warp_engine_refuses_auto_sweeps():
    pytest.importorskip("mujoco_warp")
    from vom_mj.crash.sweep import warp_engine

    with pytest.raises(click.UsageError, match="error-controlled steps"):
        warp_engine.check(free_sweep(timestep="auto", duration=0.01), device="cpu")


SPEC = """scenario = "free"
method = "grid"
[set]
duration = 0.02
[parameters]
timestep = { values = ["auto", 0.0001] }
head_roll_rate = { values = [20.0, 45.0] }
"""


def test_vom_sweep_writes_auto_and_fixed_rows_and_refuses_the_reference_path(tmp_path):
    spec = tmp_path / "mix.toml"
    spec.write_text(SPEC, encoding="utf-8")
    out = tmp_path / "t.csv"
    res = CliRunner().invoke(main, ["sweep", str(spec), "--out", str(out), "--threads", "2"])
    assert res.exit_code == 0, res.output
    rows = list(csv.DictReader(out.open(encoding="utf-8")))
    assert [r["in.timestep"] for r in rows] == ["auto", "auto", "0.0001", "0.0001"]
    assert all(r["status"] == "ok" for r in rows)
    assert int(rows[1]["steps.accepted"]) > 0 and rows[3]["steps.accepted"] == ""
    # the same case on both steps: the head-relative roll extreme within 0.01 deg
    assert abs(float(rows[1]["max.head_rel_roll (deg)"])
               - float(rows[3]["max.head_rel_roll (deg)"])) < 0.01
    refused = tmp_path / "r.csv"
    res = CliRunner().invoke(main, ["sweep", str(spec), "--out", str(refused), "--path",
                                    "reference"])
    assert res.exit_code == 2 and "error-controlled steps" in res.output
    assert not refused.exists()
