"""Initial conditions in Bowman's terms, turned into a MuJoCo state (and back).

A Posture gives inertial yaw, pitch, roll (rad) of every element and of the head, element 1's
mass-centre position (m, Bowman axes: x forward, y right, z down), the neck's l, R, Theta and
all their rates. `apply` writes the matching qpos/qvel for any root choice; the velocities
come from one linear solve with the body Jacobians, so they hold whatever the tree.
"""

from __future__ import annotations

import dataclasses
import warnings
from dataclasses import dataclass, field

import mujoco
import numpy as np

from ..laws import kinematics as kin
from ..laws.reference import Layout
from ..occupant.geometry import geometry
from ..occupant.parameters import Occupant


@dataclass
class Posture:
    """Bowman initial conditions. Arrays of Euler angles have one row per element, then the head."""

    euler: np.ndarray                 # (n+1, 3) psi, theta, phi (rad)
    euler_rates: np.ndarray           # (n+1, 3) rad/s
    position: np.ndarray = field(default_factory=lambda: np.zeros(3))  # x1, y1, z1 (m)
    velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))  # m/s
    neck: np.ndarray = field(default_factory=lambda: np.array([0.1016, 0.0, 0.0]))  # l, R, Theta
    neck_rates: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def copy(self) -> Posture:
        """A copy with arrays of its own (a deep copy in a tenth of copy.deepcopy's time: the
        memos of set-up hand every caller its own posture)."""
        return Posture(*(np.array(getattr(self, f.name), dtype=float)
                         for f in dataclasses.fields(self)))

    @classmethod
    def upright(cls, occ: Occupant) -> Posture:
        """All elements and the head upright, neck straight at l_eq; with legs, the thigh
        pitched 60 deg forward and the lower leg vertical.

        Not 90 deg: Bowman's twist (a relative yaw, 4.6.45) is undefined at 90 deg of relative
        pitch, so a thigh exactly horizontal would put hip and knee on that singularity of
        straight joints. An occupant with neutral frames (Joint.neutral; e.g. the seated one,
        thigh horizontal) instead starts in its reference posture, every joint neutral
        (geometry.rotation: element 1 upright, A_(i+1) = N_i A_i), where every joint quantity
        is 0 and the twist is far from its singularity.
        """
        euler = np.zeros((occ.n + 1, 3))
        if any(not j.straight for j in occ.joints):
            with warnings.catch_warnings():  # a pitch of exactly 90 deg: gimbal lock, any split
                warnings.simplefilter("ignore", UserWarning)
                euler[:occ.n] = [kin.euler_from_matrix(a) for a in geometry(occ).rotation]
        elif occ.n >= 4:
            euler[3, 1] = np.radians(60.0)
        return cls(euler=euler, euler_rates=np.zeros((occ.n + 1, 3)),
                   neck=np.array([occ.neck.l_eq, 0.0, 0.0]))


_IDENTITY_QUAT = np.array([1.0, 0.0, 0.0, 0.0])


def _mj_rotation(a: np.ndarray) -> np.ndarray:
    """MuJoCo body rotation (xmat) of the body whose Bowman matrix A_b is `a`."""
    return kin.C @ a.T @ kin.C


def _quat(r: np.ndarray) -> np.ndarray:
    """MuJoCo quaternion (w, x, y, z) of a rotation matrix (MuJoCo's own conversion: it runs
    for every posture a sweep sets, and scipy's costs ~0.15 ms a call there)."""
    q = np.empty(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(r).reshape(9))
    return q


def _neck_jacobian(l, r, th) -> np.ndarray:
    """d(x, y, z)/d(l, R, Theta) of kinematics.neck_vector."""
    sr, cr, st, ct = np.sin(r), np.cos(r), np.sin(th), np.cos(th)
    return np.column_stack([
        [sr * ct, sr * st, -cr],
        [l * cr * ct, l * cr * st, l * sr],
        [-l * sr * st, l * sr * ct, 0.0],
    ])


def apply(m: mujoco.MjModel, d: mujoco.MjData, occ: Occupant, posture: Posture) -> None:
    """Write the posture into d.qpos, d.qvel (act is zeroed: Maxwell forces start at 0)."""
    lay = Layout.of(m, occ)
    n = occ.n
    euler = np.asarray(posture.euler, dtype=float)
    if euler.shape != (n + 1, 3):
        raise ValueError(f"posture.euler: shape {euler.shape}, expected ({n + 1}, 3)")
    mats = [kin.matrix_from_euler(*e) for e in euler]
    rot = [_mj_rotation(a) for a in mats]
    bodies = lay.elements + [lay.head]
    body_index = {b: k for k, b in enumerate(bodies)}
    mujoco.mj_resetData(m, d)
    root_body = None
    # the model's arrays read once (each attribute access makes a new view: a sweep sets a
    # posture for every case)
    parents = m.body_parentid.tolist()
    for jid, (body, adr, jtype) in enumerate(zip(m.jnt_bodyid.tolist(), m.jnt_qposadr.tolist(),
                                                 m.jnt_type.tolist())):
        name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, jid)
        if jtype == mujoco.mjtJoint.mjJNT_FREE:
            root_body = body
            d.qpos[adr + 3:adr + 7] = _quat(rot[body_index[body]])
        elif jtype == mujoco.mjtJoint.mjJNT_BALL:
            # child = parent * body quat (its reference orientation: a neutral frame, else
            # identity) * ball, so ball = body_quat^T parent^T child
            parent = parents[body]
            rel = rot[body_index[parent]].T @ rot[body_index[body]]
            if not np.array_equal(m.body_quat[body], _IDENTITY_QUAT):
                ref = np.empty(9)
                mujoco.mju_quat2Mat(ref, m.body_quat[body])
                rel = ref.reshape(3, 3).T @ rel
            d.qpos[adr:adr + 4] = _quat(rel)
        elif name in ("root_yaw", "root_pitch", "root_roll"):
            root_body = body
            d.qpos[adr] = euler[body_index[body], ("root_yaw", "root_pitch", "root_roll").index(name)]
    s = kin.neck_vector(*posture.neck)
    d.qpos[lay.slide_qpos:lay.slide_qpos + 3] = s - lay.s0
    # Place the tree so element 1's mass centre is where the posture says.
    mujoco.mj_kinematics(m, d)
    shift = kin.C @ np.asarray(posture.position, dtype=float) - d.xpos[lay.elements[0]]
    root_jnt = int(m.body_jntadr[root_body])
    radr = int(m.jnt_qposadr[root_jnt])
    if m.jnt_type[root_jnt] == mujoco.mjtJoint.mjJNT_FREE:
        d.qpos[radr:radr + 3] += shift
    else:
        d.qpos[radr:radr + 3] += kin.C @ shift
    mujoco.mj_kinematics(m, d)
    mujoco.mj_comPos(m, d)

    # Velocities: body angular velocities, element 1's velocity and the slide rates.
    rows, rhs = [], []
    jp = np.zeros((3, m.nv))
    jr = np.zeros((3, m.nv))
    for k, b in enumerate(bodies):
        mujoco.mj_jacBody(m, d, jp, jr, b)
        a = mats[k]
        w_body = kin.euler_rates_to_omega(euler[k], posture.euler_rates[k])
        rows.append(jr.copy())
        rhs.append(kin.C @ (a.T @ w_body))
        if k == 0:
            rows.append(jp.copy())
            rhs.append(kin.C @ np.asarray(posture.velocity, dtype=float))
    sel = np.zeros((3, m.nv))
    sel[:, lay.slide_dof:lay.slide_dof + 3] = np.eye(3)
    rows.append(sel)
    rhs.append(_neck_jacobian(*posture.neck) @ np.asarray(posture.neck_rates, dtype=float))
    d.qvel[:] = np.linalg.solve(np.vstack(rows), np.concatenate(rhs))
    d.act[:] = 0.0
    d.time = 0.0
    mujoco.mj_kinematics(m, d)


def read(m: mujoco.MjModel, d: mujoco.MjData, occ: Occupant) -> dict[str, np.ndarray]:
    """Bowman-convention state: inertial Euler angles of elements and head (rad), body-frame
    angular velocities (rad/s), positions of mass centres (m), neck vector s (m)."""
    lay = Layout.of(m, occ)
    bodies = lay.elements + [lay.head]
    mats = [kin.bowman_matrix(d.xmat[b]) for b in bodies]
    s, sdot = lay.neck(d)
    return {
        "euler": np.array([kin.euler_from_matrix(a) for a in mats]),
        "position": np.array([kin.C @ d.xpos[b] for b in bodies]),
        "neck": s,
        "neck_rate": sdot,
    }
