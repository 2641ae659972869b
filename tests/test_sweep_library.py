"""Sweep cases of the scenario library against the scenarios' own Simulations (`vom run`'s):
the forced scenarios (side, frontal, oblique, NBDL, at rest under gravity or not), their
native forcing against the Python hook, their keys checked before any case, and the
vehicle-driven ones (a kept start and model, the contact depth check, the refusals)."""

from __future__ import annotations

import re

import mujoco
import numpy as np
import pytest
from click.testing import CliRunner

from vom_mj.cli import main
from vom_mj.crash import sweep as sw
from vom_mj.crash.sweep import scenarios as sw_scenarios
from vom_mj.model import registration
from vom_mj.sim.simulate import thread_rollout

# The plugin path where its library is built, else the Python reference.
PATH = "plugin" if registration.library_path().exists() else "reference"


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
