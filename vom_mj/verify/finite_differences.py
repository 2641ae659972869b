"""Each law's generalized force against finite differences (SPEC §4), at random states, with no
integration.

- fd-stop-bending, fd-twist-stop, fd-elastic-bending, fd-elastic-twist, fd-kelvin: the force of
  each spring law (linear, quadratic, cubic terms) against central differences of its potential.
- power-stop-bending-damper, power-twist-stop-damper, power-elastic-bending-damper,
  power-elastic-twist-damper, power-kelvin-damper: Q.qvel of each damper against the law applied
  to the finite-difference rate of its quantity, and against -dissipation rate.
- fd-muscles: every Maxwell muscle element's force against sum F dx/dq by differences of x.
- fd-neutral-frames: every spring law's force with rotated neutral frames (Joint.neutral)
  against central differences of the summed potential.

The force comes from the path under test (plugin or reference); the joint quantities and
potentials from the Python reference laws.
"""

from __future__ import annotations

import math
import zlib

import mujoco
import numpy as np

from ..laws import elements as laws
from ..occupant.parameters import Joint, Muscle, Occupant, default_occupant
from ..sim.state import Posture, apply
from .problems import Check, problem
from .setups import bare_joint, simulation, zero3

FD_STEP = 1e-6
FD_STATES = 16


def _law_occupant(law: str) -> Occupant:
    """The default occupant with only `law` on (linear, quadratic and cubic terms), g = 0.

    Stop angles are half the default ones so that random states enter the stops often; the
    ramp is the default 5 deg. law: a POTENTIAL_LAWS or DAMPER_LAWS law, or "muscles".
    """
    base = default_occupant()
    occ = default_occupant()
    occ.gravity_on = False

    def stripped(src: Joint) -> Joint:
        return bare_joint(stop_front=0.5 * src.stop_front, stop_back=0.5 * src.stop_back,
                          stop_side=0.5 * src.stop_side, stop_twist=0.5 * src.stop_twist,
                          ramp=math.radians(5.0))

    occ.joints = [stripped(j) for j in base.joints]
    occ.nt, occ.nh, occ.ht = stripped(base.nt), stripped(base.nh), stripped(base.ht)
    occ.neck.k, occ.neck.c, occ.neck.muscle = zero3(), zero3(), Muscle()
    bending = occ.joints + [occ.nt, occ.nh]
    twisting = occ.joints + [occ.ht]
    springs = {"stop_bending": (bending, "stop_bending_k"),
               "twist_stop": (twisting, "stop_twist_k"),
               "elastic_bending": (bending, "elastic_bending_k"),
               "elastic_twist": (twisting, "elastic_twist_k")}
    if law == "kelvin":
        occ.neck.k = [2e4, 1e5, 1e6]
    elif law == "kelvin_damper":
        occ.neck.c = [50.0, 30.0, 20.0]
    elif law == "muscles":
        mb, mt, ml = base.nt.muscle_bending, base.ht.muscle_twist, base.neck.muscle
        for j in bending:
            j.muscle_bending = Muscle(mb.a1, mb.a2, mb.a3, 20.0)
        for j in twisting:
            j.muscle_twist = Muscle(mt.a1, mt.a2, mt.a3, 5.0)
        occ.neck.muscle = Muscle(ml.a1, ml.a2, ml.a3, 200.0)
    elif law.endswith("_damper"):
        blocks, key = springs[law[: -len("_damper")]]
        for j in blocks:
            setattr(j, key[:-1] + "c", [0.5, 0.3, 0.2])
    else:
        blocks, key = springs[law]
        for j in blocks:
            setattr(j, key, [40.0, 30.0, 20.0])
    return occ.validate()


def _random_posture(occ: Occupant, rng, spread: float = 0.7) -> Posture:
    p = Posture.upright(occ)
    p.euler = rng.uniform(-spread, spread, p.euler.shape)
    p.euler_rates = rng.uniform(-5, 5, p.euler.shape)
    p.neck = np.array([occ.neck.l_eq * rng.uniform(0.85, 1.15), rng.uniform(0.0, 0.9),
                       rng.uniform(-math.pi, math.pi)])
    p.neck_rates = rng.uniform(-1, 1, 3) * np.array([0.3, 5, 5])
    return p


class _Probe:
    """Generalized forces of the chosen path at a state, and the reference laws' view of it."""

    def __init__(self, occ: Occupant, equilibrium: Posture, path: str):
        self.occ = occ
        self.sim = simulation(occ, equilibrium, path, equilibrium=equilibrium)
        self.ref = (self.sim if path == "reference"
                    else simulation(occ, equilibrium, "reference", equilibrium=equilibrium))
        self.m, self.d = self.sim.m, self.sim.d
        self.rd = self.ref.d

    def set(self, posture: Posture, act=None):
        apply(self.m, self.d, self.occ, posture)
        if act is not None:
            self.d.act[:len(act)] = act
        self.qpos, self.qvel, self.act = self.d.qpos.copy(), self.d.qvel.copy(), self.d.act.copy()

    def qfrc(self) -> np.ndarray:
        self.sim.set_state(self.qpos, self.qvel, self.act)
        with self.sim.installed():
            mujoco.mj_forward(self.m, self.d)
        return self.d.qfrc_passive.copy()

    def evaluate(self, qpos=None, qvel=None):
        rm, rd = self.ref.m, self.rd
        rd.qpos[:] = self.qpos if qpos is None else qpos
        rd.qvel[:] = self.qvel if qvel is None else qvel
        rd.act[:] = self.act
        mujoco.mj_kinematics(rm, rd)
        mujoco.mj_comPos(rm, rd)
        return self.ref.laws.evaluate(rd)

    def shifted(self, v: np.ndarray, s: float) -> np.ndarray:
        q = self.qpos.copy()
        mujoco.mj_integratePos(self.m, q, v, s)
        return q


def _joint_values(ev) -> dict[str, dict[str, float]]:
    return {js.name: dict(js.values) for js in ev.joints}


def _coverage(counts: dict[str, int], need: int) -> tuple[bool, str]:
    text = ", ".join(f"{k} {v}/{FD_STATES}" for k, v in counts.items())
    return all(v >= need for v in counts.values()), text


POTENTIAL_LAWS = {
    # row name: (law, energy key, joints where it acts)
    "fd-stop-bending": ("stop_bending", "stop", ("joint1", "joint2", "nt", "nh")),
    "fd-twist-stop": ("twist_stop", "twist_stop", ("joint1", "joint2", "ht")),
    "fd-elastic-bending": ("elastic_bending", "elastic", ("joint1", "joint2", "nt", "nh")),
    "fd-elastic-twist": ("elastic_twist", "elastic_twist", ("joint1", "joint2", "ht")),
    "fd-kelvin": ("kelvin", "kelvin", ("length",)),
}


def _potential_check(law: str, key: str, joints, path: str) -> Check:
    occ = _law_occupant(law)
    rng = np.random.default_rng(zlib.crc32(law.encode()))
    probe = _Probe(occ, _random_posture(occ, rng, 0.4), path)
    err, counts = 0.0, {j: 0 for j in joints}
    for _ in range(FD_STATES):
        probe.set(_random_posture(occ, rng))
        q = probe.qfrc()
        ev = probe.evaluate()
        for js in ev.joints:
            if js.name in counts and js.energy.get(key, 0.0) > 0:
                counts[js.name] += 1
        for _ in range(3):
            v = rng.normal(size=probe.m.nv)
            vp = probe.evaluate(probe.shifted(v, FD_STEP)).potential().get(key, 0.0)
            vm = probe.evaluate(probe.shifted(v, -FD_STEP)).potential().get(key, 0.0)
            fd = (vp - vm) / (2 * FD_STEP)
            scale = np.linalg.norm(q) * np.linalg.norm(v)
            if scale > 0:
                err = max(err, abs(-q @ v - fd) / scale)
    ok, text = _coverage(counts, 2)
    detail = f"central differences, step {FD_STEP:g}; states where the law acts: {text}"
    return Check(err if ok else math.inf, 1e-6, detail)


def _register(table: dict, run, doc) -> None:
    """One problem per row of `table` ({row: (law, quantity, joints)}): run(law, quantity,
    joints, path) -> Check, its docstring doc(law, quantity, joints)."""
    for row, (law, qty, joints) in table.items():
        def check(path: str = "reference", law=law, qty=qty, joints=joints) -> Check:
            return run(law, qty, joints, path)

        check.__doc__ = doc(law, qty, joints)
        problem(row)(check)


_register(POTENTIAL_LAWS, _potential_check, lambda law, key, joints: (
    f"Generalized force of the {law.replace('_', ' ')} law (linear, quadratic and cubic terms) "
    f"against central differences of its potential along random directions at {FD_STATES} "
    f"random states; one row per law, every joint where it acts ({', '.join(joints)}). No "
    "integration."))


DAMPER_LAWS = {
    # row name: (law, the quantity its damper acts on, joints where it acts)
    "power-stop-bending-damper": ("stop_bending_damper", "R", ("joint1", "joint2", "nt", "nh")),
    "power-twist-stop-damper": ("twist_stop_damper", "psi", ("joint1", "joint2", "ht")),
    "power-elastic-bending-damper": ("elastic_bending_damper", "S",
                                     ("joint1", "joint2", "nt", "nh")),
    "power-elastic-twist-damper": ("elastic_twist_damper", "psi", ("joint1", "joint2", "ht")),
    "power-kelvin-damper": ("kelvin_damper", "l", ("length",)),
}


def _block(occ: Occupant, name: str) -> Joint | None:
    if name.startswith("joint"):
        return occ.joints[int(name[5:]) - 1]
    return getattr(occ, name, None)


def _damper_power(occ: Occupant, law: str, name: str, values: dict, rate: float) -> float:
    """Power of one damper from the law, given the quantity's rate (finite differences)."""
    if law == "kelvin_damper":
        return laws.damper(occ.neck.c, rate) * rate
    j = _block(occ, name)
    if law == "stop_bending_damper":
        f, _ = laws.cone(values["Theta"], j.stop_front, j.stop_back, j.stop_side)
        delta = values["R"] - f
        scale = laws.ramp(delta, j.ramp) if delta > 0 else 0.0
        return scale * laws.damper(j.stop_bending_c, rate) * rate
    if law == "twist_stop_damper":
        delta = abs(values["psi"]) - j.stop_twist
        scale = laws.ramp(delta, j.ramp) if delta > 0 else 0.0
        return scale * laws.damper(j.stop_twist_c, rate) * rate
    if law == "elastic_bending_damper":
        return laws.damper(j.elastic_bending_c, rate) * rate
    return laws.damper(j.elastic_twist_c, rate) * rate


def _damper_check(law: str, quantity: str, joints, path: str) -> Check:
    occ = _law_occupant(law)
    rng = np.random.default_rng(zlib.crc32(law.encode()))
    probe = _Probe(occ, _random_posture(occ, rng, 0.4), path)
    err, counts = 0.0, {j: 0 for j in joints}
    for _ in range(FD_STATES):
        probe.set(_random_posture(occ, rng))
        q = probe.qfrc()
        ev = probe.evaluate()
        vals = _joint_values(ev)
        vp = _joint_values(probe.evaluate(probe.shifted(probe.qvel, FD_STEP)))
        vm = _joint_values(probe.evaluate(probe.shifted(probe.qvel, -FD_STEP)))
        power = 0.0
        for name in joints:
            rate = (vp[name][quantity] - vm[name][quantity]) / (2 * FD_STEP)
            p = _damper_power(occ, law, name, vals[name], rate)
            counts[name] += p != 0.0
            power += p
        got = float(q @ probe.qvel)
        scale = max(abs(power), 1e-300)
        err = max(err, abs(got - power) / scale, abs(got + ev.dissipation_rate) / scale)
    ok, text = _coverage(counts, 2)
    detail = (f"Q.qvel vs the law on finite-difference rates (step {FD_STEP:g}) and vs "
              f"-dissipation rate; states where it acts: {text}")
    return Check(err if ok else math.inf, 1e-6, detail)


_register(DAMPER_LAWS, _damper_check, lambda law, qty, joints: (
    f"Power of the {law.replace('_', ' ')} (linear, quadratic and cubic terms): Q.qvel equals "
    f"the damper law applied to the finite-difference rate of its quantity ({qty}) and equals "
    f"-dissipation rate, at {FD_STATES} random states ({', '.join(joints)}). No integration."))


MUSCLE_QUANTITY = {"nt_bending": ("nt", "R"), "nh_bending": ("nh", "R"), "ht_twist": ("ht", "psi"),
                   "neck_length": ("length", "l")}


@problem("fd-muscles")
def fd_muscles(path: str = "reference") -> Check:
    """Every Maxwell muscle element (torso bending and twist, N-T, N-H, H-T, neck length) with a
    random force state: the generalized force equals sum F dx/dq, checked along random directions
    against central differences of each quantity x (step 1e-6). No integration."""
    occ = _law_occupant("muscles")
    rng = np.random.default_rng(77)
    probe = _Probe(occ, _random_posture(occ, rng, 0.4), path)
    names = probe.sim.laws.layout.muscles
    err = 0.0
    for _ in range(FD_STATES):
        forces = rng.uniform(-50, 50, len(names))
        forces[names.index("neck_length")] = -rng.uniform(50, 500)
        probe.set(_random_posture(occ, rng), forces)
        q = probe.qfrc()
        for _ in range(3):
            v = rng.normal(size=probe.m.nv)
            vp = _joint_values(probe.evaluate(probe.shifted(v, FD_STEP)))
            vm = _joint_values(probe.evaluate(probe.shifted(v, -FD_STEP)))
            expected = 0.0
            for f, name in zip(forces, names):
                joint, qty = MUSCLE_QUANTITY.get(name, (name.split("_")[0],
                                                        "R" if name.endswith("bending") else "psi"))
                expected += f * (vp[joint][qty] - vm[joint][qty]) / (2 * FD_STEP)
            err = max(err, abs(q @ v - expected) / (np.linalg.norm(q) * np.linalg.norm(v)))
    return Check(err, 1e-6, f"{len(names)} elements ({', '.join(names)}); central differences, "
                 f"step {FD_STEP:g}, {FD_STATES} states x 3 directions")


NEUTRAL_FD = {1: (0.0, -15.0, 5.0), 3: (10.0, 70.0, -20.0), 4: (5.0, -60.0, 10.0)}  # deg


@problem("fd-neutral-frames")
def fd_neutral_frames(path: str = "reference") -> Check:
    """With neutral frames (joints 1, 3, 4 of the legs occupant measured from rotated frames,
    NEUTRAL_FD), the generalized force of every spring law at once (stops, twist stops,
    elastic bending and twist, linear, quadratic and cubic terms; g = 0) against central
    differences of their summed potential along random directions, at FD_STATES random states
    near the reference posture (every joint within ~0.5 rad of its neutral frame). No
    integration."""
    from ..laws import kinematics as kin
    from ..occupant.geometry import geometry

    occ = default_occupant(legs=True)
    occ.gravity_on = False
    for i, angles in NEUTRAL_FD.items():
        occ.joints[i - 1].neutral = [math.radians(x) for x in angles]
    for j in occ.joints + [occ.nt, occ.nh, occ.ht]:
        for key in ("stop_front", "stop_back", "stop_side", "stop_twist"):
            setattr(j, key, 0.5 * getattr(j, key))
        for key in ("stop_bending_k", "stop_twist_k", "elastic_bending_k", "elastic_twist_k"):
            setattr(j, key, [40.0, 30.0, 20.0])
        for key in ("stop_bending_c", "stop_twist_c", "elastic_bending_c", "elastic_twist_c"):
            setattr(j, key, zero3())
        j.muscle_bending, j.muscle_twist = Muscle(), Muscle()
    occ.neck.c, occ.neck.muscle = zero3(), Muscle()  # no damper: Q is -dV/dq alone
    occ.validate()
    rng = np.random.default_rng(4242)
    rotation = geometry(occ).rotation

    def near(spread: float) -> Posture:
        p = _random_posture(occ, rng, spread)
        for k, a in enumerate(rotation):  # each element turned from its reference orientation
            p.euler[k] = kin.euler_from_matrix(kin.matrix_from_euler(*p.euler[k]) @ a)
        return p

    probe = _Probe(occ, near(0.2), path)
    err, acting = 0.0, set()
    for _ in range(FD_STATES):
        probe.set(near(0.5))
        q = probe.qfrc()
        for js in probe.evaluate().joints:
            acting.update(f"{js.name}.{k}" for k, v in js.energy.items() if v > 0)
        for _ in range(3):
            v = rng.normal(size=probe.m.nv)
            vp = sum(probe.evaluate(probe.shifted(v, FD_STEP)).potential().values())
            vm = sum(probe.evaluate(probe.shifted(v, -FD_STEP)).potential().values())
            err = max(err, abs(-q @ v - (vp - vm) / (2 * FD_STEP))
                      / (np.linalg.norm(q) * np.linalg.norm(v)))
    need = {f"joint{i}.{law}" for i in NEUTRAL_FD for law in ("stop", "elastic")}
    missing = sorted(need - acting)
    return Check(err if not missing else math.inf, 1e-6,
                 f"central differences, step {FD_STEP:g}, {FD_STATES} states x 3 directions; "
                 f"neutral frames at joints {', '.join(map(str, NEUTRAL_FD))}"
                 + (f"; never acting: {', '.join(missing)}" if missing else ""))
