"""Sweeps: sweep-file validation, case generation, the summary against an independent
computation, failure recording, determinism, and local vs Dask engines giving one table."""

from __future__ import annotations

import csv
import itertools
import math
import re
from pathlib import Path

import mujoco
import numpy as np
import pytest
from click.testing import CliRunner

from vom_mj.cli import main
from vom_mj.crash import sweep as sw
from vom_mj.crash.sweep import scenarios as sw_scenarios
from vom_mj.crash.sweep.cases import _RUN_FLAGS
from vom_mj.model import registration
from vom_mj.sim import timers
from vom_mj.sim.simulate import thread_rollout

# The plugin path where its library is built, else the Python reference (one case per rollout
# call). (Importing vom_mj.model.plugin always succeeds: the library is loaded when first used.)
PATH = "plugin" if registration.library_path().exists() else "reference"


def doc(**over):
    base = {
        "scenario": "free",
        "method": "grid",
        "set": {"duration": 0.01},
        "parameters": {"stop_scale": {"values": [0.5, 1.0]}},
    }
    base.update(over)
    return base


def read_table(path: Path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


# ---------------------------------------------------------------------------------------------
# Validation: rejected before any case runs, naming the key and what is allowed


@pytest.mark.parametrize("bad, key, words", [
    (doc(colour="red"), "colour", "allowed keys are"),
    (doc(scenario="no-such-scenario"), "scenario", "neither a built-in"),
    (doc(method="sobol"), "method", "grid, random"),
    (doc(parameters={"stiffness": {"values": [1, 2]}}), "parameters.stiffness",
     "unknown scenario parameter"),
    (doc(set={"durat": 0.1}), "set.durat", "unknown scenario parameter"),
    (doc(parameters={}), "parameters", "at least one"),
    (doc(parameters={"stop_scale": {"values": []}}), "parameters.stop_scale.values",
     "non-empty list"),
    (doc(parameters={"stop_scale": {"low": 2.0, "high": 1.0, "num": 3}}),
     "parameters.stop_scale", "empty range"),
    (doc(parameters={"stop_scale": {"low": 1.0, "high": 2.0, "num": 0}}),
     "parameters.stop_scale.num", ">= 1"),
    (doc(parameters={"stop_scale": {"low": 1.0, "high": 2.0}}), "parameters.stop_scale",
     "missing key 'num'"),
    (doc(parameters={"stop_scale": {"values": [1], "step": 2}}),
     "parameters.stop_scale.step", "unknown key"),
    (doc(parameters={"stop_scale": {"distribution": "uniform", "low": 0, "high": 1}}),
     "parameters.stop_scale.distribution", "unknown key; a grid parameter takes"),
    (doc(method="random", samples=4,
         parameters={"stop_scale": {"distribution": "gamma", "low": 0, "high": 1}}),
     "parameters.stop_scale.distribution", "uniform, loguniform, normal, choice"),
    (doc(method="random", samples=4,
         parameters={"stop_scale": {"distribution": "uniform", "low": 1.0, "high": 1.0}}),
     "parameters.stop_scale", "empty range"),
    (doc(method="random", samples=4,
         parameters={"stop_scale": {"distribution": "loguniform", "low": 0.0, "high": 1.0}}),
     "parameters.stop_scale.low", "low > 0"),
    (doc(method="random", samples=4,
         parameters={"stop_scale": {"distribution": "normal", "mean": 1.0, "std": -1.0}}),
     "parameters.stop_scale.std", "> 0"),
    (doc(method="random", samples=4,
         parameters={"stop_scale": {"distribution": "normal", "mean": 1.0}}),
     "parameters.stop_scale", "missing key 'std'"),
    (doc(method="random", samples=4,
         parameters={"stop_scale": {"distribution": "uniform", "low": 0.5, "high": 2,
                                    "mean": 1}}),
     "parameters.stop_scale.mean", "it takes low, high"),
    (doc(method="random", parameters={"stop_scale": {"values": [1, 2]}}), "samples", "missing"),
    (doc(method="random", samples=0, parameters={"stop_scale": {"values": [1, 2]}}),
     "samples", ">= 1"),
    (doc(seed=3), "seed", "only for method"),
    (doc(set={"stop_scale": 1.0}), "set.stop_scale", "give it once"),
    (doc(parameters={"stop_scale": {"low": "a", "high": 2.0, "num": 2}}),
     "parameters.stop_scale.low", "not a finite number"),
    (doc(parameters={"stop_scale": {"low": {"x": 1}, "high": 2.0, "num": 2}}),
     "parameters.stop_scale.low", "not a finite number"),
    (doc(parameters=[1, 2]), "parameters", "expected a table of settings"),
    (doc(method="random", samples=2,
         parameters={"stop_scale": {"distribution": {"bad": 1}, "low": 0, "high": 1}}),
     "parameters.stop_scale.distribution", "is not a known distribution"),
    (doc(set={"duration": {"x": 1}}), "set.duration", "expected a number"),
    (doc(method="random", samples=-5, parameters={"stop_scale": {"values": [1, 2]}}),
     "samples", ">= 1"),
    (doc(method="random", samples=10**9, parameters={"stop_scale": {"values": [1, 2]}}),
     "samples", "at most 10,000,000 cases"),
    (doc(parameters={"stop_scale": {"low": 1.0, "high": 2.0, "num": 10**7}}),
     "parameters.stop_scale.num", "at most 1,000,000 values"),
])
def test_malformed_sweep_is_rejected_naming_the_key(bad, key, words):
    with pytest.raises(sw.SweepFileError) as info:
        sw.parse_sweep(bad, source="t.toml")
    assert info.value.key == key
    assert str(info.value).startswith(f"t.toml: {key}: ")
    assert words in str(info.value)


def test_unknown_key_message_lists_the_allowed_scenario_settings():
    with pytest.raises(sw.SweepFileError) as info:
        sw.parse_sweep(doc(parameters={"stiffness": {"values": [1]}}), source="t.toml")
    for allowed in sw.FreeRelease.SETTINGS:
        assert allowed in str(info.value)


def test_cli_rejects_a_malformed_file_before_running_anything(tmp_path):
    spec = tmp_path / "bad.toml"
    spec.write_text('scenario = "free"\n[parameters]\nstop_scale = { distribution = '
                    '"uniform", low = 2.0, high = 1.0 }\n')
    out = tmp_path / "t.csv"
    res = CliRunner().invoke(main, ["sweep", str(spec), "--out", str(out)])
    assert res.exit_code == 2
    assert "parameters.stop_scale" in res.output
    assert not out.exists()
    assert list(tmp_path.iterdir()) == [spec]


def test_not_toml_is_rejected(tmp_path):
    spec = tmp_path / "bad.toml"
    spec.write_text("scenario = \n")
    with pytest.raises(sw.SweepFileError, match="not valid TOML"):
        sw.load_sweep(spec)


# ---------------------------------------------------------------------------------------------
# Cases


def test_grid_is_the_cartesian_product_last_parameter_fastest():
    s = sw.parse_sweep(doc(parameters={
        "stop_scale": {"values": [0.5, 1.0, 2.0]},
        "head_roll_rate": {"low": 10.0, "high": 30.0, "num": 5},
        "n": {"values": [2, 3]},
    }))
    rates = np.linspace(10.0, 30.0, 5)
    expect = list(itertools.product([0.5, 1.0, 2.0], rates, [2, 3]))
    assert s.size == 30
    got = [tuple(s.case(i).values()) for i in range(s.size)]
    assert got == [tuple(e) for e in expect]
    assert s.settings(7) == {"duration": 0.01, **s.case(7)}
    log = sw.parse_sweep(doc(parameters={"stop_scale": {"low": 0.1, "high": 10.0, "num": 3,
                                                        "spacing": "log"}}))
    assert [log.case(i)["stop_scale"] for i in range(3)] == pytest.approx([0.1, 1.0, 10.0])
    with pytest.raises(IndexError):
        s.case(30)


def test_random_sample_is_a_function_of_seed_and_index():
    d = doc(method="random", samples=4000, seed=11, parameters={
        "stop_scale": {"distribution": "uniform", "low": 0.5, "high": 2.0},
        "neck_k_scale": {"distribution": "loguniform", "low": 0.1, "high": 10.0},
        "head_roll_rate": {"distribution": "normal", "mean": 20.0, "std": 4.0},
        "n": {"distribution": "choice", "values": [1, 2, 3]},
    })
    a, b = sw.parse_sweep(d), sw.parse_sweep(d)
    other = sw.parse_sweep({**d, "seed": 12})
    cases = [a.case(i) for i in range(a.size)]
    assert cases == [b.case(i) for i in range(b.size)]
    assert cases[17] == a.case(17)  # no hidden state: any order, any process
    assert cases[0] != other.case(0)
    u = np.array([c["stop_scale"] for c in cases])
    lg = np.log10([c["neck_k_scale"] for c in cases])
    nrm = np.array([c["head_roll_rate"] for c in cases])
    n = np.array([c["n"] for c in cases])
    assert u.min() >= 0.5 and u.max() <= 2.0 and abs(u.mean() - 1.25) < 0.02
    assert lg.min() >= -1 and lg.max() <= 1 and abs(lg.mean()) < 0.03  # uniform in log
    assert abs(nrm.mean() - 20.0) < 0.2 and abs(nrm.std() - 4.0) < 0.15
    assert set(n) == {1, 2, 3} and all(abs(np.mean(n == k) - 1 / 3) < 0.03 for k in (1, 2, 3))


# ---------------------------------------------------------------------------------------------
# The summary against an independent computation (Simulation + results.histories)


def test_summary_matches_the_simulation_and_results_stages():
    from vom_mj.report import results
    from vom_mj.sim import simulate

    scen = sw.FreeRelease()
    settings = {"duration": 0.03, "head_roll_rate": 60.0, "muscle_level": 0.5}
    s = sw.parse_sweep(doc(set={}, parameters={k: {"values": [v]} for k, v in settings.items()}))
    row = sw.run_chunk(s, [0], path="reference")[0]
    assert row["status"] == "ok", row["reason"]

    v = scen._values(settings)
    occ = scen.occupant(v)
    sim = simulate.Simulation(occ, scen.posture(occ, v), timestep=v["timestep"])
    traj = sim.run(v["duration"])
    res = results.histories(sim, traj)
    m, d = sim.m, sim.d
    head = sim.laws.layout.head
    omega, alpha = [], []
    vel = np.zeros(6)
    with sim.installed():
        for k in range(len(traj.time)):
            sim.set_state(traj.qpos[k], traj.qvel[k], traj.act[k], traj.time[k])
            mujoco.mj_forward(m, d)
            mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, head, vel, 1)
            omega.append(vel[:3].copy())
            mujoco.mj_rnePostConstraint(m, d)
            mujoco.mj_objectAcceleration(m, d, mujoco.mjtObj.mjOBJ_BODY, head, vel, 0)
            alpha.append(vel[:3].copy())
    omega = np.array(omega) @ np.diag([1.0, -1.0, -1.0])
    wmag = np.linalg.norm(omega, axis=1)
    assert row["head_omega_peak"] == pytest.approx(wmag.max(), rel=1e-9)
    assert row["head_omega_peak_t"] == pytest.approx(traj.time[np.argmax(wmag)], abs=1e-12)
    for k, axis in enumerate(("roll", "pitch", "yaw")):
        assert row[f"head_omega_{axis}_peak"] == pytest.approx(np.abs(omega[:, k]).max(),
                                                               rel=1e-9, abs=1e-12)
    assert row["head_alpha_peak"] == pytest.approx(np.linalg.norm(alpha, axis=1).max(), rel=1e-8)
    ext = res["length.l"] - occ.neck.l_eq
    assert row["neck_extension_peak"] == pytest.approx(ext.max(), rel=1e-9, abs=1e-15)
    assert row["neck_compression_peak"] == pytest.approx((-ext).max(), rel=1e-9, abs=1e-15)
    rel = res["relative"][:, -1]
    for k, axis in enumerate(("yaw", "pitch", "roll")):
        assert row[f"head_rel_{axis}_min"] == pytest.approx(rel[:, k].min(), abs=1e-12)
        assert row[f"head_rel_{axis}_max"] == pytest.approx(rel[:, k].max(), abs=1e-12)
    moments = [key for key in res if ".M_" in key]
    assert moments and {f"{key}_peak" for key in moments} <= set(row)
    for key in moments:
        assert row[f"{key}_peak"] == pytest.approx(np.abs(res[key]).max(), rel=1e-9, abs=1e-9)
    # The run reaches the N-T and N-H stops and pulls the muscles, so these peaks are not 0.
    assert row["nt.M_stop_peak"] > 1.0 and row["nh.M_stop_peak"] > 1.0
    assert row["muscle_nt_bending_peak"] > 0.1


# ---------------------------------------------------------------------------------------------
# Running sweeps


def _write(tmp_path, name, text) -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


GRID = """scenario = "free"
method = "grid"
chunk = 3
[set]
duration = 0.01
[parameters]
muscle_level = { values = [0.0, 1.0] }
head_roll_rate = { low = 20.0, high = 40.0, num = 2 }
"""

RANDOM = """scenario = "free"
method = "random"
samples = 4
seed = 7
chunk = 3
[set]
duration = 0.01
[parameters]
head_roll_rate = { distribution = "normal", mean = 30.0, std = 5.0 }
muscle_level = { distribution = "uniform", low = 0.0, high = 1.0 }
"""


def test_grid_and_random_runs_are_deterministic(tmp_path):
    for name, text in (("grid.toml", GRID), ("random.toml", RANDOM)):
        spec = _write(tmp_path, name, text)
        s = sw.load_sweep(spec)
        a, b = tmp_path / f"{name}.a.csv", tmp_path / f"{name}.b.csv"
        sw.run_sweep(s, a, threads=2, path=PATH, progress=False)
        sw.run_sweep(s, b, threads=1, path=PATH, progress=False)
        assert a.read_bytes() == b.read_bytes()
        rows = read_table(a)
        assert [int(r["case"]) for r in rows] == list(range(4))
        assert all(r["status"] == "ok" for r in rows)
        for r, i in zip(rows, range(4)):
            for key, value in s.settings(i).items():
                assert float(r[f"in.{key}"]) == value
        # Different inputs give different outputs (the table is not a constant).
        outputs = [tuple(v for k, v in r.items() if not k.startswith("in.")) for r in rows]
        assert len({o[3:] for o in outputs}) == 4
    leftovers = [p.name for p in tmp_path.iterdir() if p.name.startswith(".")]
    assert leftovers == []  # no journal, lock or temporary file


def test_failed_cases_are_recorded_and_the_others_go_on(tmp_path):
    spec = _write(tmp_path, "fail.toml", """scenario = "free"
[set]
duration = 0.01
[parameters]
neck_k_scale = { values = [1.0, 1e6] }
n = { values = [3, 7] }
""")
    out = tmp_path / "fail.csv"
    res = CliRunner().invoke(main, ["sweep", str(spec), "--out", str(out), "--threads", "1",
                                    "--path", PATH])
    # The table is written, and the exit status says some cases failed (how many, where).
    assert res.exit_code == 1, res.output
    assert "4 cases (3 failed)" in res.output
    assert f"3 of 4 cases failed; see the status and reason columns of {out}" in res.output
    rows = read_table(out)
    assert [r["status"] for r in rows] == ["ok", "failed", "failed", "failed"]
    assert rows[1]["reason"] == "bad parameter: n = 7: allowed values are 1, 2, 3"
    assert rows[2]["reason"].startswith("simulation diverged at t = ")
    t = float(rows[2]["reason"].split("t = ")[1].split(" s")[0])
    assert 0 < t < 0.01
    assert rows[2]["in.neck_k_scale"] == "1000000.0"
    assert rows[2]["peak.head_omega (rad/s)"] == ""
    assert float(rows[0]["peak.head_omega (rad/s)"]) > 0


def test_local_and_dask_cluster_give_the_same_table(tmp_path):
    pytest.importorskip("distributed")
    spec = _write(tmp_path, "eight.toml", """scenario = "free"
method = "random"
samples = 8
seed = 3
chunk = 2
[set]
duration = 0.01
[parameters]
head_roll_rate = { distribution = "uniform", low = 20.0, high = 40.0 }
stop_scale = { distribution = "loguniform", low = 0.5, high = 2.0 }
""")
    s = sw.load_sweep(spec)
    local, dask = tmp_path / "local.csv", tmp_path / "dask.csv"
    sw.run_sweep(s, local, threads=2, path=PATH, progress=False)
    sw.run_sweep(s, dask, engine="dask", workers=2, path=PATH, progress=False)
    assert local.read_bytes() == dask.read_bytes()
    rows = read_table(dask)
    assert [int(r["case"]) for r in rows] == list(range(8))
    assert all(r["status"] == "ok" for r in rows)


def test_parquet_needs_pyarrow_or_is_written(tmp_path):
    s = sw.parse_sweep(doc())
    out = tmp_path / "t.parquet"
    try:
        import pyarrow.parquet as pq
    except ImportError:
        with pytest.raises(Exception, match="pyarrow"):
            sw.run_sweep(s, out, path=PATH, progress=False)
        return
    sw.run_sweep(s, out, path=PATH, progress=False)
    table = pq.read_table(out).to_pylist()
    assert [r["case"] for r in table] == [0, 1]
    assert all(math.isfinite(r["head_omega_peak"]) for r in table)


# ---------------------------------------------------------------------------------------------
# The native path and the scenario library


def _head_omega(sim, traj) -> np.ndarray:
    """|omega| of the head at every recorded step, by MuJoCo's own object velocity."""
    m, d = sim.m, sim.d
    head = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "head")
    out, vel = [], np.zeros(6)
    with sim.installed():
        for k in range(len(traj.time)):
            sim.set_state(traj.qpos[k], traj.qvel[k], traj.act[k], traj.time[k])
            mujoco.mj_forward(m, d)
            mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, head, vel, 1)
            out.append(np.linalg.norm(vel[:3]))
    return np.array(out)


@pytest.mark.skipif(PATH != "plugin", reason="the engine plugin is not built")
def test_plugin_and_reference_paths_give_the_same_summary():
    s = sw.parse_sweep(doc(set={"duration": 0.03}, parameters={
        "head_roll_rate": {"values": [60.0]}, "muscle_level": {"values": [0.5]}},
        moments="reference"))
    plugin = sw.run_chunk(s, [0], path="plugin")[0]
    ref = sw.run_chunk(s, [0], path="reference")[0]
    assert plugin["status"] == ref["status"] == "ok"
    assert plugin.keys() == ref.keys()
    assert ref["nt.M_stop_peak"] > 100.0  # the run is in the stops: a real check of the laws
    for key, value in ref.items():
        if isinstance(value, float):
            assert plugin[key] == pytest.approx(value, rel=1e-7, abs=1e-9), key


def test_scenario_library_case_matches_its_own_simulation():
    lib = pytest.importorskip("vom_mj.crash.scenario")
    if "side" not in lib.builtin_names():
        pytest.skip("the side scenario is not there")
    from vom_mj.report import results

    sets = {"duration": 0.01, "excitation.delta_v": "23 mph"}
    s = sw.parse_sweep({"scenario": "side", "set": {"duration": 0.01},
                        "parameters": {"excitation.delta_v": {"values": [23.0], "unit": "mph"}}})
    assert s.settings(0) == {"duration": 0.01, "excitation.delta_v": "23.0 mph"}
    row = sw.run_chunk(s, [0], path=PATH)[0]
    assert row["status"] == "ok", row["reason"]
    assert row["in.excitation.delta_v (mph)"] == 23.0

    prep = lib.prepare(lib.load("side", [f"{k}={v!r}" if isinstance(v, float) else f'{k}="{v}"'
                                         for k, v in sets.items()] + ["comparison=false"]))
    traj = prep.sim.run(0.01)
    res = results.histories(prep.sim, traj)
    ext = res["length.l"] - prep.sim.occ.neck.l_eq
    rel = res["relative"][:, -1]
    assert row["neck_extension_peak"] == pytest.approx(ext.max(), rel=1e-8, abs=1e-12)
    assert row["neck_compression_peak"] == pytest.approx((-ext).max(), rel=1e-8, abs=1e-12)
    for k, axis in enumerate(("yaw", "pitch", "roll")):
        assert row[f"head_rel_{axis}_min"] == pytest.approx(rel[:, k].min(), abs=1e-10)
        assert row[f"head_rel_{axis}_max"] == pytest.approx(rel[:, k].max(), abs=1e-10)
    assert row["head_omega_peak"] == pytest.approx(_head_omega(prep.sim, traj).max(), rel=1e-8)


@pytest.mark.skipif(PATH != "plugin" or not sw.native_forcing(),
                    reason="the engine plugin with vom.forcing is not built")
def test_vehicle_scenario_case_matches_its_own_simulation(monkeypatch):
    """A scenario driven by a vehicle pulse (sled-30mph: the seated occupant settled in seat
    and belts) runs as a sweep case: its row is its own Simulation's run (vom run's), the
    same settled start and the same peaks, on fixed steps and on error-controlled ones (the
    sweep's peaks then lie between the output rows: at least as large); a contact deeper
    than the penalty law models fails the row with the time and the depth; the reference
    path is refused."""
    from vom_mj.crash import scenario as lib
    from vom_mj.report import results
    from vom_mj.sim import vehicle

    def sweep(timestep):
        return sw.parse_sweep({"scenario": "sled-30mph",
                               "set": {"duration": 0.05, "timestep": timestep},
                               "parameters": {"excitation.pulse.duration":
                                              {"values": [80.0], "unit": "ms"}}})

    rows = {t: sw.run_chunk(sweep(t), [0], path="plugin")[0] for t in (1e-4, "auto")}
    prep = lib.prepare(lib.load("sled-30mph", ["duration=0.05", "timestep=0.0001",
                                               "comparison=false", "video=false",
                                               'excitation.pulse.duration="80.0 ms"']))
    traj = prep.sim.run(0.05)
    res = results.histories(prep.sim, traj)
    ext = res["length.l"] - prep.sim.occ.neck.l_eq
    rel = res["relative"][:, -1]
    omega = _head_omega(prep.sim, traj)
    assert omega.max() > 1.0  # the pulse moves the head: not a trivial check
    for timestep, row in rows.items():
        assert row["status"] == "ok", row["reason"]
        assert row["in.excitation.pulse.duration (ms)"] == 80.0
        close = {"rel": 1e-8, "abs": 1e-12} if timestep == 1e-4 else {"rel": 2e-3, "abs": 1e-5}
        assert row["neck_extension_peak"] == pytest.approx(ext.max(), **close)
        assert row["neck_compression_peak"] == pytest.approx((-ext).max(), **close)
        assert row["head_omega_peak"] == pytest.approx(omega.max(), **close)
        for k, axis in enumerate(("yaw", "pitch", "roll")):
            assert row[f"head_rel_{axis}_min"] == pytest.approx(rel[:, k].min(), abs=1e-10
                                                                if timestep == 1e-4 else 1e-4)
            assert row[f"head_rel_{axis}_max"] == pytest.approx(rel[:, k].max(), abs=1e-10
                                                                if timestep == 1e-4 else 1e-4)
    monkeypatch.setattr(vehicle, "MAX_DEPTH_FRACTION", 1e-9)
    deep = sw.run_chunk(sweep(1e-4), [0], path="plugin")[0]
    assert deep["status"] == "failed"
    assert re.search(r"diverged at t = [\d.e-]+ s: contact .* mm deep", deep["reason"])
    refused = sw.run_chunk(sweep(1e-4), [0], path="reference")[0]
    assert refused["status"] == "failed" and "plugin path only" in refused["reason"]


def test_vehicle_cases_share_their_start_and_model(monkeypatch):
    """A sweep over a vehicle scenario's pulse builds and settles its start once and compiles
    its model once per thread (sweep.vehicle: SIMULATIONS, compiled templates); a case set up on
    the kept start and model has the row of the same case set up cold, bit for bit."""
    from vom_mj.crash.sweep import compiled
    from vom_mj.crash.sweep import vehicle as sweep_vehicle
    from vom_mj.occupant.kept import Kept

    monkeypatch.setattr(sweep_vehicle, "SIMULATIONS", Kept(4))
    s = sw.parse_sweep({"scenario": "sled-30mph", "set": {"duration": 0.04, "timestep": 1e-4},
                        "parameters": {"excitation.pulse.duration":
                                       {"values": [70.0, 90.0, 110.0], "unit": "ms"}}})
    warm = sw.run_chunk(s, [0, 1, 2], path="plugin")
    assert len(sweep_vehicle.SIMULATIONS) == 1
    assert [row["status"] for row in warm] == ["ok"] * 3
    assert warm[0]["head_omega_peak"] != warm[2]["head_omega_peak"]   # the pulses differ
    for index in (2, 1):
        sweep_vehicle.SIMULATIONS.clear()
        compiled._local.templates.clear()
        assert sw.run_chunk(s, [index], path="plugin")[0] == warm[index]
    # a start that cannot be keyed (its vehicle file unreadable again) is built for its case
    monkeypatch.setattr(sweep_vehicle, "start_key", lambda prep: None)
    sweep_vehicle.SIMULATIONS.clear()
    assert sw.run_chunk(s, [0], path="plugin")[0] == warm[0]
    assert len(sweep_vehicle.SIMULATIONS) == 0


def test_warp_engine_refuses_vehicle_scenarios():
    """The Warp path has no kernels for a vehicle's seat, belts and contacts: it refuses the
    sweep by name before any case (the local engines run it)."""
    import click

    from vom_mj.crash.sweep import warp_engine

    s = sw.parse_sweep({"scenario": "sled-30mph", "set": {"timestep": 1e-4},
                        "parameters": {"excitation.pulse.duration":
                                       {"values": [80.0], "unit": "ms"}}})
    with pytest.raises(click.UsageError, match="driven by a vehicle.*--engine local"):
        warp_engine._check_model(s)


def test_vehicle_sweep_on_the_reference_path_is_refused_before_any_case(tmp_path):
    spec = tmp_path / "v.toml"
    spec.write_text('scenario = "sled-30mph"\n[set]\ntimestep = 1e-4\n[parameters]\n'
                    '"excitation.pulse.duration" = { values = [80.0], unit = "ms" }\n')
    out = tmp_path / "v.csv"
    result = CliRunner().invoke(main, ["sweep", str(spec), "--out", str(out),
                                       "--path", "reference"])
    assert result.exit_code == 2
    assert "driven by a vehicle" in result.output and "plugin path only" in result.output
    assert not out.exists()


def test_scenario_library_keys_are_checked_before_any_case():
    lib = pytest.importorskip("vom_mj.crash.scenario")
    if "side" not in lib.builtin_names():
        pytest.skip("the side scenario is not there")
    for key, words in (("excitation.delta_vv", "unknown key(s) delta_vv"),
                       ("neck.nt.muscle_bendin.level", "unknown key 'muscle_bendin'")):
        with pytest.raises(sw.SweepFileError) as info:
            sw.parse_sweep({"scenario": "side",
                            "parameters": {key: {"values": [1.0, 2.0], "unit": "mph"}}})
        assert info.value.key == f"parameters.{key}"
        assert words in str(info.value)


def test_native_forcing_matches_the_python_forcing_hook(monkeypatch):
    lib = pytest.importorskip("vom_mj.crash.scenario")
    if not (PATH == "plugin" and sw.native_forcing()) or "side" not in lib.builtin_names():
        pytest.skip("no native forcing (vom.forcing) or no side scenario")
    s = sw.parse_sweep({"scenario": "side", "set": {"duration": 0.02},
                        "parameters": {"excitation.delta_v": {"values": [23.0], "unit": "mph"}}})
    assert not sw.scenario_object("side").hooked("plugin")
    native = sw.run_chunk(s, [0], path="plugin")[0]
    monkeypatch.setattr(sw_scenarios, "native_forcing", lambda: False)
    assert sw.scenario_object("side").hooked("plugin")
    hook = sw.run_chunk(s, [0], path="plugin")[0]
    assert native["status"] == hook["status"] == "ok"
    assert native.keys() == hook.keys()
    assert hook["head_alpha_peak"] > 1.0  # the forcing moves the head: not a trivial check
    for key, value in hook.items():
        if isinstance(value, float):
            assert native[key] == pytest.approx(value, rel=1e-10, abs=1e-12), key


_MUSCLE = {"neck.nt.muscle_bending.level": {"values": [8.0], "unit": "ft*lbf"}}


@pytest.mark.parametrize("name, parameters, coordinate, moved", [
    ("side", {"excitation.delta_v": {"values": [17.0], "unit": "mph"}, **_MUSCLE}, 1, 0.05),
    # a start at rest under gravity ([initial] rest = true): the rest solve's references
    ("nbdl-12g", _MUSCLE, 0, 1e-4),
])
def test_library_case_setup_is_the_simulations(name, parameters, coordinate, moved):
    """A library scenario's case is built without the scenario's Simulation (its checks and
    posture from prepare(simulation=False), its elastic references and state on a shared
    kinematic model, one compile with the sensors and the forcing tables), and is the case
    setup_from_simulation makes from the Simulation: the same state and the same rollout.
    A scenario that starts at rest takes the elastic references of its rest solve, as its
    Simulation does (with the posture's own, the head would start to fall)."""
    lib = pytest.importorskip("vom_mj.crash.scenario")
    if name not in lib.builtin_names():
        pytest.skip(f"the {name} scenario is not there")
    s = sw.parse_sweep({"scenario": name, "set": {"duration": 0.01}, "parameters": parameters})
    adapter = sw.scenario_object(name)
    prep = lib.prepare(adapter.load(s.settings(0)))
    steps = round(prep.scenario.duration / prep.scenario.timestep)
    for path in ("plugin", "reference") if PATH == "plugin" else ("reference",):
        light = adapter.setup(s.settings(0), path=path)
        full = sw.setup_from_simulation(prep.sim, prep.forcing, steps, path)
        np.testing.assert_array_equal(light.state, full.state)
        assert light.muscles == full.muscles and light.nstep == full.nstep == 100
        if path == "reference":
            continue  # its rollout is the hooks' (test_native_forcing_matches_...)
        runs = []
        for setup in (light, full):
            m = setup.model
            d = setup.data if setup.data is not None else mujoco.MjData(m)
            runs.append(thread_rollout().rollout(m, d, setup.state[None], nstep=steps + 1))
        np.testing.assert_array_equal(runs[0][0], runs[1][0])
        np.testing.assert_array_equal(runs[0][1], runs[1][1])
        # the driven root coordinate moves (side: root_y, sideways; nbdl: root_x, forward)
        assert np.ptp(runs[0][0][0, :, 1 + coordinate]) > moved


def test_cases_stream_across_chunks_in_order(tmp_path):
    """run_local queues a chunk ahead on its threads: rows still come in case order, chunk by
    chunk, and are those of one thread."""
    lib = pytest.importorskip("vom_mj.crash.scenario")
    if "side" not in lib.builtin_names():
        pytest.skip("the side scenario is not there")
    s = sw.parse_sweep({"scenario": "side", "method": "random", "samples": 7, "seed": 2,
                        "chunk": 2, "set": {"duration": 0.005}, "moments": "none",
                        "parameters": {"excitation.delta_v": {"distribution": "uniform",
                                                              "low": 15.0, "high": 23.0,
                                                              "unit": "mph"}}})
    chunks = list(sw.run_local(s, threads=2, path=PATH))
    assert [[r["case"] for r in c] for c in chunks] == [[0, 1], [2, 3], [4, 5], [6]]
    one = [r for c in sw.run_local(s, threads=1, path=PATH) for r in c]
    assert [r for c in chunks for r in c] == one
    assert all(r["status"] == "ok" for r in one) and len({r["head_alpha_peak"] for r in one}) == 7


def test_engine_timers_off_changes_no_number_and_is_undone():
    """Sweeps run with MuJoCo's diagnostic timers off (the bindings' clock as mjcb_time costs
    ~12% of a crash): inside the block the engine has no timer callback, nested blocks keep it
    off, the clock comes back after, and a rollout gives the same states and sensors."""
    ptr = timers._callback_slot()
    if ptr is None or ptr.value is None:
        pytest.skip("mjcb_time not found in libmujoco")
    before = ptr.value
    s = sw.parse_sweep(doc(set={"duration": 0.01}, parameters={"head_roll_rate":
                                                               {"values": [60.0]}}))
    setup = sw.scenario_object("free").setup(s.settings(0), path=PATH)
    m = setup.model
    m.opt.disableflags |= _RUN_FLAGS
    runs = [thread_rollout().rollout(m, mujoco.MjData(m), setup.state[None], nstep=50)]
    with timers.paused():
        assert not ptr.value
        with timers.paused():
            assert not ptr.value
        assert not ptr.value
        d = mujoco.MjData(m)
        runs.append(thread_rollout().rollout(m, d, setup.state[None], nstep=50))
        assert d.timer[mujoco.mjtTimer.mjTIMER_STEP].duration == 0.0
    assert ptr.value == before
    np.testing.assert_array_equal(runs[0][0], runs[1][0])
    np.testing.assert_array_equal(runs[0][1], runs[1][1])


def test_progress_off_a_terminal_is_plain_lines(capsys):
    """Where stderr is not a terminal (a log, CI) progress is a plain line every tenth of the
    cases or every PROGRESS_SECONDS, with no carriage returns; the bar only on a terminal."""
    import io

    from vom_mj.crash.sweep.progress import PROGRESS_SECONDS, ProgressLines, progress

    with progress(40, 0, True) as bar:   # pytest's captured stderr is not a terminal
        for _ in range(40):
            bar.update(1)
    err = capsys.readouterr().err
    assert "\r" not in err
    lines = err.splitlines()
    assert len(lines) == 10, lines
    assert lines[3].startswith("sweep: 16/40 cases (40%), ") and "s left" in lines[3]
    assert lines[-1].startswith("sweep: 40/40 cases (100%), ") and "left" not in lines[-1]
    with progress(40, 0, False) as bar:
        bar.update(40)
    assert capsys.readouterr().err == ""

    now = [0.0]
    buf = io.StringIO()
    slow = ProgressLines(10_000, initial=5_000, file=buf, clock=lambda: now[0])
    slow.update(1)
    assert buf.getvalue() == ""                # neither a tenth nor PROGRESS_SECONDS yet
    now[0] = PROGRESS_SECONDS
    slow.update(1)                             # a long sweep still says it is alive
    assert buf.getvalue().startswith("sweep: 5002/10000 cases (50%), 10.0 s, 0.2 cases/s")
    slow.update(998)                           # 6000: the next tenth
    assert buf.getvalue().count("\n") == 2
