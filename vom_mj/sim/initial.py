"""Initial conditions in Bowman's terms: building, constraining and checking a Posture.

vom_mj.sim.state holds the Posture (Euler angles, element 1's position, neck l, R, Theta, their
rates) and writes it into MuJoCo (`state.apply`). This module adds what the crash exercises
need before a run:

- `posture_from_spec`: a Posture from a scenario mapping in stated units (degrees by default);
- `neck_coordinates`: l, R, Theta and their rates from the neck vector s and its rate;
- `constrained_rates`: unknown initial rates solved from linear velocity constraints on body
  points (Jacobians of the model, so it holds for any posture), and `frontal_rates`, the §10.1
  case (x3dot = 0, head moving at v0 with no vertical speed: 10.1.15-10.1.16 in general form);
- `neck_r_range`: the §8.2 helper, the range of R(0) that keeps N-H inside its stop cone;
- `check_inside_stops`: reject a start outside any stop cone (torso, N-T, N-H, H-T twist).

Angles are radians and lengths metres unless a spec says otherwise.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass

import mujoco
import numpy as np

from ..laws import elements as laws
from ..laws import kinematics as kin
from ..laws.reference import Laws
from ..model import mjcf as model_stage
from ..occupant.parameters import Occupant
from ..occupant.units import unit_factor
from . import state as state_stage

_EULER = ("yaw", "pitch", "roll")
_NECK = ("l", "R", "Theta")
_AXES = ("x", "y", "z")


class InitialConditionError(ValueError):
    """Initial conditions that are malformed, inconsistent or outside a joint stop."""


# ---------------------------------------------------------------------------------------------
# Neck coordinates

def neck_coordinates(s, sdot=None, theta_hint: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """(l, R, Theta) and (ldot, Rdot, Thetadot) of a neck vector s (e_1, m) and its rate.

    Inverse of kinematics.neck_vector. At R = 0 Theta is arbitrary: it is taken along the
    horizontal part of sdot (so the rates reproduce sdot), else `theta_hint`."""
    s = np.asarray(s, dtype=float)
    sdot = np.zeros(3) if sdot is None else np.asarray(sdot, dtype=float)
    length = float(np.linalg.norm(s))
    if length <= 0:
        raise InitialConditionError("neck: the neck vector has zero length")
    rho = float(math.hypot(s[0], s[1]))
    r = math.atan2(rho, -s[2])
    if rho > 1e-12 * length:
        th = math.atan2(s[1], s[0])
        rates = np.linalg.solve(state_stage._neck_jacobian(length, r, th), sdot)
        return np.array([length, r, th]), rates
    horizontal = math.hypot(sdot[0], sdot[1])
    th = math.atan2(sdot[1], sdot[0]) if horizontal > 0 else theta_hint
    sign = 1.0 if s[2] < 0 else -1.0  # R = 0 (neck up) or R = pi
    return np.array([length, r, th]), np.array([-sign * sdot[2], sign * horizontal / length, 0.0])


# ---------------------------------------------------------------------------------------------
# Postures from scenario data

_SPEC_KEYS = {"angle_unit", "length_unit", "time_unit", "euler", "euler_rates", "position",
              "velocity", "neck", "neck_rates", "rest"}


def rest_requested(spec, where: str = "initial") -> bool:
    """The [initial] table's `rest` (default false): start at rest under gravity, the posture
    held still by solved neck compression and elastic references (vom_mj.sim.equilibrium);
    it needs every rate zero."""
    if not isinstance(spec, dict) or "rest" not in spec:
        return False
    value = spec["rest"]
    if not isinstance(value, bool):
        raise InitialConditionError(f"{where}.rest = {value!r}: allowed values are true, false")
    if value:
        for key in ("euler_rates", "velocity", "neck_rates"):
            if key in spec:
                raise InitialConditionError(f"{where}: rest = true starts every body at rest; "
                                            f"{key} cannot be given with it")
    return value


def _factor(unit: str, base: str, where: str) -> float:
    """The factor from a unit alone to `base`, angles strict (vom_mj.occupant.units.unit_factor: 'deg'
    for rad; a plain number or a length is refused for an angle)."""
    try:
        return unit_factor(unit, base)
    except Exception as exc:  # noqa: BLE001 (pint's parser raises many kinds on malformed text)
        raise InitialConditionError(f"{where} = {unit!r}: not a unit convertible to {base} ({exc})") from None


def _entry(value, where: str, unit: str, scale: float) -> float:
    """One number of a spec in SI: a number in the spec's unit (times `scale`), or text with
    its own unit converted to `unit` (angles strict: vom_mj.occupant.units.convert)."""
    from ..occupant.units import AngleUnitError, _kind, _show, convert, describe_unit

    if isinstance(value, bool) or not isinstance(value, (int, float, str)):
        raise InitialConditionError(f"{where} = {_show(value)}: a number is required, not "
                                    f"{_kind(value)}")
    if isinstance(value, str):
        if not unit:
            raise InitialConditionError(f"{where} = {value!r}: a number is required")
        try:
            out = convert(value, unit)
        except AngleUnitError as exc:
            raise InitialConditionError(f"{where} = {value!r}: {exc}") from None
        except Exception as exc:  # noqa: BLE001 (pint's parser raises many kinds on malformed text)
            raise InitialConditionError(f"{where} = {value!r}: cannot read as {unit} "
                                        f"({describe_unit(unit)}): {exc}") from None
    else:
        out = float(value) * scale
    if not math.isfinite(out):
        raise InitialConditionError(f"{where} = {_show(value)}: a finite value is required")
    return out


def _entries(value, where: str, n: int, unit: str, scale: float) -> np.ndarray:
    """n numbers of a spec in SI (see _entry)."""
    from ..occupant.units import _show

    if not isinstance(value, (list, tuple)) or len(value) != n:
        raise InitialConditionError(f"{where}: {n} finite numbers are required, got "
                                    f"{_show(value)}")
    for k, v in enumerate(value):
        if isinstance(v, float) and not math.isfinite(v):
            raise InitialConditionError(f"{where}: {n} finite numbers are required, got "
                                        f"{_show(value)} ({where}[{k}] = {v!r})")
    return np.array([_entry(v, f"{where}[{k}]", unit, scale) for k, v in enumerate(value)])


def body_names(occ: Occupant) -> list[str]:
    """Names of the Posture's rows: element1..n, then head."""
    return [f"element{i}" for i in range(1, occ.n + 1)] + ["head"]


def posture_from_spec(occ: Occupant, spec: dict, where: str = "initial") -> state_stage.Posture:
    """A Posture from a mapping (Bowman's conventions):

    angle_unit (default "deg"), length_unit ("m"), time_unit ("s"): the units of plain
    numbers; an entry may instead be text with its own unit ("4 in", "-25 deg", "30 deg/s"),
    angles strict (vom_mj.occupant.units.convert);
    euler / euler_rates: {body: [yaw, pitch, roll]} for body in element1..n, head (omitted
    bodies keep Posture.upright); position / velocity: [x1, y1, z1] of element 1's mass centre;
    neck / neck_rates: {"l": .., "R": .., "Theta": ..} (l in length_unit, angles in angle_unit;
    omitted: l = l_eq, R = Theta = 0); rest (true/false, see `rest_requested`: checked here,
    applied by the scenario's excitation).
    """
    if not isinstance(spec, dict):
        raise InitialConditionError(f"{where}: a mapping is required")
    unknown = sorted(set(spec) - _SPEC_KEYS)
    if unknown:
        raise InitialConditionError(f"{where}: unknown key(s) {', '.join(unknown)}; allowed: "
                                    f"{', '.join(sorted(_SPEC_KEYS))}")
    fa = _factor(spec.get("angle_unit", "deg"), "rad", f"{where}.angle_unit")
    fl = _factor(spec.get("length_unit", "m"), "m", f"{where}.length_unit")
    ft = _factor(spec.get("time_unit", "s"), "s", f"{where}.time_unit")
    rest_requested(spec, where)
    p = state_stage.Posture.upright(occ)
    names = body_names(occ)
    for key, target in (("euler", p.euler), ("euler_rates", p.euler_rates)):
        table = spec.get(key, {})
        if not isinstance(table, dict):
            raise InitialConditionError(f"{where}.{key}: a mapping body -> [yaw, pitch, roll]")
        for body, value in table.items():
            if body not in names:
                raise InitialConditionError(f"{where}.{key}.{body}: unknown body; allowed: "
                                            f"{', '.join(names)}")
            scale = fa if key == "euler" else fa / ft
            target[names.index(body)] = _entries(value, f"{where}.{key}.{body}", 3,
                                                 "rad" if key == "euler" else "rad/s", scale)
    if "position" in spec:
        p.position = _entries(spec["position"], f"{where}.position", 3, "m", fl)
    if "velocity" in spec:
        p.velocity = _entries(spec["velocity"], f"{where}.velocity", 3, "m/s", fl / ft)
    for key, target, rate in (("neck", p.neck, False), ("neck_rates", p.neck_rates, True)):
        table = spec.get(key, {})
        if not isinstance(table, dict):
            raise InitialConditionError(f"{where}.{key}: a mapping with keys l, R, Theta")
        for name, value in table.items():
            if name not in _NECK:
                raise InitialConditionError(f"{where}.{key}.{name}: unknown key; allowed: "
                                            f"{', '.join(_NECK)}")
            scale = (fl if name == "l" else fa) / (ft if rate else 1.0)
            unit = ("m" if name == "l" else "rad") + ("/s" if rate else "")
            target[_NECK.index(name)] = _entry(value, f"{where}.{key}.{name}", unit, scale)
    if not p.neck[0] > 0:
        shown = spec.get("neck", {}).get("l", p.neck[0])
        raise InitialConditionError(f"{where}.neck.l = {shown!r}: allowed range is > 0")
    return p


# ---------------------------------------------------------------------------------------------
# Velocity constraints

def _slot_ref(occ: Occupant, name: str, where: str):
    """(array attribute, index) of a Posture rate named 'velocity.x', 'element2.pitch',
    'head.yaw', 'neck.R'."""
    head, _, tail = name.partition(".")
    names = body_names(occ)
    if head == "velocity" and tail in _AXES:
        return "velocity", (_AXES.index(tail),)
    if head == "neck" and tail in _NECK:
        return "neck_rates", (_NECK.index(tail),)
    if head in names and tail in _EULER:
        return "euler_rates", (names.index(head), _EULER.index(tail))
    raise InitialConditionError(
        f"{where}: unknown rate {name!r}; allowed: velocity.x|y|z (element 1's mass centre), "
        f"<body>.yaw|pitch|roll with body in {', '.join(names)}, neck.l|R|Theta")


@dataclass(frozen=True)
class Point:
    """A point fixed in a body: `body` name and offset (Bowman body axes, m) from its mass
    centre, or a site name (offset ignored)."""

    body: str
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)


def _resolve_point(m: mujoco.MjModel, d: mujoco.MjData, point) -> tuple[np.ndarray, int]:
    """MuJoCo world position and body id of a point (positions must be computed)."""
    if isinstance(point, tuple) and not isinstance(point, Point):
        point = Point(point[0], tuple(point[1]))
    if isinstance(point, str):
        point = Point(point)
    bid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, point.body)
    if bid >= 0:
        rot = d.xmat[bid].reshape(3, 3)
        return d.xipos[bid] + rot @ (kin.C @ np.asarray(point.offset, dtype=float)), bid
    sid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, point.body)
    if sid >= 0:
        return d.site_xpos[sid].copy(), int(m.site_bodyid[sid])
    raise InitialConditionError(f"point {point.body!r}: no such body or site in the model")


def point_position(m: mujoco.MjModel, d: mujoco.MjData, point) -> np.ndarray:
    """Bowman inertial position (m) of a point (see point_jacobian)."""
    return kin.C @ _resolve_point(m, d, point)[0]


def point_jacobian(m: mujoco.MjModel, d: mujoco.MjData, point) -> np.ndarray:
    """Translational Jacobian (3, nv) of a point, rows in Bowman inertial axes (x, y, z down).

    point: a body name (its mass centre), a site name, a Point, or (body, offset)."""
    pos, bid = _resolve_point(m, d, point)
    jp = np.zeros((3, m.nv))
    mujoco.mj_jac(m, d, jp, None, pos, bid)
    return kin.C @ jp


def posture_from_state(m: mujoco.MjModel, d: mujoco.MjData, occ: Occupant,
                       like: state_stage.Posture | None = None) -> state_stage.Posture:
    """The Posture of a MuJoCo state (inverse of state.apply): inertial Euler angles and their
    rates from every body's orientation and angular velocity, element 1's position and
    velocity, neck l, R, Theta and rates. `like` supplies the Theta branch at R = 0."""
    from ..laws.reference import Layout

    mujoco.mj_kinematics(m, d)
    mujoco.mj_comPos(m, d)
    lay = Layout.of(m, occ)
    bodies = lay.elements + [lay.head]
    jp = np.zeros((3, m.nv))
    jr = np.zeros((3, m.nv))
    euler = np.zeros((len(bodies), 3))
    rates = np.zeros((len(bodies), 3))
    for k, b in enumerate(bodies):
        mujoco.mj_jacBody(m, d, jp, jr, b)
        a = kin.bowman_matrix(d.xmat[b])
        euler[k] = kin.euler_from_matrix(a)
        if like is not None and np.allclose(kin.matrix_from_euler(*like.euler[k]), a,
                                            atol=1e-12):
            euler[k] = like.euler[k]  # keep the caller's branch of equal angles
        w_body = a @ (kin.C @ (jr @ d.qvel))
        basis = np.column_stack([kin.euler_rates_to_omega(euler[k], e) for e in np.eye(3)])
        rates[k] = np.linalg.solve(basis, w_body)
        if k == 0:
            position = kin.C @ d.xpos[b]
            velocity = kin.C @ (jp @ d.qvel)
    s, sdot = lay.neck(d)
    hint = float(like.neck[2]) if like is not None else 0.0
    neck, neck_rates = neck_coordinates(s, sdot, theta_hint=hint)
    return state_stage.Posture(euler=euler, euler_rates=rates, position=position,
                               velocity=velocity, neck=neck, neck_rates=neck_rates)


def constrained_rates(occ: Occupant, posture: state_stage.Posture, unknowns, constraints,
                      root: int = 1, where: str = "initial") -> state_stage.Posture:
    """Solve unknown initial rates of `posture` from velocity constraints on body points.

    unknowns: list of rate names (see below) or lists of names that share one value (e.g. all
    torso pitch rates equal). Names: velocity.x|y|z (element 1's mass centre, m/s),
    <body>.yaw|pitch|roll (Euler-angle rates, rad/s), neck.l|R|Theta.
    constraints: list of (point, component, value): the Bowman-inertial velocity component
    ("x", "y" or "z") of a point (see point_jacobian) equals value (m/s).
    The other rates keep their values in `posture`. Point velocities are linear in the rates
    (state.apply solves with the body Jacobians), so one linear solve is exact for any posture.
    """
    groups = [[u] if isinstance(u, str) else list(u) for u in unknowns]
    if len(groups) != len(constraints):
        raise InitialConditionError(f"{where}: {len(groups)} unknowns but {len(constraints)} "
                                    "constraints; give as many of each")
    refs = [[_slot_ref(occ, n, where) for n in g] for g in groups]
    m = model_stage.kinematic_model(occ, root=root)
    d = mujoco.MjData(m)
    rows = []
    for k, (pt, comp, _) in enumerate(constraints):
        if comp not in _AXES:
            raise InitialConditionError(f"{where}: constraint {k}: component {comp!r}; allowed: "
                                        "x, y, z")
        rows.append(_AXES.index(comp))

    def velocities(p):
        state_stage.apply(m, d, occ, p)
        mujoco.mj_comPos(m, d)
        return np.array([(point_jacobian(m, d, pt) @ d.qvel)[rows[k]]
                         for k, (pt, _, _) in enumerate(constraints)])

    def with_values(values):
        p = copy.deepcopy(posture)
        for attr in ("velocity", "euler_rates", "neck_rates"):
            setattr(p, attr, np.array(getattr(p, attr), dtype=float))
        for g, v in zip(refs, values):
            for attr, index in g:
                getattr(p, attr)[index] = v
        return p

    zero = np.zeros(len(groups))
    base = velocities(with_values(zero))
    a = np.column_stack([velocities(with_values(np.eye(len(groups))[k])) - base
                         for k in range(len(groups))])
    target = np.array([float(v) for _, _, v in constraints])
    if np.linalg.matrix_rank(a) < len(groups):
        raise InitialConditionError(f"{where}: the velocity constraints do not determine the "
                                    f"unknowns {groups} (singular system)")
    return with_values(np.linalg.solve(a, target - base))


def frontal_rates(occ: Occupant, posture: state_stage.Posture, v0: float, pitch_rate: float,
                  stopped: str = "element3") -> state_stage.Posture:
    """§10.1 initial rates: every torso element pitches at `pitch_rate` (rad/s), the head does
    not rotate, z1dot = 0; x1dot from x_dot of `stopped` = 0 (10.1.15), ldot and Rdot so the head
    mass centre moves at (v0, ., 0) (10.1.16). Other rates are taken from `posture`."""
    p = copy.deepcopy(posture)
    p.euler_rates = np.array(p.euler_rates, dtype=float)
    p.velocity = np.array(p.velocity, dtype=float)
    p.euler_rates[:occ.n, 1] = pitch_rate
    p.euler_rates[occ.n] = 0.0
    p.velocity[2] = 0.0
    return constrained_rates(occ, p, ["velocity.x", "neck.l", "neck.R"],
                             [(stopped, "x", 0.0), ("head", "x", v0), ("head", "z", 0.0)])


# ---------------------------------------------------------------------------------------------
# Stops at t = 0

def _has(*coefficients) -> bool:
    return any(laws.nonzero(c) for c in coefficients)


def stop_violations(occ: Occupant, posture: state_stage.Posture, tol: float = 1e-12):
    """[(joint, kind, angle, stop angle, heading)] of every stop the posture deforms (rad)."""
    m = model_stage.kinematic_model(occ)
    d = mujoco.MjData(m)
    state_stage.apply(m, d, occ, posture)
    lw = Laws(m, occ)
    lw.set_references(d)
    ev = lw.evaluate(d)
    blocks = {f"joint{i}": j for i, j in enumerate(occ.joints, 1)}
    blocks.update(nt=occ.nt, nh=occ.nh, ht=occ.ht)
    out = []
    for js in ev.joints:
        j = blocks.get(js.name)
        if j is None:
            continue
        if "R" in js.values and _has(j.stop_bending_k, j.stop_bending_c):
            f, _ = laws.cone(js.values["Theta"], j.stop_front, j.stop_back, j.stop_side)
            if js.values["R"] - f > tol:
                out.append((js.name, "bending", js.values["R"], f, js.values["Theta"]))
        if "psi" in js.values and _has(j.stop_twist_k, j.stop_twist_c) \
                and abs(js.values["psi"]) - j.stop_twist > tol:
            out.append((js.name, "twist", js.values["psi"], j.stop_twist, None))
    return out


JOINT_TITLES = {"nt": "neck-torso joint N-T", "nh": "neck-head joint N-H",
                "ht": "head-torso twist H-T"}


def check_inside_stops(occ: Occupant, posture: state_stage.Posture, tol: float = 1e-12) -> None:
    """InitialConditionError naming every joint whose stop the initial posture deforms."""
    bad = stop_violations(occ, posture, tol)
    if not bad:
        return
    msgs = []
    for name, kind, angle, stop, heading in bad:
        title = JOINT_TITLES.get(name, f"torso joint {name[5:]}" if name.startswith("joint")
                                 else name)
        if kind == "bending":
            msgs.append(f"{title} ({name}): bending R = {math.degrees(angle):.4g} deg at heading "
                        f"Theta = {math.degrees(heading):.4g} deg exceeds its stop angle "
                        f"f(Theta) = {math.degrees(stop):.4g} deg")
        else:
            msgs.append(f"{title} ({name}): twist psi = {math.degrees(angle):.4g} deg exceeds its "
                        f"stop angle {math.degrees(stop):.4g} deg")
    raise InitialConditionError("initial posture starts outside a joint stop (deformation at "
                                "t = 0 is not allowed, §8.2): " + "; ".join(msgs))


# ---------------------------------------------------------------------------------------------
# §8.2: the range of R(0) that keeps N-H inside its cone

@dataclass
class NeckRange:
    """Result of the §8.2 scan (radians). intervals: [(R_lo, R_hi)] of allowed R(0)."""

    theta: float            # Theta(0)
    f_nt: float             # N-T stop angle f(Theta(0)): the scan's upper limit
    r: np.ndarray           # scanned R values
    r_nh: np.ndarray        # R' at each
    theta_nh: np.ndarray    # Theta' at each
    f_nh: np.ndarray        # N-H stop angle f'(Theta') at each
    intervals: list[tuple[float, float]]

    @property
    def inside(self) -> np.ndarray:
        return self.r_nh < self.f_nh

    def report(self) -> str:
        deg = math.degrees
        head = (f"Theta(0) = {deg(self.theta):.3g} deg, N-T stop f(Theta(0)) = "
                f"{deg(self.f_nt):.4g} deg; ")
        if not self.intervals:
            return head + "no R(0) in [0, f] keeps N-H inside its stop cone"
        spans = ", ".join(f"{deg(a):.4g} .. {deg(b):.4g} deg" for a, b in self.intervals)
        return head + f"N-H starts inside its cone for R(0) in {spans}"


def neck_r_range(occ: Occupant, torso_euler, head_euler, length: float, theta: float,
                 samples: int = 721) -> NeckRange:
    """§8.2 helper: for 0 <= R <= f_NT(Theta(0)), R' and Theta' of N-H and its stop f'(Theta');
    the allowed R(0) are where R' < f'(Theta'), boundaries refined by root finding.

    torso_euler, head_euler: inertial yaw, pitch, roll of element 1 and the head (rad);
    length: l(0) (m); theta: Theta(0) (rad)."""
    from scipy.optimize import brentq

    if not length > 0:
        raise InitialConditionError(f"neck l(0) = {length!r}: allowed range is > 0 m")
    if samples < 2:
        raise InitialConditionError(f"samples = {samples}: at least 2 are required")
    c1 = kin.matrix_from_euler(*torso_euler)
    h = kin.matrix_from_euler(*head_euler)
    nt, nh = occ.nt, occ.nh
    f_nt, _ = laws.cone(theta, nt.stop_front, nt.stop_back, nt.stop_side)

    def at(r):
        s = kin.neck_vector(length, r, theta)
        rp = kin.nh_bending(h, c1, s).value
        tp = kin.nh_heading(h, c1, s).value
        fp, _ = laws.cone(tp, nh.stop_front, nh.stop_back, nh.stop_side)
        return rp, tp, fp

    r = np.linspace(0.0, f_nt, samples)
    vals = np.array([at(x) for x in r])
    margin = vals[:, 0] - vals[:, 2]
    inside = margin < 0
    intervals = []
    k = 0
    while k < len(r):
        if not inside[k]:
            k += 1
            continue
        start = k
        while k + 1 < len(r) and inside[k + 1]:
            k += 1
        lo, hi = r[start], r[k]
        g = lambda x: at(x)[0] - at(x)[2]
        if start > 0:
            lo = brentq(g, r[start - 1], r[start], xtol=1e-13)
        if k + 1 < len(r):
            hi = brentq(g, r[k], r[k + 1], xtol=1e-13)
        intervals.append((float(lo), float(hi)))
        k += 1
    return NeckRange(float(theta), float(f_nt), r, vals[:, 0], vals[:, 1], vals[:, 2], intervals)
