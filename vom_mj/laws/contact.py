"""Ellipsoid-plane contact (the occupant against the interior, ATB/CVS and MADYMO style): the
pair's geometry and law (`ContactPair`), the law as pure functions (one per equation), and the
Python reference force path (`ContactLaws`), mirrored line by line by the C plugin `vom.contact`
(plugins/contact/; config written by vom_mj.model.contact).

Why penalty forces in a passive force and not MuJoCo's contacts: the vehicle's motion is imposed
exactly by vom.forcing, which is exact only with no active constraint (d.nefc == 0), and MuJoCo's
soft contact is a constraint whose "direct stiffness" solref = (-k, -b) is an acceleration-level
reference, not a force law. Measured (MuJoCo 4.0.1, sphere on a slide pressed into a plane by a
constant force, settled, solimp default): solref = (-1e4, -200) and m = 1 kg give
F / (k x) = 9.11 at F = 10 N and 15.5 at 100 N; with m = 10 kg, 89.8 and 91.1 (it is
k x m_eff d(x) / (1 - d(x)), d the solimp impedance), and nefc = 4. So F = k x cannot be
expressed; here the force is exactly the law's, in N against m, and nefc stays 0.

Geometry (world frame, SI). Ellipsoid: centre c, rotation E (columns its axes), semi-axes A =
diag(a, b, c), fixed to one body. Plane: point p, unit outward normal n, in-plane axes u, v = n x u
with half extents eu, ev (inf: unbounded), fixed to another body (or the world); it pushes the
ellipsoid along +n. With M = E A^2 E':

    x = c - M n / sqrt(n' M n)           deepest point (support point in direction -n)
    delta = max(0, (p - x) . n)           depth; force only while x lies in the rectangle
                                          |(x - p).u| <= eu, |(x - p).v| <= ev (hard edges)
    delta_dot = n . (v_P(x) - v_E(x))     the two bodies' material velocities at x
    v_t = (I - n n')(v_E(x) - v_P(x))     slip of the ellipsoid on the plane

Law (per pair): loading f(delta) = k1 delta + k2 delta^2 + k3 delta^3 with potential
V = k1 delta^2/2 + k2 delta^3/3 + k3 delta^4/4; optional hysteresis (set fraction s in (0, 1),
unloading exponent q >= the degree of f): from the largest depth reached dm, with dp = s dm,
f_u(delta) = f(dm) ((delta - dp)/(dm - dp))^q on (dp, dm), 0 below dp. Normal force
F_n = max(0, F_el + c r delta_dot) while delta > dp, r = min(1, delta / ramp) (the
damping ramp, 0: r = 1); friction F_t = -mu F_n v_t / sqrt(|v_t|^2 + v0^2)
(regularized Coulomb). F = F_n n + F_t acts on the ellipsoid at x, -F on the plane body at x:
Q = (J_E(x) - J_P(x))' F. With delta_dot as above, Q = -dV/dq exactly when c = mu = 0.

Hysteresis state: dm per pair, held constant within a step and updated after it to
max(dm, delta(end state)) (the plugin's `advance`, ContactLaws.advance here). Within a step the
force is f(delta) above the held dm and f_u below: continuous in the state, with a kink in its
slope at delta = dm (RK4 loses order in the step that crosses it); mjd_transitionFD
differentiates with dm frozen (the update belongs to the step, not to the derivative), and a
peak between two step ends is seen only as deep as the deeper of them. Energy: the stored energy
E_el(delta; dm) is the integral of f_u from dp = s dm up to delta <= dm, and beyond the held dm
E_u(dm; dm) + V(delta) - V(dm), so dE_el/d delta = F_el everywhere (no kink in the energy,
which RK4 would pay for at every turning point); within a step the dissipated power is
D' = (F_n - F_el) delta_dot - F_t . v_t (damping, friction), and when `advance` raises dm it adds
the hysteresis loss E_el(delta; dm_old) - E_el(delta; delta) to D (`hysteresis_loss`). So
T + U_gravity + E_el + D is conserved up to RK4's error, and exactly through the update.
"""

from __future__ import annotations

import contextlib
import math
from dataclasses import dataclass, field

import mujoco
import numpy as np

# ---------------------------------------------------------------------------------------------
# The pair: geometry and law, validated (SI)


def _vector(name: str, value, n: int) -> tuple[float, ...]:
    try:
        out = tuple(float(x) for x in value)
    except (TypeError, ValueError):
        raise ValueError(f"contact pair: {name} = {value!r}: {n} numbers are required") from None
    if len(out) != n:
        raise ValueError(f"contact pair: {name} = {value!r}: {n} numbers are required")
    return out


@dataclass(frozen=True)
class ContactPair:
    """One ellipsoid on `ellipsoid_body` against one rectangle of a plane on `plane_body`
    ("world" for the fixed interior). Lengths m, stiffness N/m, N/m^2, N/m^3, damping N s/m,
    friction coefficient mu, slip velocity v0 m/s. center/quat: the ellipsoid's frame in its body
    (quat w x y z); point/normal/axis: the plane in its body (normal: outward, made unit; axis:
    the in-plane u direction, made orthogonal to the normal); extent: half extents along u and
    v = n x u (math.inf: unbounded). set_fraction s (0: no hysteresis) and unload_exponent q:
    the unloading curve (module docstring); damping_ramp (m): the depth over which the damping
    grows from 0 (0: full damping at first touch)."""

    name: str
    ellipsoid_body: str
    plane_body: str
    semi_axes: tuple[float, float, float]
    stiffness: tuple[float, float, float]
    center: tuple[float, float, float] = (0.0, 0.0, 0.0)
    quat: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    point: tuple[float, float, float] = (0.0, 0.0, 0.0)
    normal: tuple[float, float, float] = (0.0, 0.0, 1.0)
    axis: tuple[float, float, float] = (1.0, 0.0, 0.0)
    extent: tuple[float, float] = (math.inf, math.inf)
    damping: float = 0.0
    friction: float = 0.0
    slip_velocity: float = 1e-3
    set_fraction: float = 0.0
    unload_exponent: float = 3.0
    damping_ramp: float = 0.0

    def __post_init__(self):
        set_ = object.__setattr__
        for key in ("name", "ellipsoid_body", "plane_body"):
            value = getattr(self, key)
            if not isinstance(value, str) or not value or any(ch.isspace() for ch in value):
                raise ValueError(f"contact pair: {key} = {value!r}: a name without spaces is "
                                 "required")
        for key, n in (("semi_axes", 3), ("stiffness", 3), ("center", 3), ("quat", 4),
                       ("point", 3), ("normal", 3), ("axis", 3), ("extent", 2)):
            set_(self, key, _vector(f"{self.name}.{key}", getattr(self, key), n))
        for key in ("damping", "friction", "slip_velocity", "set_fraction", "unload_exponent",
                    "damping_ramp"):
            set_(self, key, float(getattr(self, key)))
        where = f"contact pair {self.name}"

        def need(ok, key, allowed):
            if not ok:
                raise ValueError(f"{where}: {key} = {getattr(self, key)!r}: {allowed}")

        for key in ("semi_axes", "stiffness", "center", "quat", "point", "normal", "axis"):
            need(all(math.isfinite(x) for x in getattr(self, key)), key, "values must be finite")
        need(all(a > 0 for a in self.semi_axes), "semi_axes", "each must be > 0 m")
        k1, k2, k3 = self.stiffness
        need(min(self.stiffness) >= 0 and k1 + k2 + k3 > 0, "stiffness",
             "k1, k2, k3 must be >= 0 (N/m, N/m^2, N/m^3), not all 0")
        need(np.linalg.norm(self.quat) > 1e-12, "quat", "a non-zero quaternion is required")
        n = np.asarray(self.normal)
        need(np.linalg.norm(n) > 1e-12, "normal", "a non-zero vector is required")
        n = n / np.linalg.norm(n)
        u = np.asarray(self.axis) - np.dot(self.axis, n) * n
        need(np.linalg.norm(u) > 1e-9 * max(1.0, np.linalg.norm(self.axis)), "axis",
             "a vector not parallel to the normal is required")
        need(all(e > 0 for e in self.extent) and not any(math.isnan(e) for e in self.extent),
             "extent", "each half extent must be > 0 m (math.inf: unbounded)")
        need(math.isfinite(self.damping) and self.damping >= 0, "damping", "must be >= 0 N s/m")
        need(math.isfinite(self.damping_ramp) and self.damping_ramp >= 0, "damping_ramp",
             "must be >= 0 m (0: full damping from first touch)")
        need(math.isfinite(self.friction) and self.friction >= 0, "friction", "mu must be >= 0")
        need(math.isfinite(self.slip_velocity) and self.slip_velocity > 0, "slip_velocity",
             "must be > 0 m/s")
        need(math.isfinite(self.set_fraction) and 0 <= self.set_fraction < 1, "set_fraction",
             "allowed range is [0, 1) (0: no hysteresis)")
        degree = max(i + 1 for i, k in enumerate(self.stiffness) if k > 0)
        need(math.isfinite(self.unload_exponent) and self.unload_exponent >= degree,
             "unload_exponent", f"must be >= {degree}, the degree of the loading law (else the "
             "unloading curve rises above it)")

    def frames(self):
        """(E, n, u, v) in the bodies' frames: the ellipsoid's rotation, the unit normal and the
        orthonormal in-plane axes."""
        e = np.zeros(9)
        q = np.asarray(self.quat) / np.linalg.norm(self.quat)
        mujoco.mju_quat2Mat(e, q)
        n = np.asarray(self.normal) / np.linalg.norm(self.normal)
        u = np.asarray(self.axis) - np.dot(self.axis, n) * n
        u = u / np.linalg.norm(u)
        return e.reshape(3, 3), n, u, np.cross(n, u)


# ---------------------------------------------------------------------------------------------
# The law: one function per equation (SI)


def support_point(center, rot, axes, n) -> np.ndarray:
    """Deepest point of an ellipsoid below a plane of normal n: x = c - M n / sqrt(n' M n),
    M = E A^2 E' (E: rotation, A = diag(axes))."""
    w = rot.T @ n
    mw = rot @ (np.square(axes) * w)
    return np.asarray(center) - mw / math.sqrt(float(np.dot(w, np.square(axes) * w)))


def depth(point, normal, x) -> float:
    """delta = max(0, (p - x) . n)."""
    return max(0.0, float(np.dot(np.asarray(point) - x, normal)))


def inside(point, u, v, extent, x) -> bool:
    """Whether x lies over the plane's rectangle: |(x - p).u| <= eu and |(x - p).v| <= ev."""
    r = np.asarray(x) - point
    return abs(float(np.dot(r, u))) <= extent[0] and abs(float(np.dot(r, v))) <= extent[1]


def loading_force(k, delta: float) -> float:
    """f(delta) = k1 delta + k2 delta^2 + k3 delta^3 (N)."""
    return delta * (k[0] + delta * (k[1] + delta * k[2]))


def loading_potential(k, delta: float) -> float:
    """V(delta) = k1 delta^2/2 + k2 delta^3/3 + k3 delta^4/4 (J)."""
    return delta * delta * (k[0] / 2 + delta * (k[1] / 3 + delta * k[2] / 4))


def elastic_force(k, s: float, q: float, delta: float, dmax: float) -> float:
    """F_el: f(delta) on loading (delta >= dm = max(dmax, delta)) or without hysteresis (s = 0);
    else f(dm) ((delta - dp)/(dm - dp))^q for delta > dp = s dm, 0 below."""
    dm = max(dmax, delta)
    if s == 0.0 or delta >= dm:
        return loading_force(k, delta)
    dp = s * dm
    if delta <= dp:
        return 0.0
    return loading_force(k, dm) * ((delta - dp) / (dm - dp)) ** q


def unloading_energy(k, s: float, q: float, delta: float, dm: float) -> float:
    """The integral of f_u from dp = s dm to delta <= dm:
    f(dm) (dm - dp) / (q + 1) ((delta - dp)/(dm - dp))^(q + 1) (J; 0 below dp)."""
    dp = s * dm
    if delta <= dp or dm <= 0.0:
        return 0.0
    return loading_force(k, dm) * (dm - dp) / (q + 1) * ((delta - dp) / (dm - dp)) ** (q + 1)


def elastic_energy(k, s: float, q: float, delta: float, dmax: float) -> float:
    """E_el with dmax held: V(delta) without hysteresis; the unloading integral below dmax;
    above it E_u(dmax; dmax) + V(delta) - V(dmax) (loading beyond the held depth is stored along
    f until the step ends), so that dE_el/d delta = F_el everywhere (J)."""
    if s == 0.0:
        return loading_potential(k, delta)
    if delta <= dmax:
        return unloading_energy(k, s, q, delta, dmax)
    return (unloading_energy(k, s, q, dmax, dmax) + loading_potential(k, delta)
            - loading_potential(k, dmax))


def hysteresis_loss(k, s: float, q: float, dmax: float, delta: float) -> float:
    """Energy dissipated when the held largest depth rises from dmax to delta at a step's end:
    E_el(delta; dmax) - E_el(delta; delta) = int_dmax^delta f - (Phi(delta) - Phi(dmax)),
    Phi(x) = f(x) (1 - s) x / (q + 1) (J; 0 unless s > 0 and delta > dmax)."""
    if s == 0.0 or delta <= dmax:
        return 0.0
    return elastic_energy(k, s, q, delta, dmax) - unloading_energy(k, s, q, delta, delta)


def normal_force(elastic: float, c: float, rate: float, delta: float = 0.0,
                 ramp: float = 0.0) -> float:
    """F_n = max(0, F_el + c r delta_dot), r = min(1, delta / ramp) (1 when ramp = 0): the plane
    pushes, never pulls. The ramp (m) makes the damping grow from zero at first touch, as
    Bowman's stop damping does over its ramp, so the force is continuous at a contact's onset
    (a force that jumps to c delta_dot at touch costs RK4 an O(h) error per impact)."""
    scale = delta / ramp if 0.0 < ramp and delta < ramp else 1.0
    return max(0.0, elastic + c * scale * rate)


def friction_force(mu: float, fn: float, slip, v0: float) -> np.ndarray:
    """F_t = -mu F_n v_t / sqrt(|v_t|^2 + v0^2) (regularized Coulomb, on the ellipsoid)."""
    slip = np.asarray(slip, dtype=float)
    return -mu * fn / math.sqrt(float(np.dot(slip, slip)) + v0 * v0) * slip


# ---------------------------------------------------------------------------------------------
# The reference path


@dataclass
class PairState:
    """One pair at one state (world frame, SI): depth, its rate, the contact point and normal,
    normal force (N), friction force (N, on the ellipsoid), slip, stored energy, dissipated
    power (W) and the mechanical power of the contact on the system (W)."""

    name: str
    depth: float = 0.0
    depth_rate: float = 0.0
    point: np.ndarray = field(default_factory=lambda: np.zeros(3))
    normal: np.ndarray = field(default_factory=lambda: np.zeros(3))
    normal_force: float = 0.0
    friction: np.ndarray = field(default_factory=lambda: np.zeros(3))
    slip: np.ndarray = field(default_factory=lambda: np.zeros(3))
    energy: float = 0.0
    dissipation: float = 0.0
    power: float = 0.0


@dataclass
class ContactEvaluation:
    pairs: list[PairState]
    qfrc: np.ndarray
    dissipation_rate: float   # W, all pairs
    energy: float             # J, stored elastic energy of all pairs


class ContactLaws:
    """The contact laws of a list of ContactPair on one compiled model (Python reference).
    Its dissipated energy is the act of actuator `contact_dissipation` (a `user`-dynamics
    actuator, vom_mj.model.contact.add_contacts(..., forces="reference")); dmax (per pair) is the
    hysteresis state: call advance(d) after every mj_step."""

    ACTUATOR = "contact_dissipation"

    def __init__(self, m: mujoco.MjModel, pairs):
        self.m = m
        self.pairs = list(pairs)
        self.bodies = []
        for pair in self.pairs:
            ids = []
            for key in ("ellipsoid_body", "plane_body"):
                name = getattr(pair, key)
                bid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name)
                if bid < 0:
                    raise ValueError(f"contact pair {pair.name}: {key} = {name!r}: no such body")
                ids.append(bid)
            self.bodies.append(tuple(ids))
        self.frames = [pair.frames() for pair in self.pairs]
        self.dmax = np.zeros(len(self.pairs))
        self.actuator = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, self.ACTUATOR)
        self._jac = np.zeros((2, 3, m.nv))
        self._rate = 0.0

    def _geometry(self, d, i):
        pair, (be, bp), (e, n, u, v) = self.pairs[i], self.bodies[i], self.frames[i]
        re, rp = d.xmat[be].reshape(3, 3), d.xmat[bp].reshape(3, 3)
        center = d.xpos[be] + re @ np.asarray(pair.center)
        nw, uw, vw = rp @ n, rp @ u, rp @ v
        x = support_point(center, re @ e, np.asarray(pair.semi_axes), nw)
        p = d.xpos[bp] + rp @ np.asarray(pair.point)
        return p, nw, uw, vw, x

    def depths(self, d: mujoco.MjData) -> np.ndarray:
        """Each pair's depth at the positions in d (0 outside its rectangle)."""
        out = np.zeros(len(self.pairs))
        for i, pair in enumerate(self.pairs):
            p, n, u, v, x = self._geometry(d, i)
            if inside(p, u, v, pair.extent, x):
                out[i] = depth(p, n, x)
        return out

    def evaluate(self, d: mujoco.MjData, dmax=None) -> ContactEvaluation:
        """Every pair at the state in d (positions computed: mj_kinematics or later), with the
        largest depths dmax (default: self.dmax)."""
        m = self.m
        dmax = self.dmax if dmax is None else np.asarray(dmax, dtype=float)
        qfrc = np.zeros(m.nv)
        states = []
        for i, pair in enumerate(self.pairs):
            p, n, u, v, x = self._geometry(d, i)
            st = PairState(pair.name, point=x, normal=n)
            states.append(st)
            delta = depth(p, n, x)
            if delta <= 0.0 or not inside(p, u, v, pair.extent, x):
                continue
            s, q = pair.set_fraction, pair.unload_exponent
            dm = max(dmax[i], delta)
            if s > 0.0 and delta <= s * dm:
                st.depth = delta
                continue
            for k, b in enumerate(self.bodies[i]):
                mujoco.mj_jac(m, d, self._jac[k], None, x, b)
            rel = (self._jac[0] - self._jac[1]) @ d.qvel      # v_E(x) - v_P(x)
            rate = -float(np.dot(rel, n))
            slip = rel - np.dot(rel, n) * n
            el = elastic_force(pair.stiffness, s, q, delta, dmax[i])
            fn = normal_force(el, pair.damping, rate, delta, pair.damping_ramp)
            ft = friction_force(pair.friction, fn, slip, pair.slip_velocity)
            force = fn * n + ft
            qfrc += (self._jac[0] - self._jac[1]).T @ force
            st.depth, st.depth_rate, st.slip = delta, rate, slip
            st.normal_force, st.friction = fn, ft
            st.energy = elastic_energy(pair.stiffness, s, q, delta, dmax[i])
            st.power = -fn * rate + float(np.dot(ft, slip))
            st.dissipation = (fn - el) * rate - float(np.dot(ft, slip))
        return ContactEvaluation(states, qfrc, sum(st.dissipation for st in states),
                                 sum(st.energy for st in states))

    def advance(self, d: mujoco.MjData) -> float:
        """After a step: dmax = max(dmax, depth at the new positions) (recomputes kinematics),
        and the hysteresis loss of that rise added to the dissipation act. Returns the loss."""
        if not any(pair.set_fraction > 0.0 for pair in self.pairs):
            return 0.0
        mujoco.mj_kinematics(self.m, d)
        loss = 0.0
        for i, delta in enumerate(self.depths(d)):
            pair = self.pairs[i]
            if pair.set_fraction > 0.0 and delta > self.dmax[i]:
                loss += hysteresis_loss(pair.stiffness, pair.set_fraction,
                                        pair.unload_exponent, self.dmax[i], delta)
                self.dmax[i] = delta
        if self.actuator >= 0:
            d.act[self.m.actuator_actadr[self.actuator]] += loss
        return loss

    # -- MuJoCo hooks --------------------------------------------------------------------------
    def passive(self, m: mujoco.MjModel, d: mujoco.MjData) -> None:
        ev = self.evaluate(d)
        d.qfrc_passive[:] += ev.qfrc
        self._rate = ev.dissipation_rate

    def act_dyn(self, m: mujoco.MjModel, d: mujoco.MjData, actuator: int) -> float:
        return self._rate if actuator == self.actuator else 0.0

    def install(self):
        """Hook these laws alone into MuJoCo's callbacks for the duration of a with block."""
        return install(self)


@contextlib.contextmanager
def install(contacts: ContactLaws, *others):
    """Hook the contact laws and other reference laws (the occupant's
    vom_mj.laws.reference.Laws) into MuJoCo together, for the duration of a with block:
    mjcb_passive runs each of `others`' passive, then the contacts'; mjcb_act_dyn answers the
    contacts' own actuator (contact_dissipation) from the contacts and every other actuator from
    the first of `others` (the occupant's Laws indexes its rates by actuator id, so its
    actuators must come first in the model: add_contacts after build_spec does that)."""
    first = others[0] if others else None

    def passive(m, d):
        for laws in others:
            laws.passive(m, d)
        contacts.passive(m, d)

    def act_dyn(m, d, actuator):
        if actuator == contacts.actuator or first is None:
            return contacts.act_dyn(m, d, actuator)
        return first.act_dyn(m, d, actuator)

    old_passive, old_dyn = mujoco.get_mjcb_passive(), mujoco.get_mjcb_act_dyn()
    mujoco.set_mjcb_passive(passive)
    mujoco.set_mjcb_act_dyn(act_dyn)
    try:
        yield contacts
    finally:
        mujoco.set_mjcb_passive(old_passive)
        mujoco.set_mjcb_act_dyn(old_dyn)
