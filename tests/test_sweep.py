"""Sweeps: sweep-file validation, case generation, the summary against an independent
computation, failure recording, determinism, and local vs Dask engines giving one table."""

from __future__ import annotations

import csv
import itertools
import math
from pathlib import Path

import mujoco
import numpy as np
import pytest
from click.testing import CliRunner

from vom_mj.cli import main
from vom_mj.crash import sweep as sw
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
