"""The comparison model: an HSRI-3-D-like occupant run beside VOM under the same excitation.

The thesis checks VOM against the HSRI 3-D model (Robbins, Bennett and Roberts): a one-mass
torso and a head on a single ball-and-socket neck joint whose stops act on the relative Euler
angles of the head with respect to the torso. HSRI 3-D itself is not available; this is a model
of that kind with a small, stated law set, built with MjSpec:

- Bodies `element1` (the one-mass torso; the name lets vom_mj.sim.forcing find it at the root)
  and `head`. The torso has the same root joints as VOM's
  forced element (`root_x .. root_roll`: x, y, z slides then yaw, pitch, roll hinges about
  Bowman's axes), so one forcing description drives both models.
- The neck is one joint at the pivot, on the torso's centreline at `neck_height` above its mass
  centre, made of three hinges `neck_yaw`, `neck_pitch`, `neck_roll` in Bowman's order about the
  torso's axes: their coordinates *are* the relative yaw, pitch and roll of the head (Bowman
  signs: flexion negative pitch, lean right positive roll, turn right positive yaw).
  The head's mass centre is `head_offset` straight above the pivot in the reference posture.
- Laws on each relative angle q (rad), one call each into vom_mj.laws.elements:
  stop: `laws.twist_stop` on q with stop angle f (yaw: f_yaw; pitch: f_flexion when q < 0,
  f_extension when q >= 0; roll: f_roll), springs k and dampers c with the damping ramp;
  elastic: `laws.spring` on q - q(0) plus `laws.damper` on qdot. The moment is the generalized
  force of the hinge (HSRI 3-D's coordinates are these Euler angles).

`from_occupant` takes every value from a VOM occupant so scenario parameter changes carry over:
torso mass = sum of the torso element masses (90.4 lb for §8.1); torso inertias HSRI 3-D's
(12.78, 11.5, 3.65 lb in s^2, §8.1.1); head = VOM's head; `neck_height` = l_1/2 (so the pivot is
at the top of VOM's chest centreline and the two models' torso mass centres coincide, as §10.2
requires); `head_offset` = l_eq + r (VOM's upright head height above N-T); stop angles are the
composite neck ranges the thesis matches to HSRI 3-D (§10.2: flexion 60 + 10 = 70 deg, lateral
25 + 25 = 50 deg; extension 15 + 30 = 45 deg; yaw = the H-T twist stop, 60 deg); bending stop and
elastic coefficients are VOM's N-T values (§8.1.2 says those were matched to HSRI's), yaw stop
and elastic coefficients VOM's H-T values. There is no muscle law and no neck stretch.
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass, field

import mujoco
import numpy as np

from ..laws import elements as laws
from ..laws import kinematics as kin
from ..model.mjcf import IN
from ..occupant.parameters import Occupant
from ..occupant.units import ureg
from .simulate import Trajectory, integrate

ROOT_COORDS = ("x", "y", "z", "yaw", "pitch", "roll")
NECK_AXES = ("yaw", "pitch", "roll")
# HSRI 3-D torso principal inertias about i, j, k (thesis §8.1.1), lb in s^2.
HSRI_TORSO_INERTIA = [ureg.Quantity(v, "lbf*in*s**2").to("kg*m**2").magnitude
                      for v in (12.78, 11.5, 3.65)]


@dataclass
class ComparisonParams:
    """SI parameters of the comparison model (kg, kg m^2, m, rad, N m/rad**j, N m (s/rad)**j)."""

    torso_mass: float
    torso_inertia: list[float]
    neck_height: float
    head_mass: float
    head_inertia: list[float]
    head_offset: float
    stop_yaw: float
    stop_flexion: float
    stop_extension: float
    stop_roll: float
    ramp: float
    stop_bending_k: list[float] = field(default_factory=lambda: [0.0] * 3)
    stop_bending_c: list[float] = field(default_factory=lambda: [0.0] * 3)
    stop_twist_k: list[float] = field(default_factory=lambda: [0.0] * 3)
    stop_twist_c: list[float] = field(default_factory=lambda: [0.0] * 3)
    elastic_bending_k: list[float] = field(default_factory=lambda: [0.0] * 3)
    elastic_bending_c: list[float] = field(default_factory=lambda: [0.0] * 3)
    elastic_twist_k: list[float] = field(default_factory=lambda: [0.0] * 3)
    elastic_twist_c: list[float] = field(default_factory=lambda: [0.0] * 3)
    gravity: float = 9.80665
    gravity_on: bool = True

    def stop_angle(self, axis: str, q: float) -> float:
        """Stop angle (rad) of one relative angle at its current sign."""
        if axis == "yaw":
            return self.stop_yaw
        if axis == "pitch":
            return self.stop_flexion if q < 0.0 else self.stop_extension
        return self.stop_roll


def from_occupant(occ: Occupant) -> ComparisonParams:
    """Comparison parameters matched to a VOM occupant (see the module docstring)."""
    nt, nh, ht = occ.nt, occ.nh, occ.ht
    return ComparisonParams(
        torso_mass=float(sum(e.mass for e in occ.elements)),
        torso_inertia=list(HSRI_TORSO_INERTIA),
        neck_height=occ.elements[0].length / 2,
        head_mass=occ.head.mass,
        head_inertia=list(occ.head.inertia),
        head_offset=occ.neck.l_eq + occ.head.r,
        stop_yaw=ht.stop_twist,
        stop_flexion=nt.stop_front + nh.stop_front,
        stop_extension=nt.stop_back + nh.stop_back,
        stop_roll=nt.stop_side + nh.stop_side,
        ramp=nt.ramp,
        stop_bending_k=list(nt.stop_bending_k),
        stop_bending_c=list(nt.stop_bending_c),
        stop_twist_k=list(ht.stop_twist_k),
        stop_twist_c=list(ht.stop_twist_c),
        elastic_bending_k=list(nt.elastic_bending_k),
        elastic_bending_c=list(nt.elastic_bending_c),
        elastic_twist_k=list(ht.elastic_twist_k),
        elastic_twist_c=list(ht.elastic_twist_c),
        gravity=occ.gravity,
        gravity_on=occ.gravity_on,
    )


def _mj(v) -> list[float]:
    return (kin.C @ np.asarray(v, dtype=float)).tolist()


def _body(body, mass, inertia, size, rgba, name):
    body.mass = float(mass)
    body.inertia = [float(x) for x in inertia]
    body.ipos = [0.0, 0.0, 0.0]
    body.iquat = [1.0, 0.0, 0.0, 0.0]
    body.explicitinertial = True
    geom = body.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_ELLIPSOID, size=size, rgba=rgba)
    geom.contype = 0
    geom.conaffinity = 0
    geom.mass = 0.0


def build_spec(p: ComparisonParams, timestep: float = 1e-4) -> mujoco.MjSpec:
    """The comparison model as an MjSpec (root: Bowman slides and hinges; neck: three hinges)."""
    spec = mujoco.MjSpec()
    spec.modelname = "comparison_hsri_like"
    spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
    spec.compiler.autolimits = True
    spec.option.timestep = timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_RK4
    spec.option.gravity = [0.0, 0.0, -p.gravity if p.gravity_on else 0.0]
    spec.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    spec.visual.global_.offwidth = 1280
    spec.visual.global_.offheight = 720
    world = spec.worldbody
    world.add_light(name="key", pos=[1.0, -2.0, 2.0], dir=[-0.4, 0.8, -0.6])
    # Named element1 so vom_mj.sim.forcing finds the forced element at the root of the tree.
    torso = world.add_body(name="element1", pos=[0.0, 0.0, 0.0])
    for axis, name in zip(np.eye(3), ("root_x", "root_y", "root_z")):
        torso.add_joint(name=name, type=mujoco.mjtJoint.mjJNT_SLIDE, axis=_mj(axis))
    for axis, name in zip((2, 1, 0), ("root_yaw", "root_pitch", "root_roll")):
        torso.add_joint(name=name, type=mujoco.mjtJoint.mjJNT_HINGE, axis=_mj(np.eye(3)[axis]))
    half = p.neck_height
    _body(torso, p.torso_mass, p.torso_inertia, [4.5 * IN, 6.5 * IN, max(half, 0.05)],
          [0.45, 0.6, 0.5, 1], "torso_geom")
    pivot = np.array([0.0, 0.0, -p.neck_height])
    torso.add_site(name="pivot", pos=_mj(pivot), size=[0.012, 0, 0], rgba=[0.2, 0.7, 0.3, 1])
    torso.add_site(name="torso_com", pos=[0, 0, 0], size=[0.012, 0, 0], rgba=[0.9, 0.3, 0.2, 1])
    head = torso.add_body(name="head", pos=_mj(pivot + [0.0, 0.0, -p.head_offset]))
    for axis, name in zip((2, 1, 0), ("neck_yaw", "neck_pitch", "neck_roll")):
        head.add_joint(name=name, type=mujoco.mjtJoint.mjJNT_HINGE, axis=_mj(np.eye(3)[axis]),
                       pos=_mj([0.0, 0.0, p.head_offset]))
    _body(head, p.head_mass, p.head_inertia, [4.25 * IN, 3.0 * IN, 6.0 * IN],
          [0.85, 0.7, 0.6, 1], "head_geom")
    head.add_site(name="head_com", pos=[0, 0, 0], size=[0.012, 0, 0], rgba=[0.9, 0.3, 0.2, 1])
    head.add_site(name="pivot_head", pos=_mj([0.0, 0.0, p.head_offset]), size=[0.01, 0, 0])
    tendon = spec.add_tendon(name="neck", width=0.02, rgba=[0.8, 0.6, 0.5, 1])
    tendon.wrap_site("pivot")
    tendon.wrap_site("head_com")
    return spec


def build_model(p: ComparisonParams, timestep: float = 1e-4) -> mujoco.MjModel:
    return build_spec(p, timestep).compile()


@dataclass
class Layout:
    """qpos/dof addresses of the comparison model's joints."""

    root_qpos: dict[str, int]
    root_dof: dict[str, int]
    neck_qpos: list[int]
    neck_dof: list[int]
    torso: int
    head: int

    @classmethod
    def of(cls, m: mujoco.MjModel) -> Layout:
        jid = lambda name: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)
        return cls(
            root_qpos={c: int(m.jnt_qposadr[jid(f"root_{c}")]) for c in ROOT_COORDS},
            root_dof={c: int(m.jnt_dofadr[jid(f"root_{c}")]) for c in ROOT_COORDS},
            neck_qpos=[int(m.jnt_qposadr[jid(f"neck_{a}")]) for a in NECK_AXES],
            neck_dof=[int(m.jnt_dofadr[jid(f"neck_{a}")]) for a in NECK_AXES],
            torso=mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "element1"),
            head=mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "head"),
        )


@dataclass
class Evaluation:
    """Moments (N m) per law on each relative angle, the stop deformations and the power."""

    angles: np.ndarray            # relative yaw, pitch, roll (rad)
    rates: np.ndarray             # their rates (rad/s)
    moments: dict[str, np.ndarray]  # 'stop', 'elastic': (3,) per axis
    energy: dict[str, float]
    qfrc: np.ndarray
    dissipation_rate: float


class ComparisonLaws:
    """The comparison model's neck laws, applied as MuJoCo passive forces."""

    def __init__(self, m: mujoco.MjModel, p: ComparisonParams):
        self.m = m
        self.p = p
        self.layout = Layout.of(m)
        self.q0 = np.zeros(3)

    def set_references(self, d: mujoco.MjData) -> None:
        """Elastic equilibrium: the relative angles of the state in d (t = 0)."""
        self.q0 = np.array([d.qpos[a] for a in self.layout.neck_qpos])

    def evaluate(self, d: mujoco.MjData) -> Evaluation:
        p, lay = self.p, self.layout
        q = np.array([d.qpos[a] for a in lay.neck_qpos])
        qd = np.array([d.qvel[a] for a in lay.neck_dof])
        stop = np.zeros(3)
        elastic = np.zeros(3)
        e_stop = e_el = power = 0.0
        for k, axis in enumerate(NECK_AXES):
            if axis == "yaw":
                ks, cs, ke, ce = p.stop_twist_k, p.stop_twist_c, p.elastic_twist_k, p.elastic_twist_c
            else:
                ks, cs = p.stop_bending_k, p.stop_bending_c
                ke, ce = p.elastic_bending_k, p.elastic_bending_c
            ms, md, v = laws.twist_stop(q[k], qd[k], p.stop_angle(axis, q[k]), ks, cs, p.ramp)
            stop[k] = ms + md
            e_stop += v
            power += -md * qd[k]
            m_el, v_el = laws.spring(ke, q[k] - self.q0[k])
            m_d = laws.damper(ce, qd[k])
            elastic[k] = m_el + m_d
            e_el += v_el
            power += -m_d * qd[k]
        qfrc = np.zeros(self.m.nv)
        for k, dof in enumerate(lay.neck_dof):
            qfrc[dof] = stop[k] + elastic[k]
        return Evaluation(q, qd, {"stop": stop, "elastic": elastic},
                          {"stop": e_stop, "elastic": e_el}, qfrc, power)

    def passive(self, m: mujoco.MjModel, d: mujoco.MjData) -> None:
        d.qfrc_passive[:] += self.evaluate(d).qfrc

    @contextlib.contextmanager
    def install(self):
        """Hook the laws into MuJoCo's global passive callback for the block."""
        old = mujoco.get_mjcb_passive()
        mujoco.set_mjcb_passive(self.passive)
        try:
            yield self
        finally:
            mujoco.set_mjcb_passive(old)


@dataclass
class ComparisonPosture:
    """Initial state in Bowman's terms: torso x, y, z (m), yaw, pitch, roll (rad) and their rates;
    head yaw, pitch, roll relative to the torso (rad) and their rates."""

    torso: np.ndarray = field(default_factory=lambda: np.zeros(6))
    torso_rates: np.ndarray = field(default_factory=lambda: np.zeros(6))
    neck: np.ndarray = field(default_factory=lambda: np.zeros(3))
    neck_rates: np.ndarray = field(default_factory=lambda: np.zeros(3))


class ComparisonSimulation:
    """The comparison model, its laws, data and (optional) forcing, with the same recorded RK4
    loop as VOM's simulate.Simulation (kept separate: the comparison model has no plugin path
    and no native forcing)."""

    def __init__(self, p: ComparisonParams, posture: ComparisonPosture | None = None,
                 timestep: float = 1e-4, forcing=None):
        self.p = p
        self.occ = None
        self.m = build_model(p, timestep)
        self.d = mujoco.MjData(self.m)
        self.laws = ComparisonLaws(self.m, p)
        self.forcing = forcing
        self.posture = posture or ComparisonPosture()
        self.apply(self.posture)
        self.laws.set_references(self.d)

    @contextlib.contextmanager
    def installed(self):
        """Laws (mjcb_passive) and forcing (mjcb_control) hooked in for the block."""
        with contextlib.ExitStack() as stack:
            stack.enter_context(self.laws.install())
            if self.forcing is not None:
                stack.enter_context(self.forcing.install(self))
            yield

    def run(self, duration: float, progress=None) -> Trajectory:
        """Integrate for `duration` s from the current state; record every step."""
        if not duration > 0:
            raise ValueError(f"duration = {duration!r}: allowed range is > 0 s")
        with self.installed():
            return integrate(self.m, self.d, round(duration / self.m.opt.timestep), progress,
                             what="comparison model")

    def set_state(self, qpos, qvel, act, time=0.0) -> None:
        self.d.qpos[:], self.d.qvel[:], self.d.act[:] = qpos, qvel, act
        self.d.time = time

    def apply(self, posture: ComparisonPosture) -> None:
        """Write a posture into qpos/qvel (generalized coordinates are Bowman's here)."""
        lay = self.laws.layout
        mujoco.mj_resetData(self.m, self.d)
        for k, c in enumerate(ROOT_COORDS):
            self.d.qpos[lay.root_qpos[c]] = posture.torso[k]
            self.d.qvel[lay.root_dof[c]] = posture.torso_rates[k]
        for k in range(3):
            self.d.qpos[lay.neck_qpos[k]] = posture.neck[k]
            self.d.qvel[lay.neck_dof[k]] = posture.neck_rates[k]
        self.d.time = 0.0
        mujoco.mj_kinematics(self.m, self.d)

    def coordinate_index(self) -> dict[str, int]:
        """dof address of each root coordinate (for forcing) by Bowman name."""
        return dict(self.laws.layout.root_dof)


def histories(sim: ComparisonSimulation, traj, every: int = 1) -> dict[str, np.ndarray]:
    """Bowman-convention outputs of a comparison run (SI, rad).

    Keys: time; torso_euler, head_euler (k, 3) inertial yaw, pitch, roll; relative (k, 3) head
    w.r.t. torso (the neck coordinates); relative_dot (k, 3); torso_position, head_position
    (k, 3) mass centres; head_omega (k, 3) body-frame angular velocity (alpha, beta, gamma);
    'neck.M_stop_<axis>', 'neck.M_elastic_<axis>' (N m); E_stop, E_elastic (J).
    """
    m, d, lay = sim.m, sim.d, sim.laws.layout
    rows = range(0, len(traj.time), every)
    out: dict[str, list] = {}
    jr = np.zeros((3, m.nv))
    saved = (d.qpos.copy(), d.qvel.copy(), d.act.copy(), d.time)
    try:
        for k in rows:
            sim.set_state(traj.qpos[k], traj.qvel[k], traj.act[k], traj.time[k])
            mujoco.mj_kinematics(m, d)
            mujoco.mj_comPos(m, d)
            ev = sim.laws.evaluate(d)
            a_t = kin.bowman_matrix(d.xmat[lay.torso])
            a_h = kin.bowman_matrix(d.xmat[lay.head])
            mujoco.mj_jacBody(m, d, None, jr, lay.head)
            w = kin.bowman_axes(d.xmat[lay.head]) @ (jr @ d.qvel)
            vals = {
                "time": traj.time[k],
                "mats": (a_t, a_h),
                "relative": ev.angles,
                "relative_dot": ev.rates,
                "torso_position": kin.C @ d.xpos[lay.torso],
                "head_position": kin.C @ d.xpos[lay.head],
                "head_omega": w,
                "E_stop": ev.energy["stop"],
                "E_elastic": ev.energy["elastic"],
            }
            for law, moments in ev.moments.items():
                for axis, value in zip(NECK_AXES, moments):
                    vals[f"neck.M_{law}_{axis}"] = value
            for key, value in vals.items():
                out.setdefault(key, []).append(value)
    finally:
        sim.set_state(*saved)
    res = {key: np.asarray(v) for key, v in out.items()}
    # every row's angles in one call (kinematics.euler_from_matrices: the same numbers)
    res["torso_euler"], res["head_euler"] = np.moveaxis(
        kin.euler_from_matrices(res.pop("mats")), 1, 0)
    return res
