"""Invariance under rotations.

- rotation-invariance: a 3-D motion of the default occupant and the same problem turned by one
  rotation (posture, velocities, gravity) stay rotated copies, with every joint quantity
  unchanged.
- neutral-frame-invariance: a joint measured from a rotated neutral frame (Joint.neutral) is the
  straight joint turned by it: the same motion gives the same joint quantities, moments and
  generalized forces.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from ..occupant.parameters import Muscle, Occupant, default_occupant
from ..report.results import histories
from ..sim.state import Posture
from .problems import Check, problem
from .setups import STOP_KEYS, simulation, windup_occupant, windup_posture


@problem("rotation-invariance")
def rotation_invariance(path: str = "reference") -> Check:
    """A 3-D motion of the default occupant (every law on, muscles tensed, gravity on) and the
    same problem rigidly rotated (initial posture, velocities and the gravity vector turned by
    one rotation): every body's rotation and position stay rotated copies, and every joint
    quantity is unchanged. RK4, h = 0.1 ms, 0.05 s (stops entered). Error: rotation matrices
    and joint angles (rad), positions relative to the largest displacement."""
    from scipy.spatial.transform import Rotation

    h, duration = 1e-4, 0.05
    occ = windup_occupant(muscles=True)
    occ.gravity_on = True
    posture = windup_posture(occ, 70.0)
    rot = Rotation.from_rotvec([0.7, -1.1, 0.4])
    qmat = rot.as_matrix()
    base = simulation(occ, posture, path, timestep=h)
    turned = simulation(occ, posture, path, timestep=h)
    m, d = turned.m, turned.d
    j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "root")
    a, v = int(m.jnt_qposadr[j]), int(m.jnt_dofadr[j])
    d.qpos[a:a + 3] = qmat @ d.qpos[a:a + 3]
    quat = np.zeros(4)
    mujoco.mju_mulQuat(quat, np.roll(rot.as_quat(), 1), d.qpos[a + 3:a + 7].copy())
    d.qpos[a + 3:a + 7] = quat
    d.qvel[v:v + 3] = qmat @ d.qvel[v:v + 3]  # world-frame linear velocity; angular is local
    m.opt.gravity[:] = qmat @ m.opt.gravity
    ta, tb = base.run(duration), turned.run(duration)
    ra = histories(base, ta, every=50)
    rb = histories(turned, tb, every=50)
    e_rot, e_pos, disp = 0.0, 0.0, 0.0
    bodies = base.laws.layout.elements + [base.laws.layout.head]
    start = None
    for k in range(len(ta.time)):
        base.set_state(ta.qpos[k], ta.qvel[k], ta.act[k])
        turned.set_state(tb.qpos[k], tb.qvel[k], tb.act[k])
        mujoco.mj_kinematics(base.m, base.d)
        mujoco.mj_kinematics(m, d)
        if start is None:
            start = base.d.xpos[bodies].copy()
        disp = max(disp, np.max(np.linalg.norm(base.d.xpos[bodies] - start, axis=1)))
        for b in bodies:
            ra_mat = base.d.xmat[b].reshape(3, 3)
            e_rot = max(e_rot, np.max(np.abs(d.xmat[b].reshape(3, 3) - qmat @ ra_mat)))
            e_pos = max(e_pos, np.max(np.abs(d.xpos[b] - qmat @ base.d.xpos[b])))
    e_q = 0.0
    for key in ra:
        if "." not in key or key.endswith("_dot") or ".M_" in key:
            continue
        diff = np.abs(ra[key] - rb[key])
        if key.endswith(".Theta"):
            # A heading is undefined where its joint is straight (R = 0, as at t = 0).
            diff = diff[ra[key[: -len("Theta")] + "R"] > 1e-6]
        e_q = max(e_q, float(np.max(diff, initial=0.0)))
    err = max(e_rot, e_pos / disp, e_q)
    engaged = sum(np.any(ra[k] != 0) for k in STOP_KEYS)
    return Check(err, 1e-9, f"h = {h:g} s, {duration:g} s; rotation {e_rot:.1e}, position "
                 f"{e_pos:.1e} m, joint quantities {e_q:.1e}; {engaged}/7 stops entered")


# ---------------------------------------------------------------------------------------------
# Neutral frames (Joint.neutral): a joint measured from a rotated neutral frame

NEUTRAL_HIP = (20.0, 75.0, -15.0)    # deg: yaw, pitch, roll of joint 3's neutral frame
NEUTRAL_KNEE = (10.0, -80.0, 5.0)    # deg: joint 4's
def neutral_occupant(joint: int | None) -> Occupant:
    """The legs occupant (n = 5) with every law on (stops with dampers and the ramp, elastic
    bending and twist with linear, quadratic and cubic terms, Maxwell muscles tensed at the
    hip and knee), g = 0; torso joint `joint` (3 hip, 4 knee; None: none) measured from its
    rotated neutral frame NEUTRAL[joint]."""
    occ = default_occupant(legs=True)
    occ.gravity_on = False
    nt = occ.nt.muscle_bending
    for j in occ.joints + [occ.nt, occ.nh, occ.ht]:
        j.elastic_bending_k, j.elastic_bending_c = [3.0, 1.0, 0.5], [0.2, 0.02, 0.002]
        j.elastic_twist_k, j.elastic_twist_c = [3.0, 1.0, 0.5], [0.2, 0.02, 0.002]
        if j.stop_bending_c[0] == 0.0:
            j.stop_bending_c = [0.3, 0.03, 0.003]
    for j in occ.joints[2:]:
        j.muscle_bending = Muscle(nt.a1, nt.a2, nt.a3, 20.0)
        j.muscle_twist = Muscle(nt.a1, nt.a2, nt.a3, 5.0)
    if joint is not None:
        occ.joints[joint - 1].neutral = [math.radians(x) for x in NEUTRAL[joint]]
    return occ.validate()


# deg: yaw, pitch, roll of the rotated neutral frames of the hip (joint 3) and the knee (4)
NEUTRAL = {3: (20.0, 75.0, -15.0), 4: (10.0, -80.0, 5.0)}
# Per case (the joint with the neutral frame): Euler angles (deg) and rates (rad/s) of the
# thigh and lower leg; the hip swings into its extension and side stops, the knee into its
# hyperextension and side stops, both far from the relative pitch of 90 deg where the straight
# joints' twist is undefined. Elements 1, 2 and the head get rates too; the fixed element none.
NEUTRAL_CASES = {
    3: ([[5.0, 15.0, -5.0], [-5.0, 5.0, 5.0]], [[8.0, -25.0, 15.0], [-6.0, -20.0, 8.0]]),
    4: ([[0.0, 0.0, 0.0], [-5.0, -10.0, 5.0]], [[0.0, 0.0, 0.0], [-6.0, 10.0, 8.0]]),
}
UPPER_RATES = np.array([[6, -5, 4], [-5, 8, -6]], dtype=float)


def _neutral_case(joint: int, path: str, h: float, duration: float, every: int) -> dict:
    """The straight and the neutral-frame runs of one joint (3 or 4) with its upper element
    held fixed (all six coordinates forced), from the same generalized coordinates; errors of
    the comparison (see neutral_frame_invariance)."""
    from ..laws import kinematics as kin
    from ..occupant.geometry import geometry
    from ..sim.forcing import Forcing

    forcing = Forcing({c: 0.0 for c in ("x", "y", "z", "yaw", "pitch", "roll")}, element=joint)
    straight_occ, bent_occ = neutral_occupant(None), neutral_occupant(joint)
    posture = Posture.upright(straight_occ)
    angles, rates = NEUTRAL_CASES[joint]
    posture.euler[3:5] = np.radians(angles)
    posture.euler_rates[3:5] = rates
    posture.euler_rates[:2] = UPPER_RATES
    posture.euler_rates[-1] = [20.0, 3.0, 7.0]
    straight = forcing.simulation(straight_occ, posture, timestep=h, path=path)
    bent = forcing.simulation(bent_occ, posture, timestep=h, path=path)
    start = (straight.d.qpos.copy(), straight.d.qvel.copy(), straight.d.act.copy())
    bent.set_state(*start)
    bent.laws.set_references(bent.d)  # the plugin path rebuilds its model, state kept
    bent.set_state(*start)
    ta, tb = straight.run(duration), bent.run(duration)
    # The lower sub-chain's turn about the joint, in MuJoCo's frame (the upper element is
    # upright and fixed): C N^T C, the body quat of mjcf.build_spec.
    lay = straight.laws.layout
    turn = kin.C @ kin.neutral_matrix(bent_occ.joints[joint - 1].neutral).T @ kin.C
    upper, lower = lay.elements[joint - 1], lay.elements[joint:]
    out = {"coord": float(np.max(np.abs(ta.qpos - tb.qpos))), "rot": 0.0, "pos": 0.0, "q": 0.0,
           "m": 0.0, "f": 0.0, "stops": set()}
    first, disp = None, 0.0
    for k in range(0, len(ta.time), every):
        evs = []
        for sim, traj in ((straight, ta), (bent, tb)):
            sim.set_state(traj.qpos[k], traj.qvel[k], traj.act[k])
            sim.forward()
            evs.append((sim.d.qfrc_passive.copy(), sim.laws.evaluate(sim.d)))
        da, db = straight.d, bent.d
        pivot = da.xpos[upper] + da.xmat[upper].reshape(3, 3) @ (
            kin.C @ geometry(straight_occ).joint_lower[joint - 1])
        if first is None:
            first = da.xpos[lower].copy()
        disp = max(disp, float(np.max(np.abs(da.xpos[lower] - first))))
        for b in lower:
            out["rot"] = max(out["rot"], float(np.max(np.abs(
                db.xmat[b].reshape(3, 3) - turn @ da.xmat[b].reshape(3, 3)))))
            out["pos"] = max(out["pos"], float(np.max(np.abs(
                db.xpos[b] - pivot - turn @ (da.xpos[b] - pivot)))))
        (qa, ea), (qb, eb) = evs
        out["f"] = max(out["f"], float(np.max(np.abs(qa - qb)) / max(np.max(np.abs(qa)), 1e-300)))
        for ja, jb in zip(ea.joints, eb.joints):
            for key, value in ja.values.items():
                if key == "Theta" and ja.values["R"] < 1e-6:
                    continue  # a heading is undefined where its joint is straight
                out["q"] = max(out["q"], abs(value - jb.values[key]))
            scale = max(max((abs(v) for v in ja.moments.values()), default=0.0), 1e-300)
            for key, value in ja.moments.items():
                out["m"] = max(out["m"], abs(value - jb.moments[key]) / scale)
                if "stop" in key and value != 0.0 and ja.name == f"joint{joint}":
                    out["stops"].add(f"{ja.name}.{key}")
    out["pos"] /= max(disp, 1e-300)
    return out


@problem("neutral-frame-invariance")
def neutral_frame_invariance(path: str = "reference") -> Check:
    """A joint measured from a rotated neutral frame N is the straight joint turned by N. The
    legs occupant (every law on, g = 0) with the joint's upper element held fixed (all six
    coordinates forced) runs once with the joint straight and once with its neutral frame N
    (NEUTRAL: hip, then knee) from the same generalized coordinates, i.e. with the sub-chain
    below turned by N about the fixed joint point, a symmetry of that sub-chain: the
    coordinates stay equal, so do every joint quantity, moment and generalized force, and the
    sub-chain's rotations and positions stay the straight run's turned by N. (The fixed body
    must be the upper one: a neutral frame turns the lower body's reference, fixed in the
    upper body.) RK4, h = 0.1 ms, 0.05 s, the joint's stops entered. Error: coordinates and
    joint quantities (rad, m), rotation matrices, positions relative to the sub-chain's
    displacement, moments and generalized forces relative to their largest."""
    h, duration, every = 1e-4, 0.05, 25
    cases = {joint: _neutral_case(joint, path, h, duration, every) for joint in (3, 4)}
    err = max(max(v for k, v in c.items() if k != "stops") for c in cases.values())
    if any(len(c["stops"]) < 1 for c in cases.values()):
        err = math.inf  # the joint's stops must act for the check to mean anything
    parts = []
    for joint, c in cases.items():
        parts.append(f"{'hip' if joint == 3 else 'knee'}: coordinates {c['coord']:.1e}, "
                     f"rotation {c['rot']:.1e}, quantities {c['q']:.1e}, Q {c['f']:.1e}, "
                     f"{'+'.join(sorted(s.split('.')[1] for s in c['stops']))}")
    return Check(err, 1e-9, f"h = {h:g} s, {duration:g} s; " + "; ".join(parts))
