"""Fixed-step RK4 on the whole occupant converges at order four, Maxwell act states included
(SPEC §4.5: "the F states must be integrated with the same order of accuracy as the rest of
the state"), from a start where that is hardest: the free release, whose upright neck starts
at the apex of its bending angles (R = R' = 0, and S = S' = 0 against references taken at the
start) while the head turns at 20-40 rad/s. There the angles' rates just after t = 0 are not
0; a law that took the bare gradient's 0 at the apex (as this code did) made the first RK4
stage wrong and the whole run first order: halving h halved the error (measured ratios 2.1,
2.3) instead of dividing it by 16. On every path of the laws: the C plugin, the Python
reference, and (float64, where Warp is installed) the Warp kernels on CPU MuJoCo."""

from __future__ import annotations

import contextlib

import mujoco
import numpy as np
import pytest

from vom_mj.crash.sweep.free import FreeRelease
from vom_mj.crash.sweep.scenarios import FULL
from vom_mj.model import registration

STEPS = (4e-4, 2e-4, 1e-4)   # s
FINE = 2.5e-5                # s, the reference run (its own error is ~256x below the last)
DURATION = 4e-3              # s: the neck is far from its stops, so the laws stay smooth
CASE = {"muscle_level": 1.0, "head_roll_rate": 30.0, "n": 2}


def final_state(h: float, path: str, warp: bool = False) -> np.ndarray:
    """qpos, qvel and act (the Maxwell forces) at DURATION from steps of h."""
    case = FreeRelease().setup({**CASE, "duration": DURATION, "timestep": h}, path=path)
    m, d = case.model, mujoco.MjData(case.model)
    mujoco.mj_setState(m, d, case.state, FULL)
    if warp:  # the reference path's model and references, the Warp kernel as its callbacks
        from vom_mj.sim.warp_path import install_cpu

        ctx = install_cpu(m, case.laws.occ, case.laws.refs, "cpu")
    else:
        ctx = case.callbacks() if case.callbacks else contextlib.nullcontext()
    with ctx:
        for _ in range(case.nstep):
            mujoco.mj_step(m, d)
    assert m.na > 0
    return np.concatenate([d.qpos, d.qvel, d.act])


def errors(path: str, warp: bool = False) -> list[float]:
    ref = final_state(FINE, path, warp)
    return [float(np.abs(final_state(h, path, warp) - ref).max()) for h in STEPS]


def assert_fourth_order(err: list[float]) -> None:
    ratios = [err[0] / err[1], err[1] / err[2]]
    assert all(12.0 < r < 20.0 for r in ratios), (err, ratios)


@pytest.mark.skipif(not registration.library_path().exists(),
                    reason="the engine plugin library is not built (make plugins)")
def test_plugin_path_converges_at_order_four_from_a_release_in_motion():
    assert_fourth_order(errors("plugin"))


def test_reference_path_converges_at_order_four_from_a_release_in_motion():
    assert_fourth_order(errors("reference"))


def test_warp_laws_converge_at_order_four_from_a_release_in_motion():
    pytest.importorskip("warp", reason="warp-lang is not installed (the test extra has it)")
    import warp as wp

    wp.config.quiet = True
    assert_fourth_order(errors("reference", warp=True))
