"""The integrator's convergence order (convergence-order, SPEC §7): RK4 under step halving on a
smooth 3-D problem must converge at order 4.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from ..occupant.parameters import Muscle, default_occupant
from .problems import Check, problem
from .setups import simulation, windup_posture, zero3


@problem("convergence-order")
def convergence_order(path: str = "reference") -> Check:
    """Order of RK4 under step halving on a smooth 3-D problem: elastic springs only (bending and
    twist, linear and cubic terms; Kelvin neck), linear twist and neck dampers, twist muscles
    (Maxwell act states); no stops, no S damper (|S| is not smooth at S = 0), no quadratic
    terms (|x| x is not smooth at 0). Steps h = 0.4, 0.2, 0.1 ms over 0.05 s; order from
    successive differences of the final state. Error: |order - 4|."""
    occ = default_occupant()
    occ.gravity_on = False
    for j in occ.joints + [occ.nt, occ.nh, occ.ht]:
        j.stop_bending_k, j.stop_bending_c = zero3(), zero3()
        j.stop_twist_k, j.stop_twist_c = zero3(), zero3()
        j.elastic_bending_k = [40.0, 0.0, 60.0]
        j.elastic_bending_c = zero3()
        j.elastic_twist_k = [30.0, 0.0, 40.0]
        j.elastic_twist_c = [0.3, 0.0, 0.0]
        j.muscle_bending = Muscle()
    occ.ht.muscle_twist.level = 4 * 1.3558179483
    for j in occ.joints:
        j.muscle_twist = Muscle(occ.ht.muscle_twist.a1, occ.ht.muscle_twist.a2,
                                occ.ht.muscle_twist.a3, 6.0)
    occ.neck.k = [occ.neck.k[0], 0.0, 1e8]
    occ.neck.muscle = Muscle()
    occ.validate()
    posture = windup_posture(occ)
    posture.euler_rates *= 0.5
    return _order_check(occ, posture, path, 0.05, "0.05 s")


STEPS = (4e-4, 2e-4, 1e-4)  # s


def _order_check(occ, posture, path: str, duration: float, what: str) -> Check:
    """RK4's measured order over STEPS from successive differences of the final state (qpos
    through mj_differentiatePos, qvel weighted 1e-4 s^2, act 1e-8): error |order - 4|."""
    finals = []
    for h in STEPS:
        sim = simulation(occ, posture, path, timestep=h)
        tr = sim.run(duration)
        finals.append((sim.m, tr.qpos[-1], tr.qvel[-1], tr.act[-1]))

    def diff(a, b):
        dq = np.zeros(a[0].nv)
        mujoco.mj_differentiatePos(a[0], dq, 1.0, a[1], b[1])
        return math.sqrt(float(dq @ dq) + 1e-4 * float((a[2] - b[2]) @ (a[2] - b[2])) +
                         1e-8 * float((a[3] - b[3]) @ (a[3] - b[3])))

    d1, d2 = diff(finals[0], finals[1]), diff(finals[1], finals[2])
    order = math.log2(d1 / d2)
    return Check(abs(order - 4.0), 0.3, f"h = {', '.join(f'{h * 1e3:g}' for h in STEPS)} ms, "
                 f"{what}; differences {d1:.2e}, {d2:.2e}; measured order {order:.2f}")


@problem("convergence-order-apex")
def convergence_order_apex(path: str = "reference") -> Check:
    """Order of RK4 under step halving from the apex of the bending angles in motion: the
    upright posture (R_i = R = R' = 0, and S = S' = 0 against references taken there) with the
    head rolling at 30 rad/s and the chest pitching, gravity off, every bending and twist
    muscle tensed (Maxwell act states on R_i, R, R', psi) and elastic S dampers on. The angles'
    rates just after t = 0 are not 0 (SPEC §4.5: the F states at the order of the rest); a
    bare gradient's 0 at the apex made the run first order (measured order 0.99). No stops: the
    neck stays within them over 4 ms. Steps h = 0.4, 0.2, 0.1 ms; order from successive
    differences of the final state. Error: |order - 4|."""
    from ..sim.state import Posture

    occ = default_occupant().truncated(2)
    occ.gravity_on = False
    for j in occ.joints + [occ.nt, occ.nh, occ.ht]:
        j.stop_bending_k, j.stop_bending_c = zero3(), zero3()
        j.stop_twist_k, j.stop_twist_c = zero3(), zero3()
        j.elastic_bending_k = [40.0, 0.0, 0.0]
        j.elastic_bending_c = [0.5, 0.0, 0.0]
        j.muscle_bending = Muscle(0.74, 9.55, 8.77, 20.0)
        j.muscle_twist = Muscle(0.74, 9.55, 8.77, 6.0)
    occ.validate()
    posture = Posture.upright(occ)
    posture.euler_rates[-1, 2] = 30.0   # head roll, rad/s
    posture.euler_rates[0, 1] = -5.0    # chest pitch, rad/s
    return _order_check(occ, posture, path, 0.004, "4 ms from the apex")
