"""Exact forced motion on the Warp path (vom_mj.sim.warp_forcing) against the CPU engine.

On Warp's CPU device, the `side` exercise (the chest forced in all six coordinates, each world
its own crash pulse) for 10 ms:
- WarpBatch worlds follow the CPU plugin path's trajectories (C laws, C forcing) to float32
  accuracy (qpos within 5e-7 (1 + max |qpos|); measured 1.3e-7 m), their forced coordinates
  follow the prescription to 1e-6, and a world given another world's pulse would fail (the
  pulses' motions differ by far more);
- `vom sweep --engine warp` gives the local engine's table: the same columns and cases, the head
  angles within 1e-3 deg (the issue's standard is 0.01 deg), every column within 1e-3 of its
  scale (measured: 4.3e-4, on columns of 0.02) or 1e-4 in its unit; `--precision float64`
  (CPU MuJoCo float64, the Warp laws, the CPU engines' forcing) gives it to 1e-8.
"""

from __future__ import annotations

import csv
from pathlib import Path

import mujoco
import numpy as np
import pytest
from click.testing import CliRunner
from mujoco import rollout

from vom_mj.cli import main
from vom_mj.crash.sweep.scenarios import LibraryScenario
from vom_mj.model import registration
from vom_mj.sim.simulate import check_prescription

wp = pytest.importorskip("warp", reason="warp-lang is not installed (the test extra has it)")
pytest.importorskip("mujoco_warp", reason="mujoco-warp is not installed (the test extra has it)")
wp.config.quiet = True
wp.config.log_level = wp.LOG_WARNING

pytestmark = pytest.mark.skipif(not registration.library_path().exists(),
                                reason="the engine plugin library is not built (make plugins)")

PULSES = ("15 mph", "19 mph")   # excitation.delta_v of the two worlds
GRID = """scenario = "side"
method = "grid"
[set]
duration = 0.01
[parameters]
"neck.nt.muscle_bending.level" = { values = ["0 ft*lbf", "16 ft*lbf"] }
"excitation.delta_v" = { values = ["15 mph", "19 mph"] }
"""


@pytest.fixture(scope="module")
def worlds():
    """Two side crashes as two forced worlds of one WarpBatch, and their CPU trajectories."""
    from vom_mj.sim.warp_path import WarpBatch

    scn = LibraryScenario("side")
    sets = [{"duration": 0.01, "excitation.delta_v": v} for v in PULSES]
    ref = [scn.setup(s, path="reference") for s in sets]
    batch = WarpBatch(ref[0].model, [r.laws.occ for r in ref], [r.laws.refs for r in ref],
                      [r.data for r in ref], device="cpu", forcings=[r.forcing for r in ref],
                      nstep=ref[0].nstep)
    traj = batch.run(ref[0].nstep)
    cpu = []
    for s in sets:
        p = scn.setup(s, path="plugin")
        states, _ = rollout.rollout(p.model, mujoco.MjData(p.model), p.state[None],
                                    nstep=p.nstep)
        cpu.append(np.vstack([p.state[None, 1:1 + p.model.nq],
                              states[0, :, 1:1 + p.model.nq]]))
    return ref, traj, cpu


def test_forced_worlds_follow_the_cpu_engine(worlds):
    _, traj, cpu = worlds
    for w, want in enumerate(cpu):
        tol = 5e-7 * (1.0 + np.max(np.abs(want)))   # float32 (qpos of ~1 m and 1 rad)
        err = np.max(np.abs(traj["qpos"][w] - want))
        assert err <= tol, (w, err, tol)
        other = cpu[1 - w]
        assert np.max(np.abs(other - want)) > 1e3 * tol   # the pulses are told apart


def test_forced_coordinates_follow_their_prescription(worlds):
    ref, traj, _ = worlds
    for w, r in enumerate(ref):
        dev = check_prescription(r.forcing, r.model, traj["time"], traj["qpos"][w].astype(float),
                                 tol=1e-6)
        assert set(dev) == {"x", "y", "z", "yaw", "pitch", "roll"}
        assert max(dev.values()) < 1e-6


def read_table(path: Path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def numbers(rows: list[dict], key: str) -> np.ndarray:
    return np.array([float(r[key]) if r[key] else np.nan for r in rows])


@pytest.fixture(scope="module")
def tables(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("warp_forcing")
    spec = tmp / "side.toml"
    spec.write_text(GRID)
    out = {}
    for name, extra in (("local", []), ("warp", ["--engine", "warp"]),
                        ("float64", ["--engine", "warp", "--precision", "float64"])):
        res = CliRunner().invoke(main, ["sweep", str(spec), *extra, "--out",
                                        str(tmp / f"{name}.csv")])
        assert res.exit_code == 0, res.output
        out[name] = read_table(tmp / f"{name}.csv")
    return out


@pytest.mark.parametrize(("engine", "rtol", "atol", "deg"),
                         [("warp", 1e-3, 1e-4, 1e-3), ("float64", 1e-8, 1e-12, 1e-8)])
def test_warp_tables_of_a_forced_sweep_equal_the_local_engine(tables, engine, rtol, atol, deg):
    local, got = tables["local"], tables[engine]
    assert list(got[0]) == list(local[0]) and len(got) == len(local) == 4
    assert [r["status"] for r in got] == ["ok"] * 4
    heads = 0
    for key in local[0]:
        if key in ("case", "status", "reason") or key.startswith("in."):
            assert [r[key] for r in got] == [r[key] for r in local], key
            continue
        a, b = numbers(local, key), numbers(got, key)
        assert np.array_equal(np.isnan(a), np.isnan(b)), key
        have = ~np.isnan(a)
        if not have.any():
            continue
        diff = np.abs(a[have] - b[have])
        if key.startswith("t_peak."):
            assert diff.max() <= 1.001e-4, key   # a flat peak may move by a step
        elif key.startswith(("min.head_rel", "max.head_rel")):
            heads += 1
            assert diff.max() <= deg, (key, a, b)
        else:
            assert diff.max() <= rtol * np.max(np.abs(a[have])) + atol, (key, a, b)
    assert heads == 6
    # the cases differ by far more than the tolerance (a world run with another's pulse fails)
    omega, mine = numbers(local, "peak.head_omega (rad/s)"), numbers(got, "peak.head_omega (rad/s)")
    assert np.ptp(omega) > 10 * rtol * omega.max()
    assert np.ptp(omega) > 100 * np.max(np.abs(omega - mine))
