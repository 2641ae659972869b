"""A start at rest under gravity: the occupant's free parts held still by their own elastic
laws while the root element is held by its forcing.

`rest(occ, posture, root)` keeps the given posture (every angle as stated, all rates zero)
and solves what makes it static with gravity on:
- the neck length l: the neck's Kelvin spring compressed under the head (l < l_eq);
- the elastic references (SPEC §4.3, normally the posture at t = 0): the reference posture
  whose elastic moments at the stated posture balance gravity. The references are those of
  a posture in which every non-root body is turned by a small rotation (3 unknowns each) and
  the neck vector by a rotation normal to it (2 unknowns), so the N-T and N-H elastic
  bending and the head-torso twist carry the head's weight moment as a constant preload (a
  stand-in for the volunteer's muscle tone; Bowman's Maxwell muscles start at zero force and
  cannot hold a static load).
Unknowns and equations: the generalized forces of every dof but the root's six (laws from the
Python reference `Laws`, gravity from MuJoCo at zero velocity) are zero, solved by
scipy.optimize.least_squares to round-off. A free joint without elastic stiffness (the torso
joints of the §8.1 occupant have none) cannot be held: RestError names it.

The result is what vom_mj.sim.simulate.Simulation takes: posture= the start state and
equilibrium= the reference posture.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field

import mujoco
import numpy as np

from ..laws import kinematics as kin
from ..laws.reference import Laws, References
from ..model import mjcf as model_stage
from ..occupant.geometry import without_muscles
from ..occupant.kept import Kept, inputs_key
from . import state as state_stage


class RestError(ValueError):
    """A posture that cannot be held at rest under gravity."""


@dataclass
class Rest:
    """posture: the start state (the stated posture, neck length solved, rates zero);
    references: the posture whose elastic references hold it; notes: the solved values."""

    posture: state_stage.Posture
    references: state_stage.Posture
    notes: dict = field(default_factory=dict)


def _rotvec(v: np.ndarray) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    return Rotation.from_rotvec(v).as_matrix()


def _normal_basis(u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    u = u / np.linalg.norm(u)
    e = np.eye(3)[int(np.argmin(np.abs(u)))]
    a = np.cross(u, e)
    a /= np.linalg.norm(a)
    return a, np.cross(u, a)


SOLVED = Kept(16, copy=copy.deepcopy)    # rest's solutions by their inputs (_rest_key)


def _rest_key(occ, posture, root: int, where: str, tol: float) -> bytes:
    """What rest's solution depends on: the occupant without its Maxwell muscles (they start
    at zero force, so at rest they load nothing: tests/test_measured.py holds solutions with
    other muscles equal bit for bit), the posture, root, where and tol."""
    return inputs_key(without_muscles(occ), posture, int(root), str(where), float(tol))


def rest(occ, posture: state_stage.Posture, root: int = 1, where: str = "initial.rest",
         tol: float = 1e-9) -> Rest:
    """Solve the neck length and elastic references that hold `posture` still under gravity
    with element `root` held (see the module docstring). RestError when they cannot.

    The last 16 solutions are kept (SOLVED, by _rest_key) and a repeated call gets a copy:
    a sweep or a calibration that varies the muscles solves the same rest for every case
    (~0.1 s each, a large part of an NBDL case)."""
    return SOLVED.get(_rest_key(occ, posture, root, where, tol),
                      lambda: _solve(occ, posture, root, where, tol))


def _solve(occ, posture: state_stage.Posture, root: int, where: str, tol: float) -> Rest:
    """rest's solution, computed."""
    from scipy.optimize import least_squares

    from .initial import neck_coordinates

    m = model_stage.kinematic_model(occ, root=root, root_joint="bowman")
    d = mujoco.MjData(m)
    dref = mujoco.MjData(m)
    laws = Laws(m, occ)
    lay = laws.layout
    start = copy.deepcopy(posture)
    start.euler = np.array(start.euler, dtype=float)
    start.euler_rates = np.zeros_like(start.euler)
    start.velocity = np.zeros(3)
    start.neck = np.array(start.neck, dtype=float)
    start.neck_rates = np.zeros(3)
    bodies = [k for k in range(occ.n + 1) if k != root - 1]        # posture rows turned
    s_start = kin.neck_vector(*start.neck)
    na, nb = _normal_basis(s_start)
    root_dofs = set(range(int(m.jnt_dofadr[m.body_jntadr[lay.elements[root - 1]]]),
                          int(m.jnt_dofadr[m.body_jntadr[lay.elements[root - 1]]]) + 6))
    free = np.array([k for k in range(m.nv) if k not in root_dofs], dtype=int)
    weight = occ.gravity * (sum(e.mass for e in occ.elements) + occ.head.mass)
    if not occ.gravity_on or weight == 0:
        weight = 1.0

    def postures(x):
        p = copy.deepcopy(start)
        p.neck = np.array([start.neck[0] * (1.0 + x[0]), start.neck[1], start.neck[2]])
        ref = copy.deepcopy(start)
        for j, k in enumerate(bodies):
            a = kin.matrix_from_euler(*start.euler[k])
            ref.euler[k] = kin.euler_from_matrix((_rotvec(x[3 + 3 * j:6 + 3 * j]) @ a.T).T)
        s_ref = _rotvec(x[1] * na + x[2] * nb) @ s_start
        ref.neck, _ = neck_coordinates(s_ref, None, theta_hint=float(start.neck[2]))
        return p, ref

    def forces(x):
        p, ref = postures(x)
        state_stage.apply(m, dref, occ, ref)
        laws.refs = References.of(m, dref, lay)
        state_stage.apply(m, d, occ, p)
        mujoco.mj_forward(m, d)  # qfrc_bias at zero velocity: gravity
        ev = laws.evaluate(d)
        return ev, ev.qfrc + d.qfrc_passive - d.qfrc_bias

    def residual(x):
        return forces(x)[1][free] / weight

    x0 = np.zeros(3 + 3 * len(bodies))
    k_len = float(occ.neck.k[0]) if len(occ.neck.k) else 0.0
    if k_len > 0:  # first guess: the head's weight along the neck
        x0[0] = -occ.head.mass * occ.gravity * (1.0 if occ.gravity_on else 0.0) / (
            k_len * start.neck[0])
    sol = least_squares(residual, x0, method="lm", xtol=1e-15, ftol=1e-15, gtol=1e-15,
                        max_nfev=2000)
    ev, f = forces(sol.x)
    left = np.abs(f[free])
    if not np.max(left, initial=0.0) <= tol * weight:
        worst = free[int(np.argmax(left))]
        jnt = int(m.dof_jntid[worst])
        name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, jnt) or f"joint {jnt}"
        raise RestError(f"{where}: the posture cannot be held at rest under gravity: "
                        f"{float(np.max(left)):.3g} N (or N m) left unbalanced on joint {name} "
                        "(a free joint needs elastic stiffness to hold its load; the §8.1 "
                        "torso joints have none: force the element below it too, or use one "
                        "torso element)")
    p, ref = postures(sol.x)
    notes = {"neck_length_m": float(p.neck[0]),
             "neck_compression_mm": float((occ.neck.l_eq - p.neck[0]) * 1e3),
             "residual_N": float(np.max(left, initial=0.0))}
    twist0 = dict(zip([f"joint{i + 1}" for i in range(occ.n - 1)], laws.refs.psi0))
    twist0["ht"] = laws.refs.psih0
    for js in ev.joints:  # the reference offsets (deg) and the preloads they give (N m, N)
        if "S" in js.values:
            notes[f"{js.name}_elastic_offset_deg"] = math.degrees(js.values["S"])
        if js.name in twist0:
            notes[f"{js.name}_twist_offset_deg"] = math.degrees(js.values["psi"]
                                                                - twist0[js.name])
        for key in ("elastic", "elastic_twist", "kelvin"):
            if key in js.moments:
                unit = "N" if key == "kelvin" else "N_m"
                notes[f"{js.name}_{key}_preload_{unit}"] = float(js.moments[key])
    return Rest(p, ref, notes)
