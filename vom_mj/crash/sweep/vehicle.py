"""Sweep cases of a scenario whose excitation builds its own model: the `vehicle` kind (the
occupant in a seat and belts, driven by the vehicle's pulse: frontal-pulse, sled-30mph, ...).

A case is the scenario's own VehicleSimulation (vom_mj.crash.scenario.prepare: the seated
posture, the belts' free lengths, the settling, which vom_mj.sim.vehicle.settle keeps per
model and start, so a sweep over the pulse settles once), its plugin-path model compiled
again with the summary sensors and the case's forcing tables, and the settled state. The
vehicle's surfaces, belts and contact plugin are not in sweep.compiled's templates, so these
cases compile per case (tens of ms beside a crash of hundreds). After the run, a contact
deeper than the penalty law models fails the case (vom_mj.sim.vehicle.check_depths), as it
stops `vom run`. The plugin path only: the reference path's contact laws are Python hooks.
"""

from __future__ import annotations

import dataclasses
from types import SimpleNamespace

import mujoco
import numpy as np

from .scenarios import FULL, CaseSetup, _add_moment_sensors, _LazyLaws, add_summary_sensors


def setup_case(adapter, scn, path: str = "plugin") -> CaseSetup:
    """The case of a loaded vehicle scenario `scn` (scenarios.LibraryScenario.setup's
    own_model): prepared with its Simulation by the adapter's scenario library, on fixed
    steps or error-controlled ones (the scenario's tolerance)."""
    from ...sim import adaptive

    if path != "plugin":
        raise ValueError(f"path = {path!r}: a vehicle scenario's cases run on the plugin path "
                         "only (its contact laws run in C there; on the reference path they "
                         "are Python hooks)")
    setup = setup_vehicle(adapter.lib.prepare(scn),
                          spacing=None if scn.tolerance is None else adaptive.knot_spacing)
    if scn.tolerance is None:
        return setup
    return dataclasses.replace(setup, tolerance=float(scn.tolerance),
                               duration=float(scn.duration))


def setup_vehicle(prep, spacing=None) -> CaseSetup:
    """The case of a prepared vehicle scenario (running.prepare with its Simulation: a
    vom_mj.sim.vehicle.VehicleSimulation, settled): its model with the summary sensors and
    native forcing tabulated for the steps rollout takes, at the simulation's start state
    (the full physics state: qpos, qvel, act and the contact plugin's state). spacing: the
    tables' knot spacing for error-controlled steps (sim.adaptive.knot_spacing)."""
    from ...model.plugin import add_forcing
    from ...occupant.geometry import muscle_elements
    from ...sim.vehicle import check_depths

    sim, scn = prep.sim, prep.scenario
    steps = round(scn.duration / scn.timestep)
    spec = sim._spec("plugin", sim.laws.refs)
    add_summary_sensors(spec)
    _add_moment_sensors(spec, sim.occ)
    add_forcing(spec, prep.forcing, horizon=(steps + 1) * scn.timestep, timestep=scn.timestep,
                model=sim.m, spacing=spacing)
    m = spec.compile()
    d = mujoco.MjData(m)
    size = mujoco.mj_stateSize(m, FULL)
    if (m.nq, m.nv, m.na) != (sim.m.nq, sim.m.nv, sim.m.na) \
            or size != mujoco.mj_stateSize(sim.m, FULL):
        raise RuntimeError("the vehicle case's model does not match its simulation's")
    start = np.empty(size)
    mujoco.mj_getState(sim.m, sim.d, start, FULL)
    mujoco.mj_setState(m, d, start, FULL)
    mujoco.mj_kinematics(m, d)
    pairs = sim.pairs

    def check(rows: np.ndarray) -> None:
        """SimulationDiverged at the first row (full physics states) where a contact is deeper
        than the penalty law models."""
        if pairs:
            check_depths(m, pairs, SimpleNamespace(time=rows[:, 0],
                                                   qpos=rows[:, 1:1 + m.nq]))

    return CaseSetup(model=m, state=start, nstep=steps, l_eq=sim.occ.neck.l_eq,
                     muscles=[name for name, _ in muscle_elements(sim.occ)], callbacks=None,
                     laws=_LazyLaws(m, sim.occ, sim.laws.refs), path="plugin", data=d,
                     forcing=prep.forcing, check=check)
