"""Sweep cases of a scenario whose excitation builds its own model: the `vehicle` kind (the
occupant in a seat and belts, driven by the vehicle's pulse: frontal-pulse, sled-30mph, ...).

A case's start is the scenario's own VehicleSimulation (Drive.build, as `vom run` builds it:
the seated posture, the belts' free lengths, the start checks, the settling), kept in
SIMULATIONS by what it depends on (`start_key`: the occupant, the excitation table without
its pulse, the vehicle file's bytes, the step), so a sweep over the pulse builds and settles
it once. Its plugin-path model with the summary sensors and vom.forcing is compiled once per
start and thread (sweep.compiled.template): each case writes its pulse's forcing tables into
the model's numeric elements and starts from the settled state. After the run, a contact deeper
than the penalty law models fails the case (vom_mj.sim.vehicle.check_depths), as it stops
`vom run`. The plugin path only: the reference path's contact laws are Python hooks.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from types import SimpleNamespace

import mujoco
import numpy as np

from ...occupant.kept import Kept, inputs_key
from . import compiled
from .scenarios import FULL, CaseSetup, _add_moment_sensors, _LazyLaws, add_summary_sensors

# Settled vehicle simulations by start_key (each holds a few compiled models: a handful).
SIMULATIONS = Kept(4)


def setup_case(adapter, scn, path: str = "plugin") -> CaseSetup:
    """The case of a loaded vehicle scenario `scn` (scenarios.LibraryScenario.setup's
    own_model), on fixed steps or error-controlled ones (the scenario's tolerance)."""
    from ...sim import adaptive

    if path != "plugin":
        raise ValueError(f"path = {path!r}: a vehicle scenario's cases run on the plugin path "
                         "only (its contact laws run in C there; on the reference path they "
                         "are Python hooks)")
    prep = adapter.lib.prepare(scn, simulation=False)   # the drive and forcing, no Simulation

    def build():
        return prep.drive.build(prep.forcing, scn.timestep, scn.duration,
                                tolerance=scn.tolerance)

    key = start_key(prep)
    sim = SIMULATIONS.get(key, build) if key is not None else build()
    setup = setup_vehicle(prep, sim, key,
                          spacing=None if scn.tolerance is None else adaptive.knot_spacing)
    if scn.tolerance is None:
        return setup
    return dataclasses.replace(setup, tolerance=float(scn.tolerance),
                               duration=float(scn.duration))


def start_key(prep) -> bytes | None:
    """What a vehicle case's start (its VehicleSimulation, settled) depends on: the occupant,
    the excitation table but its pulse and yaw (which only the forcing reads), the vehicle
    file's bytes, the scenario's place (its relative files, its messages), the step and
    tolerance, and the forcing's coordinates with their q and qdot at t = 0 (the start holds
    the vehicle there: at rest); None (not kept) where the vehicle file cannot be read
    again."""
    scn = prep.scenario
    table = {k: v for k, v in scn.doc["excitation"].items() if k not in ("pulse", "yaw")}
    q0, qd0, _ = prep.forcing.targets(0.0)
    try:
        vehicle = Path(prep.drive.notes["vehicle"]).read_bytes()
    except OSError:
        return None
    return inputs_key(scn.occupant, table, vehicle, scn.where, str(scn.path),
                      float(scn.timestep), scn.tolerance, tuple(prep.forcing.names), q0, qd0)


def setup_vehicle(prep, sim, key: bytes | None, spacing=None) -> CaseSetup:
    """The case of a prepared vehicle scenario (`prep`: running.prepare's drive and forcing)
    from its settled simulation `sim` (a vom_mj.sim.vehicle.VehicleSimulation): this thread's
    model of the simulation's plugin-path spec with the summary sensors and vom.forcing
    (compiled once per start: the case's forcing tables written into it), at the
    simulation's start state (the full physics state: qpos, qvel, act and the contact
    plugin's state). key: the start's start_key (None: a model of this case's own). spacing:
    the tables' knot spacing for error-controlled steps (sim.adaptive.knot_spacing)."""
    from ...model.plugin import add_forcing, config
    from ...occupant.geometry import muscle_elements
    from ...sim.vehicle import check_depths

    scn, forcing = prep.scenario, prep.forcing
    steps = round(scn.duration / scn.timestep)
    configs = {"occupant": config(sim.occ, sim.laws.refs)}
    configs["forcing"], tables = compiled.forcing_tables(forcing, sim.m, steps, scn.timestep,
                                                         spacing)
    template_key = None if key is None else inputs_key(
        b"vehicle", key, compiled.config_shapes(configs, tables), steps)

    def build():
        spec = sim._spec("plugin", sim.laws.refs)
        add_summary_sensors(spec)
        _add_moment_sensors(spec, sim.occ)
        add_forcing(spec, forcing, horizon=(steps + 1) * scn.timestep, timestep=scn.timestep,
                    model=sim.m, spacing=spacing)
        return compiled.Template(spec, configs, tables)

    if compiled.enabled("plugin") and template_key is not None:
        tpl = compiled.template(template_key, build, configs, tables)
    else:  # compile_per_case() (the independent answer the tests compare with), or no key
        tpl = build()
    m, d = tpl.m, tpl.d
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
                     forcing=forcing, check=check)
