"""Joint kinematics of SPEC §4.1: small pure functions shared by every path that needs them.

Inputs are Bowman body-axis matrices A (rows i, j, k of a body, in any one common frame) and
the neck vector s (components x, y, z of N-T -> N-H in e_1, metres). Each quantity comes with
its rate gradient: for a torso or head joint between bodies a and b, qdot = g . (w_a - w_b)
with w the angular velocities in the same common frame; for neck quantities also qdot +=
gs . sdot. This is all a law needs for its generalized force (Q = M dq/dqdot) and its rate.

Frames (SPEC §2): Bowman's inertial frame is x forward, y right, z down; MuJoCo's is x forward,
y left, z up; C = diag(1, -1, -1) maps one to the other and is a proper rotation, so dot and
cross products may be taken in either.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from ..occupant.geometry import neutral_matrix  # re-exported for the laws

C = np.diag([1.0, -1.0, -1.0])
_TINY = 1e-14


@dataclass(frozen=True)
class Quantity:
    """A joint quantity, its rotation-rate gradient g (w.r.t. w_a - w_b) and slide gradient gs."""

    value: float
    g: np.ndarray
    gs: np.ndarray

    def rate(self, w_rel: np.ndarray, sdot: np.ndarray) -> float:
        return float(self.g @ w_rel + self.gs @ sdot)


_Z3 = np.zeros(3)


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """3-vector cross product (np.cross costs ~40 us per call in this hot path)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def _angle_between(p: np.ndarray, q: np.ndarray) -> tuple[float, np.ndarray]:
    """acos(p.q) for unit p fixed in a and q fixed in b; gradient w.r.t. w_a - w_b."""
    cr = cross(p, q)
    s = math.sqrt(float(cr @ cr))
    angle = float(np.arctan2(s, p @ q))
    g = -cr / s if s > _TINY else np.zeros(3)
    return angle, g


def _atan2_grad(n: float, d: float, gn: np.ndarray, gd: np.ndarray) -> np.ndarray:
    den = n * n + d * d
    if den < _TINY * _TINY:
        return np.zeros_like(gn)
    return (d * gn - n * gd) / den


# ---------------------------------------------------------------------------------------------
# The apex of a bending angle (SPEC §4.5: "the F states must be integrated with the same order
# of accuracy as the rest of the state")
#
# A bending angle (R, S, R', S') is the angle between two unit vectors: at 0 (or pi) it has no
# gradient, and the functions above return g = gs = 0 there. Its rate just after the apex is
# not 0 but |the relative velocity of the two unit vectors|, so a law on the angle's rate (a
# Maxwell muscle, an elastic damper) starting from the apex in motion (a free release from the
# upright posture, whose elastic references are that posture) sees a rate that jumps at t = 0.
# RK4's first stage then takes the jumped value and the whole run converges to first order
# only. The functions below give an angle at its apex the gradient of its limit along the
# motion (qdot = |v| with v that relative velocity, the angle's one-sided rate), so its rate
# is continuous along the trajectory leaving the apex; at rest (v = 0) the gradient is left
# as it is (0 at the apex itself).

APEX_ANGLE = 1e-6  # rad: an angle this close to 0 or pi is at its apex (float32 states too)
APEX_RATE = 1e-300  # a relative velocity below this is rest: no direction to take


def _apex_sign(q: Quantity) -> float | None:
    """+1 at an apex at 0, -1 at pi (the angle leaves it decreasing), None if q is not at one.
    Within APEX_ANGLE, not only at exactly 0: a float32 state (MuJoCo Warp) leaves an upright
    joint ~1e-7 rad off its apex, where the bare gradient points along rounding noise."""
    if q.value <= APEX_ANGLE:
        return 1.0
    if q.value >= math.pi - APEX_ANGLE:
        return -1.0
    return None


def _across(u: np.ndarray, x: np.ndarray) -> np.ndarray:
    """x less its component along the unit vector u."""
    return x - u * float(u @ x)


def apex_torso(q: Quantity, p: np.ndarray, w_rel: np.ndarray) -> Quantity:
    """R_i or S_i (the angle between p = k_a, fixed in a, and a vector fixed in b) at its apex:
    the gradient of its rate |w_rel x p| just after it (q itself elsewhere)."""
    sign = _apex_sign(q)
    if sign is None:
        return q
    v = cross(w_rel, p)
    n = math.sqrt(float(v @ v))
    if n < APEX_RATE:
        return q
    return Quantity(q.value, sign * cross(p, v / n), _Z3)


def apex_neck(q: Quantity, s: np.ndarray, s_dot: np.ndarray) -> Quantity:
    """R or S at N-T (the angle between l/l and a direction fixed in e_1) at its apex: the
    gradient of its rate |sdot across l| / l just after it (q itself elsewhere)."""
    sign = _apex_sign(q)
    if sign is None:
        return q
    length = float(np.linalg.norm(s))
    v = _across(s / length, s_dot)
    n = math.sqrt(float(v @ v))
    if n < APEX_RATE:
        return q
    return Quantity(q.value, _Z3, sign * v / (n * length))


def apex_head(q: Quantity, p: np.ndarray, c1: np.ndarray, s: np.ndarray, w_rel: np.ndarray,
              s_dot: np.ndarray) -> Quantity:
    """R' or S' at N-H (the angle between p, fixed in the head, and l/l) at its apex: the
    gradient of its rate |w_rel x p - c1^T (sdot across l) / l| just after it."""
    sign = _apex_sign(q)
    if sign is None:
        return q
    length = float(np.linalg.norm(s))
    u = s / length
    v = cross(w_rel, p) - c1.T @ _across(u, s_dot) / length
    n = math.sqrt(float(v @ v))
    if n < APEX_RATE:
        return q
    e = v / n
    return Quantity(q.value, sign * cross(p, e), -sign * _across(u, c1 @ e) / length)


# ---------------------------------------------------------------------------------------------
# Frames and Euler angles

def bowman_axes(xmat: np.ndarray) -> np.ndarray:
    """Bowman axes (rows i, j, k in MuJoCo world components) of a body from MuJoCo's xmat."""
    r = np.asarray(xmat, dtype=float).reshape(3, 3)
    return (r @ C).T


def bowman_matrix(xmat: np.ndarray) -> np.ndarray:
    """A_b of SPEC §2 (rows i_b, j_b, k_b in Bowman inertial components) from MuJoCo's xmat."""
    r = np.asarray(xmat, dtype=float).reshape(3, 3)
    return (C @ r @ C).T


def euler_from_matrix(a: np.ndarray) -> np.ndarray:
    """Bowman yaw, pitch, roll (rad; intrinsic z-y-x) of the body whose A matrix is `a`."""
    return Rotation.from_matrix(np.asarray(a).T).as_euler("ZYX")


def euler_from_matrices(a: np.ndarray) -> np.ndarray:
    """euler_from_matrix of every A matrix in a stack (..., 3, 3): (..., 3) rad, the same
    numbers in one scipy call (a run's report converts ~15,000 matrices, and scipy's per-call
    cost, ~0.15 ms, was a third of it)."""
    a = np.asarray(a, dtype=float)
    flat = np.swapaxes(a, -1, -2).reshape(-1, 3, 3)
    return Rotation.from_matrix(flat).as_euler("ZYX").reshape(a.shape[:-2] + (3,))


def matrix_from_euler(psi: float, theta: float, phi: float) -> np.ndarray:
    """A_b (SPEC §2) from Bowman yaw, pitch, roll (rad): SPEC §2's closed form, neutral_matrix
    (scipy's Rotation.from_euler, which tests/test_kinematics.py holds it to, costs ~0.08 ms a
    call, and a sweep case's set-up makes eight)."""
    return neutral_matrix((psi, theta, phi))


def relative_euler(a_ref: np.ndarray, a_body: np.ndarray) -> np.ndarray:
    """Yaw, pitch, roll of a body w.r.t. a reference body (e_ref in place of e)."""
    return euler_from_matrix(a_body @ a_ref.T)


def euler_rates_to_omega(angles: np.ndarray, rates: np.ndarray) -> np.ndarray:
    """Body-frame angular velocity (alpha, beta, gamma) of SPEC §2 from Euler angles and rates."""
    _, theta, phi = angles
    dpsi, dtheta, dphi = rates
    sth, cth = np.sin(theta), np.cos(theta)
    sph, cph = np.sin(phi), np.cos(phi)
    return np.array([
        dphi - dpsi * sth,
        dpsi * cth * sph + dtheta * cph,
        dpsi * cth * cph - dtheta * sph,
    ])


# ---------------------------------------------------------------------------------------------
# Neutral frames of torso joints (occupant.parameters.Joint.neutral). neutral_matrix(angles) is
# N, the A matrix of Bowman yaw, pitch, roll by SPEC §2's closed form (occupant.geometry, which
# the reference posture needs first; re-exported here for the laws).

def neutral_axes(a: np.ndarray, n: np.ndarray | None) -> np.ndarray:
    """a' = N a: the axes the lower body has when the joint is in its neutral posture (rows in
    the same frame as a). a' is fixed in the upper body, so a quantity of (a', b) has its
    rate gradient w.r.t. w_a - w_b as that of (a, b). None (a straight joint): a itself."""
    return a if n is None else n @ a


# ---------------------------------------------------------------------------------------------
# Torso joints (4.6.9, 4.6.45, 4.6.55). With a neutral frame, pass a' = neutral_axes(a, N) for
# a: the joint is then measured exactly as a straight joint whose upper body has the axes a'
# (the heading's u = t_a i_a' - (l_a/2) k_a' uses the upper element's own t_a, l_a).

def bending(a: np.ndarray, b: np.ndarray) -> Quantity:
    """R_i = acos(k_a . k_b): bending of the joint between upper body a and lower body b."""
    value, g = _angle_between(a[2], b[2])
    return Quantity(value, g, _Z3)


def heading(a: np.ndarray, b: np.ndarray, ta: float, la: float, tb: float) -> Quantity:
    """Theta_i: heading of a's mass centre seen from b's, in b's i-j plane (4.6.9)."""
    u = ta * a[0] - 0.5 * la * a[2]
    nn = float(u @ b[1])
    dd = -tb + float(u @ b[0])
    g = _atan2_grad(nn, dd, cross(u, b[1]), cross(u, b[0]))
    return Quantity(float(np.arctan2(nn, dd)), g, _Z3)


def twist(a: np.ndarray, b: np.ndarray) -> Quantity:
    """psi'_i = atan2(i_b . j_a, i_b . i_a): yaw of b relative to a (4.6.45).

    Gradient w.r.t. w_a - w_b.
    """
    nn = float(b[0] @ a[1])
    dd = float(b[0] @ a[0])
    g = _atan2_grad(nn, dd, cross(a[1], b[0]), cross(a[0], b[0]))
    return Quantity(float(np.arctan2(nn, dd)), g, _Z3)


def elastic_bending(a: np.ndarray, b: np.ndarray, w0: np.ndarray) -> Quantity:
    """S_i = acos(w . w0), w = k_a in e_b components, w0 its value at t = 0 (4.6.55)."""
    v = b.T @ np.asarray(w0, dtype=float)
    value, g = _angle_between(a[2], v)
    return Quantity(value, g, _Z3)


def torso_w(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Components of k_a in e_b (the w of S_i)."""
    return b @ a[2]


# ---------------------------------------------------------------------------------------------
# Neck (4.5.2, 4.7.28, 4.7.36, 4.7.45-46); bodies: a = head, b = chest

def neck_length(s: np.ndarray) -> Quantity:
    """Neck length l = |s|."""
    length = float(np.linalg.norm(s))
    return Quantity(length, _Z3, s / length)


def nt_bending(s: np.ndarray) -> Quantity:
    """R = atan2(sqrt(x^2 + y^2), -z) at N-T."""
    x, y, z = s
    rho = float(np.hypot(x, y))
    l2 = float(s @ s)
    gs = np.array([-z * x / rho, -z * y / rho, rho]) / l2 if rho > _TINY else np.array([0.0, 0.0, 0.0])
    return Quantity(float(np.arctan2(rho, -z)), _Z3, gs)


def nt_heading(s: np.ndarray) -> Quantity:
    """Theta = atan2(y, x) at N-T."""
    x, y, _ = s
    rho2 = x * x + y * y
    gs = np.array([-y, x, 0.0]) / rho2 if rho2 > _TINY * _TINY else np.zeros(3)
    return Quantity(float(np.arctan2(y, x)), _Z3, gs)


def nt_elastic(s: np.ndarray, s0: np.ndarray) -> Quantity:
    """S = acos(l . l0 / (l l0)), components in e_1 (4.7.36)."""
    length = float(np.linalg.norm(s))
    u = s / length
    u0 = np.asarray(s0, dtype=float) / np.linalg.norm(s0)
    cos_s = float(u @ u0)
    perp = u0 - u * cos_s
    sin_s = float(np.linalg.norm(perp))
    gs = -perp / (sin_s * length) if sin_s > _TINY else np.zeros(3)
    return Quantity(float(np.arctan2(sin_s, cos_s)), _Z3, gs)


def _head_dot_neck(p: np.ndarray, c1: np.ndarray, s: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """p . L for p fixed in the head and L = s in e_1 (c1 = chest axes); value and gradients."""
    vec = c1.T @ s
    return float(p @ vec), cross(p, vec), c1 @ p


def _head_dot_unit_neck(p, c1, s):
    length = float(np.linalg.norm(s))
    val, g, gs = _head_dot_neck(p, c1, s)
    cosv = val / length
    return cosv, g / length, gs / length - cosv * s / (length * length)


def _acos_of(cosv, g, gs, sin_vec_norm):
    value = float(np.arctan2(sin_vec_norm, cosv))
    if sin_vec_norm < _TINY:
        return Quantity(value, np.zeros(3), np.zeros(3))
    return Quantity(value, -g / sin_vec_norm, -gs / sin_vec_norm)


def nh_bending(h: np.ndarray, c1: np.ndarray, s: np.ndarray) -> Quantity:
    """R' = acos(-k_h . l/l) at N-H; gradient w.r.t. w_head - w_chest and sdot."""
    p = -h[2]
    cosv, g, gs = _head_dot_unit_neck(p, c1, s)
    sin_v = float(np.linalg.norm(cross(p, c1.T @ s))) / float(np.linalg.norm(s))
    return _acos_of(cosv, g, gs, sin_v)


def nh_heading(h: np.ndarray, c1: np.ndarray, s: np.ndarray) -> Quantity:
    """Theta' = atan2(-l . j_h, -l . i_h) at N-H."""
    nn, gn, gsn = _head_dot_neck(-h[1], c1, s)
    dd, gd, gsd = _head_dot_neck(-h[0], c1, s)
    return Quantity(float(np.arctan2(nn, dd)), _atan2_grad(nn, dd, gn, gd), _atan2_grad(nn, dd, gsn, gsd))


def nh_elastic_axis(h: np.ndarray, c0: np.ndarray) -> np.ndarray:
    """c0 in the common frame: the unit vector fixed in the head that S' is measured from."""
    return h.T @ np.asarray(c0, dtype=float)


def nh_elastic(h: np.ndarray, c1: np.ndarray, s: np.ndarray, c0: np.ndarray) -> Quantity:
    """S' = acos(c . c0), c = l/l in e_h components, c0 its value at t = 0 (4.7.45-46)."""
    v = nh_elastic_axis(h, c0)
    cosv, g, gs = _head_dot_unit_neck(v, c1, s)
    sin_v = float(np.linalg.norm(cross(v, c1.T @ s))) / float(np.linalg.norm(s))
    return _acos_of(cosv, g, gs, sin_v)


def nh_c(h: np.ndarray, c1: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Components of l/l in e_h (the c of S')."""
    vec = c1.T @ s
    return h @ (vec / np.linalg.norm(vec))


def head_twist(h: np.ndarray, c1: np.ndarray) -> Quantity:
    """psi^h = atan2(i_h . j_1, i_h . i_1): head yaw relative to the chest (4.7.28).

    Gradient w.r.t. w_head - w_chest: the torso twist of the pair (chest, head), whose
    gradient is w.r.t. w_chest - w_head, so negated.
    """
    q = twist(c1, h)
    return Quantity(q.value, -q.g, _Z3)


def neck_vector(length: float, r: float, theta: float) -> np.ndarray:
    """x, y, z of the neck in e_1 from l, R, Theta (4.5.2)."""
    return length * np.array([np.sin(r) * np.cos(theta), np.sin(r) * np.sin(theta), -np.cos(r)])
