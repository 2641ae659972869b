"""Instantaneous impact: post-impact velocities when a body point is stopped at once.

An impulsive constraint force acts at the point for an instant; positions do not change and
every smooth force (springs, dampers, gravity, muscles) is finite, so it contributes nothing to
the impulse. With M the model's own mass matrix and J the rows of the point's translational
Jacobian that are stopped (Bowman inertial components), impulse-momentum gives

    qvel+ = qvel- + M^-1 J^T lambda,   lambda = (J M^-1 J^T)^-1 (v_target - J qvel-)

(v_target = 0: a perfectly plastic stop), lambda being the impulse on the point (N s). Joints
named in `lock` are held rigid for the instant (their relative velocity rows join J), e.g. a
rigid-torso impact as the thesis's comparison model has. The impulse passes through the point,
so angular momentum about it is conserved; kinetic energy can only drop (by
lambda^T (J M^-1 J^T) lambda / 2). The massless neck with free slides transmits no impulse: the
head keeps its pre-impact velocity, as §10.1 assumes for the VOM.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from ..laws import kinematics as kin
from ..model.mjcf import kinematic_model
from . import state as state_stage
from .initial import InitialConditionError, point_jacobian, posture_from_state

_AXES = ("x", "y", "z")


@dataclass
class Impact:
    """Result of one impact (SI, Bowman inertial axes)."""

    qvel_before: np.ndarray
    qvel_after: np.ndarray
    impulse: np.ndarray          # on the point, one value per stopped component (N s)
    components: tuple[str, ...]
    kinetic_before: float        # J
    kinetic_after: float         # J

    @property
    def energy_lost(self) -> float:
        return self.kinetic_before - self.kinetic_after


def _kinetic(m, d, qvel) -> float:
    mv = np.zeros(m.nv)
    mujoco.mj_mulM(m, d, mv, qvel)
    return 0.5 * float(qvel @ mv)


def _lock_rows(m: mujoco.MjModel, joints) -> np.ndarray:
    rows = []
    for name in joints:
        jid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)
        if jid < 0:
            raise InitialConditionError(f"impact.lock: no joint {name!r} in the model")
        ndof = {int(mujoco.mjtJoint.mjJNT_FREE): 6, int(mujoco.mjtJoint.mjJNT_BALL): 3}.get(
            int(m.jnt_type[jid]), 1)
        adr = int(m.jnt_dofadr[jid])
        for k in range(ndof):
            row = np.zeros(m.nv)
            row[adr + k] = 1.0
            rows.append(row)
    return np.array(rows).reshape(-1, m.nv)


def stop_point(m: mujoco.MjModel, d: mujoco.MjData, point, components: str = "xyz",
               velocity=None, lock=()) -> Impact:
    """Stop `point` (a body name = its mass centre, a site, or (body, Bowman offset)) at once;
    writes the post-impact d.qvel and returns the Impact.

    components: which Bowman inertial components of the point's velocity are stopped
    ("xyz", "x", "xz", ...). velocity: their values after the impact (default 0; m/s).
    lock: joints held rigid during the impact."""
    comps = tuple(components)
    if not comps or any(c not in _AXES for c in comps) or len(set(comps)) != len(comps):
        raise InitialConditionError(f"impact.components = {components!r}: allowed: a selection "
                                    "of x, y, z, each once")
    target = np.zeros(len(comps)) if velocity is None else np.asarray(velocity, dtype=float)
    if target.shape != (len(comps),):
        raise InitialConditionError(f"impact.velocity: {len(comps)} values required (one per "
                                    f"component {''.join(comps)}), got {velocity!r}")
    mujoco.mj_kinematics(m, d)
    mujoco.mj_comPos(m, d)
    mujoco.mj_makeM(m, d)
    mujoco.mj_factorM(m, d)
    jac = point_jacobian(m, d, point)[[_AXES.index(c) for c in comps]]
    locks = _lock_rows(m, lock)
    rows = np.vstack([jac, locks])
    goal = np.concatenate([target, np.zeros(len(locks))])
    minv_jt = np.zeros_like(rows)
    mujoco.mj_solveM(m, d, minv_jt, np.ascontiguousarray(rows))   # rows of (M^-1 J^T)^T
    gram = rows @ minv_jt.T
    if np.linalg.matrix_rank(gram) < len(rows):
        raise InitialConditionError("impact: the stopped components and locked joints are not "
                                    "independent (singular J M^-1 J^T)")
    before = d.qvel.copy()
    lam = np.linalg.solve(gram, goal - rows @ before)
    d.qvel[:] = before + minv_jt.T @ lam
    return Impact(before, d.qvel.copy(), lam[:len(comps)], comps, _kinetic(m, d, before),
                  _kinetic(m, d, d.qvel))


def impact_posture(occ, posture: state_stage.Posture, point, components: str = "xyz",
                   velocity=None, lock=()) -> tuple[state_stage.Posture, Impact]:
    """The post-impact Posture (same angles and positions, new rates) of `posture`, for
    starting a Simulation just after the impact; and the Impact."""
    m = kinematic_model(occ)
    d = mujoco.MjData(m)
    state_stage.apply(m, d, occ, posture)
    result = stop_point(m, d, point, components, velocity, lock)
    after = posture_from_state(m, d, occ, like=posture)
    return after, result


def point_velocity(m: mujoco.MjModel, d: mujoco.MjData, point) -> np.ndarray:
    """Bowman inertial velocity of a point (m/s) at the state in d."""
    mujoco.mj_kinematics(m, d)
    mujoco.mj_comPos(m, d)
    return point_jacobian(m, d, point) @ d.qvel


def angular_momentum_about(m: mujoco.MjModel, d: mujoco.MjData, about) -> np.ndarray:
    """Angular momentum of all bodies about a point (Bowman inertial position `about`, m;
    components in Bowman inertial axes, N m s), from each body's mass, inertia and velocity
    (independent of the mass matrix)."""
    mujoco.mj_kinematics(m, d)
    mujoco.mj_comPos(m, d)
    origin = kin.C @ np.asarray(about, dtype=float)
    jp = np.zeros((3, m.nv))
    jr = np.zeros((3, m.nv))
    h = np.zeros(3)
    for b in range(1, m.nbody):
        if m.body_mass[b] == 0:
            continue
        mujoco.mj_jacBody(m, d, jp, jr, b)
        rot = d.xmat[b].reshape(3, 3)
        inertia = rot @ np.diag(m.body_inertia[b]) @ rot.T
        h += np.cross(d.xipos[b] - origin, m.body_mass[b] * (jp @ d.qvel)) + inertia @ (jr @ d.qvel)
    return kin.C @ h
