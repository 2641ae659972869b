"""Fixed steps through mujoco.rollout (vom_mj.sim.simulate.integrate without Python callbacks)
against the mj_step loop it replaced: the same numbers to the bit, the state left in mjData,
the runs in parts, the progress counts, and the divergence stops with their times."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from vom_mj.crash import scenario as S
from vom_mj.sim import simulate
from vom_mj.sim.simulate import SimulationDiverged

BASE = ["comparison=false", "video=false"]
HOOKS = simulate.python_hooks  # the real check; _runs puts it back or fakes a Python callback


def _side(duration: float = 0.03):
    return S.prepare(S.load("side", BASE + [f"duration={duration}"])).sim


def _runs(monkeypatch, loop: bool, make=_side, parts=(0.03, 0.0105)):
    monkeypatch.setattr(simulate, "python_hooks", (lambda: True) if loop else HOOKS)
    sim = make()
    seen = []
    trajs = [sim.run(p, progress=seen.append) for p in parts]
    return sim, trajs, seen


def test_rollout_steps_are_the_step_loops_to_the_bit(monkeypatch):
    assert not HOOKS()                          # the plugin path installs no Python callback
    sim_r, rolled, seen_r = _runs(monkeypatch, loop=False)
    sim_l, looped, seen_l = _runs(monkeypatch, loop=True)
    assert sim_r.forcing_native and sim_r.path == "plugin"
    for a, b in zip(rolled, looped):
        assert a.time.size == b.time.size and np.ptp(a.qpos, axis=0).max() > 1e-3  # motion
        for key in ("time", "qpos", "qvel", "act"):
            np.testing.assert_array_equal(getattr(a, key), getattr(b, key))
    # the end state, its derived quantities and the clock are left in mjData as mj_step does
    for key in ("qpos", "qvel", "act", "qacc", "plugin_state", "time"):
        np.testing.assert_array_equal(getattr(sim_r.d, key), getattr(sim_l.d, key))
    # progress counts the steps taken (in chunks); the disable flags are put back
    assert sum(seen_r) == sum(seen_l) == 300 + 105
    assert len(seen_r) < len(seen_l)
    assert not sim_r.m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_AUTORESET


def test_chunks_join_without_a_seam(monkeypatch):
    # a run over several chunks equals one with chunks longer than the run
    monkeypatch.setattr(simulate, "ROLLOUT_CHUNK", 7)
    small = _side().run(0.01)
    monkeypatch.setattr(simulate, "ROLLOUT_CHUNK", 10_000)
    whole = _side().run(0.01)
    np.testing.assert_array_equal(small.qpos, whole.qpos)
    np.testing.assert_array_equal(small.act, whole.act)


@pytest.mark.parametrize("loop", [False, True])
def test_a_runaway_stops_at_the_same_time_both_ways(monkeypatch, loop):
    def fast():
        sim = _side()
        sim.d.qvel[-1] = 2e5                     # the head's roll rate: a runaway at once
        return sim

    with pytest.raises(SimulationDiverged) as err:
        _runs(monkeypatch, loop, make=fast, parts=(0.01,))
    assert "velocity exceeded 1e5" in str(err.value)
    assert err.value.time == pytest.approx(1e-4, abs=1e-12)   # after the first step


def test_a_non_finite_state_stops_with_the_step_it_started(monkeypatch):
    monkeypatch.setattr(simulate, "ROLLOUT_CHUNK", 50)
    sim = _side()
    sim.run(0.0123)
    sim.d.act[:] = np.nan                       # the Maxwell and dissipation states
    t0 = sim.d.time
    with pytest.raises(SimulationDiverged) as err:
        sim.run(0.01)
    assert "non-finite" in str(err.value) and err.value.time == pytest.approx(t0, abs=1e-12)


def test_applied_forces_are_held_through_the_chunks(monkeypatch):
    # qfrc_applied and xfrc_applied are inputs, not state: rollout takes them as its controls
    def loaded():
        sim = _side()
        body = mujoco.mj_name2id(sim.m, mujoco.mjtObj.mjOBJ_BODY, "head")
        sim.d.xfrc_applied[body] = [0.0, 40.0, 0.0, 0.5, 0.0, 0.0]
        sim.d.qfrc_applied[-1] = 0.3
        return sim

    monkeypatch.setattr(simulate, "ROLLOUT_CHUNK", 40)
    _, (rolled,), _ = _runs(monkeypatch, loop=False, make=loaded, parts=(0.02,))
    _, (looped,), _ = _runs(monkeypatch, loop=True, make=loaded, parts=(0.02,))
    _, (free,), _ = _runs(monkeypatch, loop=False, parts=(0.02,))
    np.testing.assert_array_equal(rolled.qpos, looped.qpos)
    assert np.abs(rolled.qpos - free.qpos).max() > 1e-4
