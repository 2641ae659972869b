"""The Python reference force path: every SPEC §4 law applied through MuJoCo.

`Laws.evaluate` turns a MuJoCo state into joint quantities, per-law moments, potentials,
the generalized force and the Maxwell force rates; `Laws.install` hooks it into MuJoCo as
`mjcb_passive` (adds to qfrc_passive at every RK4 stage) and `mjcb_act_dyn` (the Maxwell forces
and the dissipated energy are `act` states, so RK4 integrates them at 4th order).

A torso joint with a neutral frame N (Joint.neutral) is evaluated with the upper axes a replaced
by a' = N a (kinematics.neutral_axes) in every quantity and in its elastic references, so all
its quantities are 0 in the neutral posture; a straight joint (N = I) skips the product.
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass, field

import mujoco
import numpy as np

from ..occupant.geometry import muscle_elements, neck_rest, neutral_frames
from ..occupant.parameters import Joint, Occupant
from . import elements as laws
from . import kinematics as kin


@dataclass
class Layout:
    """Where the occupant's pieces live in a compiled model."""

    elements: list[int]   # body ids of elements 1..n
    head: int
    slide_qpos: int       # qpos address of neck_x (neck_y, neck_z follow)
    slide_dof: int
    s0: np.ndarray        # neck vector at qpos0 (e_1 components)
    muscles: list[str]
    act_muscle: int       # act address of the first muscle
    act_dissipation: int  # act address of the dissipated-energy accumulator (-1: none)
    neutral: list = field(default_factory=list)  # N per torso joint, None where straight

    @classmethod
    def of(cls, m: mujoco.MjModel, occ: Occupant) -> Layout:
        def bid(name):
            return mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name)

        jx = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "neck_x")
        names = [name for name, _ in muscle_elements(occ)]
        first = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, f"muscle_{names[0]}") if names else -1
        diss = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, "dissipation")
        return cls(
            elements=[bid(f"element{i}") for i in range(1, occ.n + 1)],
            head=bid("head"),
            slide_qpos=int(m.jnt_qposadr[jx]),
            slide_dof=int(m.jnt_dofadr[jx]),
            s0=neck_rest(occ),
            muscles=names,
            act_muscle=int(m.actuator_actadr[first]) if first >= 0 else -1,
            act_dissipation=int(m.actuator_actadr[diss]) if diss >= 0 else -1,
            neutral=neutral_frames(occ),
        )

    def neck(self, d: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
        """Neck vector s and its rate (e_1 components, m and m/s)."""
        q = d.qpos[self.slide_qpos:self.slide_qpos + 3]
        v = d.qvel[self.slide_dof:self.slide_dof + 3]
        return self.s0 + q, v.copy()


@dataclass
class References:
    """Elastic equilibrium of every joint (SPEC §4.3): the posture at t = 0 unless given."""

    w0: list[np.ndarray]   # k_a in e_b per torso joint
    psi0: list[float]      # torso twist per joint
    s0: np.ndarray         # neck vector (N-T elastic)
    c0: np.ndarray         # l/l in e_h (N-H elastic)
    psih0: float           # head-torso twist

    @classmethod
    def of(cls, m: mujoco.MjModel, d: mujoco.MjData, layout: Layout) -> References:
        """The references of the state in d; a torso joint with a neutral frame N (in
        layout.neutral) has the w0 and psi0 of (a', b), a' = N a."""
        mujoco.mj_kinematics(m, d)
        axes = [kin.bowman_axes(d.xmat[b]) for b in layout.elements]
        h = kin.bowman_axes(d.xmat[layout.head])
        s, _ = layout.neck(d)
        nj = len(axes) - 1
        neutral = layout.neutral or [None] * nj
        upper = [kin.neutral_axes(axes[i], neutral[i]) for i in range(nj)]
        return cls(
            w0=[kin.torso_w(upper[i], axes[i + 1]) for i in range(nj)],
            psi0=[kin.twist(upper[i], axes[i + 1]).value for i in range(nj)],
            s0=s.copy(),
            c0=kin.nh_c(h, axes[0], s),
            psih0=kin.head_twist(h, axes[0]).value,
        )


@dataclass
class JointState:
    """One joint's quantities (rad, m), rates, and moments per law (N m, or N for the length)."""

    name: str
    values: dict[str, float] = field(default_factory=dict)
    rates: dict[str, float] = field(default_factory=dict)
    moments: dict[str, float] = field(default_factory=dict)
    energy: dict[str, float] = field(default_factory=dict)


@dataclass
class Evaluation:
    """All laws at one state: per-joint details, generalized force, Maxwell rates, power."""

    joints: list[JointState]
    qfrc: np.ndarray
    act_dot: np.ndarray       # rates of the Maxwell forces, in muscle order
    dissipation_rate: float   # W
    maxwell: dict[str, float]  # Maxwell forces by element name

    def potential(self) -> dict[str, float]:
        """Stored energy per law (J), summed over joints."""
        out: dict[str, float] = {}
        for js in self.joints:
            for key, value in js.energy.items():
                out[key] = out.get(key, 0.0) + value
        return out


class Laws:
    """The SPEC §4 laws of one occupant on one compiled model (Python reference)."""

    def __init__(self, m: mujoco.MjModel, occ: Occupant, refs: References | None = None):
        self.m = m
        self.occ = occ
        self.layout = Layout.of(m, occ)
        self.refs = refs
        self.muscles = dict(muscle_elements(occ))
        self._jr = np.zeros((len(self.layout.elements) + 1, 3, m.nv))
        self._act_dot = np.zeros(m.na)

    def set_references(self, d: mujoco.MjData) -> References:
        """Take the elastic equilibrium from the state in d."""
        self.refs = References.of(self.m, d, self.layout)
        return self.refs

    # -- the laws ------------------------------------------------------------------------------
    def _muscle(self, js, name, rate, act, key="muscle") -> tuple[float, float]:
        """Maxwell element on a quantity: its force (the state) and dissipation rate; stores
        the force rate for act_dyn. (0, 0) where the element is inactive."""
        muscle = self.muscles.get(name)
        if muscle is None:
            return 0.0, 0.0
        idx = self.layout.muscles.index(name)
        force = float(act[self.layout.act_muscle + idx])
        if name == "neck_length":
            force = min(force, 0.0)
            fdot = laws.pull_only_rate(force, laws.maxwell_rate(force, muscle.k, muscle.c, rate))
        else:
            fdot = laws.maxwell_rate(force, muscle.k, muscle.c, rate)
        self._act_dot[idx] = fdot
        js.moments[key] = force
        # A torso joint carries two elements (bending and twist): their energies add.
        js.energy["maxwell"] = js.energy.get("maxwell", 0.0) + laws.maxwell_energy(force, muscle.k)
        return force, laws.maxwell_dissipation(force, muscle.c)

    @staticmethod
    def _bending(js, j: Joint, r, th, rdot, gr, gth):
        ms, fp, md, v = laws.bending_stop(r.value, th.value, rdot, j.stop_front, j.stop_back,
                                          j.stop_side, j.stop_bending_k, j.stop_bending_c, j.ramp)
        js.moments["stop"] = ms + md
        js.energy["stop"] = v
        return ms * (gr - fp * gth) + md * gr, -md * rdot

    @staticmethod
    def _twist_stop(js, j: Joint, psi, psidot):
        ms, md, v = laws.twist_stop(psi, psidot, j.stop_twist, j.stop_twist_k, j.stop_twist_c,
                                    j.ramp)
        js.moments["twist_stop"] = ms + md
        js.energy["twist_stop"] = v
        return ms + md, -md * psidot

    @staticmethod
    def _elastic(js, key, k, c, x, xdot):
        ms, v = laws.spring(k, x)
        md = laws.damper(c, xdot)
        js.moments[key] = ms + md
        js.energy[key] = v
        return ms + md, -md * xdot

    def evaluate(self, d: mujoco.MjData) -> Evaluation:
        """All laws at the state in d (needs positions computed: mj_kinematics or later)."""
        if self.refs is None:
            raise RuntimeError("elastic references are not set: call set_references first")
        m, lay, occ, refs = self.m, self.layout, self.occ, self.refs
        bodies = lay.elements + [lay.head]
        for k, b in enumerate(bodies):
            mujoco.mj_jacBody(m, d, None, self._jr[k], b)
        omega = self._jr @ d.qvel
        axes = [kin.bowman_axes(d.xmat[b]) for b in bodies]
        qfrc = np.zeros(m.nv)
        self._act_dot[:] = 0.0
        act = d.act
        power = 0.0
        joints = []

        for i, j in enumerate(occ.joints):
            a, b = kin.neutral_axes(axes[i], lay.neutral[i]), axes[i + 1]
            ea, eb = occ.elements[i], occ.elements[i + 1]
            w_rel = omega[i] - omega[i + 1]
            r = kin.apex_torso(kin.bending(a, b), a[2], w_rel)
            th = kin.heading(a, b, ea.offset, ea.length, eb.offset)
            psi = kin.twist(a, b)
            s = kin.apex_torso(kin.elastic_bending(a, b, refs.w0[i]), a[2], w_rel)
            rdot, psidot, sdot = r.rate(w_rel, kin._Z3), psi.rate(w_rel, kin._Z3), s.rate(w_rel, kin._Z3)
            js = JointState(f"joint{i + 1}", {"R": r.value, "Theta": th.value, "psi": psi.value,
                                              "S": s.value}, {"R": rdot, "psi": psidot, "S": sdot})
            tau, p1 = self._bending(js, j, r, th, rdot, r.g, th.g)
            mt, p2 = self._twist_stop(js, j, psi.value, psidot)
            tau = tau + mt * psi.g
            me, p3 = self._elastic(js, "elastic", j.elastic_bending_k, j.elastic_bending_c,
                                   s.value, sdot)
            tau = tau + me * s.g
            mw, p4 = self._elastic(js, "elastic_twist", j.elastic_twist_k, j.elastic_twist_c,
                                   psi.value - refs.psi0[i], psidot)
            tau = tau + mw * psi.g
            fb, p5 = self._muscle(js, f"joint{i + 1}_bending", rdot, act)
            ft, p6 = self._muscle(js, f"joint{i + 1}_twist", psidot, act, key="muscle_twist")
            tau = tau + fb * r.g + ft * psi.g
            qfrc += (self._jr[i] - self._jr[i + 1]).T @ tau
            power += p1 + p2 + p3 + p4 + p5 + p6
            joints.append(js)

        h, c1 = axes[-1], axes[0]
        s_vec, s_dot = lay.neck(d)
        w_rel = omega[-1] - omega[0]
        tau = np.zeros(3)
        fs = np.zeros(3)

        def add(q: kin.Quantity, moment: float):
            nonlocal tau, fs
            tau = tau + moment * q.g
            fs = fs + moment * q.gs

        def bending_joint(name, block: Joint, r, th, sn) -> float:
            """N-T or N-H: stop cone on (R, Theta), elastic on S, muscle on R; its power."""
            rdot, sdot_ = r.rate(w_rel, s_dot), sn.rate(w_rel, s_dot)
            js = JointState(name, {"R": r.value, "Theta": th.value, "S": sn.value},
                            {"R": rdot, "Theta": th.rate(w_rel, s_dot), "S": sdot_})
            ms, fp, md, v = laws.bending_stop(r.value, th.value, rdot, block.stop_front,
                                              block.stop_back, block.stop_side,
                                              block.stop_bending_k, block.stop_bending_c,
                                              block.ramp)
            js.moments["stop"], js.energy["stop"] = ms + md, v
            add(r, ms + md)
            add(th, -ms * fp)
            me, p_el = self._elastic(js, "elastic", block.elastic_bending_k,
                                     block.elastic_bending_c, sn.value, sdot_)
            add(sn, me)
            f, p_mu = self._muscle(js, f"{name}_bending", rdot, act)
            add(r, f)
            joints.append(js)
            return -md * rdot + p_el + p_mu

        # N-T: R, Theta from the neck vector; elastic on S.
        # (kin.apex_*: an angle at its apex takes the gradient of its rate just after it)
        power += bending_joint("nt", occ.nt, kin.apex_neck(kin.nt_bending(s_vec), s_vec, s_dot),
                               kin.nt_heading(s_vec),
                               kin.apex_neck(kin.nt_elastic(s_vec, refs.s0), s_vec, s_dot))
        # N-H: R', Theta' of the neck seen from the head; elastic on S'.
        c0_h = kin.nh_elastic_axis(h, refs.c0)  # the p of S'
        power += bending_joint(
            "nh", occ.nh,
            kin.apex_head(kin.nh_bending(h, c1, s_vec), -h[2], c1, s_vec, w_rel, s_dot),
            kin.nh_heading(h, c1, s_vec),
            kin.apex_head(kin.nh_elastic(h, c1, s_vec, refs.c0), c0_h, c1, s_vec, w_rel, s_dot))

        # H-T: head twist relative to the chest.
        psi = kin.head_twist(h, c1)
        psidot = psi.rate(w_rel, s_dot)
        js = JointState("ht", {"psi": psi.value}, {"psi": psidot})
        mt, p = self._twist_stop(js, occ.ht, psi.value, psidot)
        add(psi, mt)
        power += p
        mw, p = self._elastic(js, "elastic_twist", occ.ht.elastic_twist_k, occ.ht.elastic_twist_c,
                              psi.value - refs.psih0, psidot)
        add(psi, mw)
        power += p
        f, p = self._muscle(js, "ht_twist", psidot, act)
        add(psi, f)
        power += p
        joints.append(js)

        # Neck length: Kelvin element and the pull-only muscle.
        ln = kin.neck_length(s_vec)
        ldot = ln.rate(w_rel, s_dot)
        js = JointState("length", {"l": ln.value}, {"l": ldot})
        mk, p = self._elastic(js, "kelvin", occ.neck.k, occ.neck.c, ln.value - occ.neck.l_eq, ldot)
        add(ln, mk)
        power += p
        f, p = self._muscle(js, "neck_length", ldot, act)
        add(ln, f)
        power += p
        joints.append(js)

        qfrc += (self._jr[-1] - self._jr[0]).T @ tau
        qfrc[lay.slide_dof:lay.slide_dof + 3] += fs
        nm = len(lay.muscles)
        maxwell = {name: float(act[lay.act_muscle + k]) for k, name in enumerate(lay.muscles)}
        return Evaluation(joints, qfrc, self._act_dot[:nm].copy(), power, maxwell)

    # -- MuJoCo hooks --------------------------------------------------------------------------
    def passive(self, m: mujoco.MjModel, d: mujoco.MjData) -> None:
        ev = self.evaluate(d)
        d.qfrc_passive[:] += ev.qfrc
        self._rates = np.append(ev.act_dot, ev.dissipation_rate)

    def act_dyn(self, m: mujoco.MjModel, d: mujoco.MjData, actuator: int) -> float:
        # Actuators are the muscles in order, then the dissipation accumulator.
        return float(self._rates[actuator])

    @contextlib.contextmanager
    def install(self):
        """Hook the laws into MuJoCo's global callbacks for the duration of the block."""
        old_passive, old_dyn = mujoco.get_mjcb_passive(), mujoco.get_mjcb_act_dyn()
        mujoco.set_mjcb_passive(self.passive)
        mujoco.set_mjcb_act_dyn(self.act_dyn)
        try:
            yield self
        finally:
            mujoco.set_mjcb_passive(old_passive)
            mujoco.set_mjcb_act_dyn(old_dyn)
