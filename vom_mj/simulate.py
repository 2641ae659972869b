"""Simulation stage: build, set the initial state, integrate, record every step.

`Simulation` holds a compiled model, its laws and its data; `run` integrates with MuJoCo's RK4
and records the full state (qpos, qvel, act) at every step so no peak between output samples is
lost. A run that diverges stops with SimulationDiverged naming the time and the cause.
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass

import mujoco
import numpy as np

from . import model as model_stage
from . import state as state_stage
from .params import Occupant
from .physics import Laws, References


class SimulationDiverged(RuntimeError):
    """Integration produced a non-finite or runaway state."""

    def __init__(self, time: float, cause: str):
        super().__init__(f"simulation diverged at t = {time:.6g} s: {cause}")
        self.time = time
        self.cause = cause


@dataclass
class Trajectory:
    """Recorded states: time (s), qpos, qvel, act, one row per step (t = 0 first)."""

    time: np.ndarray
    qpos: np.ndarray
    qvel: np.ndarray
    act: np.ndarray


PATHS = ("plugin", "reference")


class _PluginLaws(Laws):
    """The reference laws of a plugin-path simulation, kept for reporting (results evaluate
    per-law outputs with them). The engine plugin applies the forces, so `install` hooks
    nothing; the elastic references are plugin config, so new references rebuild the model."""

    def __init__(self, sim: Simulation, m: mujoco.MjModel, occ: Occupant, refs: References):
        super().__init__(m, occ, refs)
        self._sim = sim

    def set_references(self, d: mujoco.MjData) -> References:
        refs = References.of(self.m, d, self.layout)
        self._sim._use_plugin(refs, d)
        return refs

    @contextlib.contextmanager
    def install(self):
        yield self


class Simulation:
    """One occupant on one compiled model, its laws and its data.

    path: "plugin" (default) applies the laws in the C engine plugin (vom_mj.plugin; the model
    is self-contained MJCF), "reference" with the Python reference (vom_mj.physics callbacks).
    Both give the same motion; `laws` is a physics.Laws on either path for per-law reporting.
    On the plugin path the elastic references are part of the model: `laws.set_references(d)`
    rebuilds `m` and `d` (the state is kept).
    forcing: optional object with `install(sim)` returning a context manager (vom_mj.forcing).
    """

    def __init__(self, occ: Occupant, posture: state_stage.Posture | None = None,
                 root: int = 1, root_joint: str = "free", timestep: float = 1e-4,
                 equilibrium: state_stage.Posture | None = None, forcing=None,
                 path: str = "plugin"):
        if path not in PATHS:
            raise ValueError(f"path = {path!r}: allowed values are {', '.join(PATHS)}")
        self.occ = occ
        self.path = path
        self._options = {"root": root, "root_joint": root_joint, "timestep": timestep}
        # The reference-path model; on the plugin path only to take the elastic references.
        self.m = model_stage.build_model(occ, **self._options)
        self.d = mujoco.MjData(self.m)
        self.laws = Laws(self.m, occ)
        self.forcing = forcing
        self.posture = posture or state_stage.Posture.upright(occ)
        if equilibrium is not None:
            state_stage.apply(self.m, self.d, occ, equilibrium)
            self.laws.refs = References.of(self.m, self.d, self.laws.layout)
        state_stage.apply(self.m, self.d, occ, self.posture)
        if equilibrium is None:
            self.laws.set_references(self.d)
        if path == "plugin":
            self._use_plugin(self.laws.refs, self.d)

    def _use_plugin(self, refs: References, src: mujoco.MjData) -> None:
        """Compile the plugin-path model for these references; carry the state of `src` over."""
        m = model_stage.build_model(self.occ, forces="plugin", refs=refs, **self._options)
        d = mujoco.MjData(m)
        d.qpos[:], d.qvel[:], d.act[:], d.time = src.qpos, src.qvel, src.act, src.time
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        self.m, self.d = m, d
        self.laws = _PluginLaws(self, m, self.occ, refs)

    @contextlib.contextmanager
    def installed(self):
        with contextlib.ExitStack() as stack:
            stack.enter_context(self.laws.install())
            if self.forcing is not None:
                stack.enter_context(self.forcing.install(self))
            yield

    def forward(self) -> None:
        with self.installed():
            mujoco.mj_forward(self.m, self.d)

    def run(self, duration: float, progress=None) -> Trajectory:
        """Integrate for `duration` seconds from the current state; record every step."""
        if not duration > 0:
            raise ValueError(f"duration = {duration!r}: allowed range is > 0 s")
        m, d = self.m, self.d
        steps = round(duration / m.opt.timestep)
        t = np.empty(steps + 1)
        qpos = np.empty((steps + 1, m.nq))
        qvel = np.empty((steps + 1, m.nv))
        act = np.empty((steps + 1, m.na))
        with self.installed():
            mujoco.mj_forward(m, d)
            t[0], qpos[0], qvel[0], act[0] = d.time, d.qpos, d.qvel, d.act
            for k in range(1, steps + 1):
                mujoco.mj_step(m, d)
                if d.warning[mujoco.mjtWarning.mjWARN_BADQACC].number or not (
                        np.all(np.isfinite(d.qvel)) and np.all(np.isfinite(d.act))):
                    raise SimulationDiverged(float(t[k - 1]), "non-finite acceleration or state")
                if np.max(np.abs(d.qvel)) > 1e5:
                    raise SimulationDiverged(float(d.time), "a velocity exceeded 1e5")
                t[k], qpos[k], qvel[k], act[k] = d.time, d.qpos, d.qvel, d.act
                if progress is not None:
                    progress(1)
        return Trajectory(t, qpos, qvel, act)

    def set_state(self, qpos, qvel, act, time=0.0) -> None:
        self.d.qpos[:], self.d.qvel[:], self.d.act[:] = qpos, qvel, act
        self.d.time = time
