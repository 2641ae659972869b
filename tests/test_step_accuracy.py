"""Each library scenario's own tolerance for error-controlled steps (its `auto_tolerance`, else
the 5e-8 default) keeps its head angles within the 0.01 deg standard of a fixed h = 25 us run
over the whole crash (issue 9's rule for the default; scripts/step_accuracy.py prints the same
comparison with the steps and times). The vehicle-driven kinds are not held to it here:
several are not converged even at h = 25 us (tests/test_vehicle.py, README "Known limits")."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from vom_mj.crash import scenario as scenario_lib
from vom_mj.report.record import body_euler

REFERENCE_STEP = 2.5e-5
STANDARD_DEG = 0.01
# every built-in scenario whose excitation is not a vehicle (those build their own model)
AUTO_SCENARIOS = ["frontal", "nbdl-12g", "nbdl-8g", "oblique-chest", "oblique-pelvis", "side",
                  "side-muscle", "side-no-elastic"]


def head_angles(m: mujoco.MjModel, qpos: np.ndarray) -> np.ndarray:
    """Head yaw, pitch, roll (deg, Bowman, made continuous) for each row of qpos."""
    return np.degrees(body_euler(m, qpos, "head"))


def test_the_list_is_every_library_scenario_not_driven_by_a_vehicle():
    vehicle = {name for name in scenario_lib.builtin_names()
               if scenario_lib.load(name).doc["excitation"].get("kind") == "vehicle"}
    assert sorted(set(scenario_lib.builtin_names()) - vehicle) == AUTO_SCENARIOS


@pytest.mark.parametrize("name", AUTO_SCENARIOS)
def test_own_tolerance_meets_the_standard_over_the_whole_crash(name):
    base = ["comparison=false", "video=false"]
    ref = scenario_lib.prepare(scenario_lib.load(name, base + [f"timestep={REFERENCE_STEP!r}"]))
    scn = scenario_lib.load(name, base + ['timestep="auto"'])
    auto = scenario_lib.prepare(scn)
    rtraj = ref.sim.run(scn.duration)
    atraj = auto.sim.run(scn.duration)
    want = head_angles(ref.sim.m, rtraj.qpos)          # at every 25 us step
    got = head_angles(auto.sim.m, atraj.resampled(auto.sim.m, rtraj.time).qpos)
    worst = float(np.abs(got - want).max())
    print(f"{name}: tolerance {scn.tolerance:g}, {atraj.history.accepted} + "
          f"{atraj.history.rejections} steps, largest head-angle difference {worst:.4f} deg")
    assert worst <= STANDARD_DEG
