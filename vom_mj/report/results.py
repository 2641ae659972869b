"""Time histories in Bowman's conventions from a recorded trajectory.

Angles are reported in Bowman's frames and signs (SPEC §2) and kept in SI here (rad, m, N m,
J); reports convert units for display. Energy is split by law; momentum is about Bowman's
inertial origin; eps figures follow SPEC §7.
"""

from __future__ import annotations

import mujoco
import numpy as np

from ..laws import kinematics as kin
from ..sim.simulate import Simulation, Trajectory


def energy_and_momentum(sim: Simulation) -> dict[str, object]:
    """Kinetic and gravity energy (J), linear and angular momentum (Bowman axes, about the
    origin) of the state in sim.d, with per-body magnitudes for the eps denominators. Needs the
    state's positions and velocities computed (mj_forward: xpos, xmat, cvel, subtree_com)."""
    m, d = sim.m, sim.d
    lay = sim.laws.layout
    mv = np.zeros(m.nv)
    mujoco.mj_mulM(m, d, mv, d.qvel)
    kinetic = 0.5 * float(d.qvel @ mv)
    bodies = np.array(lay.elements + [lay.head])
    mass = m.body_mass[bodies]
    r = d.xpos[bodies]
    # cvel is each body's (angular, linear) velocity at its tree's centre of mass (mj_comVel);
    # the body origin's velocity is v_c + w x (r - c), as mj_objectVelocity moves it
    w = d.cvel[bodies, :3]
    v = d.cvel[bodies, 3:] + np.cross(w, r - d.subtree_com[m.body_rootid[bodies]])
    rot = d.xmat[bodies].reshape(-1, 3, 3)
    spin = np.einsum("bij,bj->bi", rot, m.body_inertia[bodies]
                     * np.einsum("bji,bj->bi", rot, w))   # R diag(I) R^T w
    p = mass[:, None] * v
    h = np.cross(r, p) + spin
    return {
        "kinetic": kinetic,
        "gravity": -float(mass @ (r @ np.asarray(m.opt.gravity))),  # V = -m g.r, any direction
        "P": kin.C @ p.sum(axis=0),
        "H": kin.C @ h.sum(axis=0),
        "P_abs": float(np.linalg.norm(p, axis=1).sum()),
        "H_abs": float(np.linalg.norm(h, axis=1).sum()),
    }


def histories(sim: Simulation, traj: Trajectory, every: int = 1) -> dict[str, np.ndarray]:
    """Per-sample outputs (SI, Bowman conventions) at every `every`-th recorded step.

    Keys: time; euler (k, n+1, 3) inertial yaw, pitch, roll of elements then head; relative
    (k, n+1, 3) w.r.t. element 1 (head last); position (k, n+1, 3); neck (k, 3) s in e_1;
    joint quantities '<joint>.<name>' and their rates '<joint>.<name>_dot'; moments
    '<joint>.M_<law>'; energy per law 'E_<law>'; E_kinetic, E_gravity, E_dissipated, E_total;
    P, H (k, 3); eps_E, eps_P (k, 3), eps_H (k, 3); neck.F (N, positive pushes the head
    away) and neck.F_e1 (its components in e_1).
    """
    m, d = sim.m, sim.d
    lay = sim.laws.layout
    bodies = lay.elements + [lay.head]
    rows = range(0, len(traj.time), every)
    out: dict[str, list] = {}

    def put(key, value):
        out.setdefault(key, []).append(value)

    saved = (d.qpos.copy(), d.qvel.copy(), d.act.copy(), d.time)
    try:
        with sim.installed():
            for k in rows:
                sim.set_state(traj.qpos[k], traj.qvel[k], traj.act[k], traj.time[k])
                mujoco.mj_forward(m, d)
                ev = sim.laws.evaluate(d)
                put("time", traj.time[k])
                put("mats", [kin.bowman_matrix(d.xmat[b]) for b in bodies])
                put("position", [kin.C @ d.xpos[b] for b in bodies])
                s, _ = lay.neck(d)
                put("neck", s)
                for js in ev.joints:
                    for name, value in js.values.items():
                        put(f"{js.name}.{name}", value)
                    for name, value in js.rates.items():
                        put(f"{js.name}.{name}_dot", value)
                    for law, value in js.moments.items():
                        put(f"{js.name}.M_{law}", value)
                for law, value in ev.potential().items():
                    put(f"E_{law}", value)
                em = energy_and_momentum(sim)
                for key in ("kinetic", "gravity", "P", "H", "P_abs", "H_abs"):
                    put(key if key in ("P", "H", "P_abs", "H_abs") else f"E_{key}", em[key])
                diss = float(d.act[lay.act_dissipation]) if lay.act_dissipation >= 0 else 0.0
                put("E_dissipated", diss)
    finally:
        sim.set_state(*saved)
    res = {key: np.asarray(value) for key, value in out.items()}
    # Euler angles of every row at once (kinematics.euler_from_matrices): inertial, and w.r.t.
    # element 1 (kinematics.relative_euler: A_b A_1^T)
    mats = res.pop("mats")
    res["euler"] = kin.euler_from_matrices(mats)
    res["relative"] = kin.euler_from_matrices(mats @ np.swapaxes(mats[:, :1], -1, -2))
    # Neck force: every law on the neck length (Kelvin + muscle), along l; and in e_1.
    res["neck.F"] = sum(res[key] for key in res if key.startswith("length.M_"))
    res["neck.F_e1"] = res["neck.F"][:, None] * res["neck"] / np.linalg.norm(res["neck"], axis=1)[:, None]
    stored = [key for key in res if key.startswith("E_") and key != "E_dissipated"]
    res["E_total"] = sum(res[key] for key in stored)
    e0 = res["E_total"][0] + res["E_dissipated"][0]
    scale = abs(e0) if e0 != 0 else 1.0
    res["eps_E"] = np.abs(res["E_total"] + res["E_dissipated"] - e0) / scale
    res["eps_P"] = np.abs(res["P"] - res["P"][0]) / np.maximum(res["P_abs"], 1e-300)[:, None]
    res["eps_H"] = np.abs(res["H"] - res["H"][0]) / np.maximum(res["H_abs"], 1e-300)[:, None]
    return res
