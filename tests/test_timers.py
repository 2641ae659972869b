"""MuJoCo's timer callback paused while vom-mj integrates (vom_mj.sim.timers): cleared inside
the block and put back after it, shared by nested and concurrent blocks, and without effect on
the physics (the same trajectory to the bit with and without)."""

from __future__ import annotations

import contextlib
import threading

import mujoco
import numpy as np
import pytest

from vom_mj.sim import adaptive, timers

PENDULUM = """
<mujoco>
  <option timestep="1e-3" integrator="RK4"/>
  <worldbody>
    <body pos="0 0 1">
      <joint type="ball"/>
      <geom type="capsule" fromto="0 0 0 0.3 0 -0.4" size="0.05"/>
    </body>
  </worldbody>
</mujoco>
"""

needs_slot = pytest.mark.skipif(timers.timer_callback() is None,
                                reason="this mujoco installs no timer callback")


def pendulum():
    m = mujoco.MjModel.from_xml_string(PENDULUM)
    d = mujoco.MjData(m)
    d.qvel[:] = (0.4, -1.0, 2.0)
    return m, d


@needs_slot
def test_paused_clears_the_callback_and_puts_it_back():
    before = timers.timer_callback()
    m, d = pendulum()
    mujoco.mj_forward(m, d)
    fwd = d.timer[mujoco.mjtTimer.mjTIMER_FORWARD]
    spent = fwd.duration
    assert fwd.number == 1 and spent > 0.0  # the callback is live
    with timers.paused():
        assert timers.timer_callback() is None
        with timers.paused():  # nested: still cleared, and the inner exit keeps it cleared
            assert timers.timer_callback() is None
        assert timers.timer_callback() is None
        mujoco.mj_forward(m, d)
        assert fwd.number == 2 and fwd.duration == spent  # counted, but no clock read
    assert timers.timer_callback() == before


@needs_slot
def test_concurrent_blocks_restore_the_callback_once_all_have_left():
    before = timers.timer_callback()
    inside, leave = threading.Barrier(3), threading.Event()
    seen = []

    def worker():
        with timers.paused():
            inside.wait()
            leave.wait()
            seen.append(timers.timer_callback())

    threads = [threading.Thread(target=worker) for _ in range(2)]
    for t in threads:
        t.start()
    inside.wait()  # both workers inside their blocks
    with timers.paused():
        pass  # a third block entering and leaving while they are inside
    assert timers.timer_callback() is None
    leave.set()
    for t in threads:
        t.join()
    assert seen == [None, None]
    assert timers.timer_callback() == before


@needs_slot
def test_a_callback_set_inside_the_block_is_left_alone():
    slot = timers._callback_slot()
    before = slot.value
    other = 0x1234  # never called: put back before any MuJoCo function runs
    try:
        with timers.paused():
            slot.value = other  # someone installs a timer while paused
        assert slot.value == other
    finally:
        slot.value = before


def test_the_trajectory_does_not_depend_on_the_timers():
    runs = []
    for pause in (False, True):
        m, d = pendulum()
        with timers.paused() if pause else contextlib.nullcontext():
            for _ in range(200):
                mujoco.mj_step(m, d)
        runs.append(np.concatenate([d.qpos, d.qvel]))
    np.testing.assert_array_equal(runs[0], runs[1])


@needs_slot
def test_the_stepper_runs_with_the_callback_paused_and_leaves_it_as_it_was(monkeypatch):
    before = timers.timer_callback()
    seen = []
    fn = adaptive._library()

    def spy(*args):
        seen.append(timers.timer_callback())
        return fn(*args)

    monkeypatch.setattr(adaptive, "_library", lambda: spy)
    m, d = pendulum()
    adaptive.run_adaptive(m, d, 0.05, 1e-8)
    assert seen and all(v is None for v in seen)
    assert timers.timer_callback() == before
