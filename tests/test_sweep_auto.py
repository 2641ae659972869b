"""Sweeps with error-controlled steps (timestep = "auto"): the C stepper's sensors at every
accepted step, a hard free-release case against a fine fixed-step run, a forced library
scenario on its prescription, and the refusals (a tolerance without "auto", the reference
path, the warp engine)."""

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
from vom_mj.crash.sweep import cases
from vom_mj.crash.sweep.scenarios import FULL, scenario_object
from vom_mj.sim import adaptive

FREE_200 = "examples/sweeps/free-200.toml"
HEAD_REL = [f"head_rel_{a}_{e}" for a in ("yaw", "pitch", "roll") for e in ("min", "max")]


def free_sweep(**sets) -> sw.Sweep:
    base = sw.load_sweep(FREE_200)
    return dataclasses.replace(base, fixed=tuple({**dict(base.fixed), **sets}.items()))


def test_stepper_records_the_sensors_of_every_accepted_step():
    # the rows' sensordata must be what mj_forward gives at the recorded states: summary head
    # sensors and the plugin's per-law moment sensors (stops entered within 30 ms here)
    setup = scenario_object("free").setup({"timestep": "auto", "duration": 0.03,
                                           "head_roll_rate": 50.0, "muscle_level": 0.5})
    m, d = setup.model, mujoco.MjData(setup.model)
    mujoco.mj_setState(m, d, setup.state, FULL)
    steps = adaptive.run_adaptive(m, d, setup.duration, setup.tolerance, sensors=True)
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
