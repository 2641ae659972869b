"""The joint quantities of SPEC §4.1 as Warp functions, float64 (vom_mj.laws.warp_laws's
kinematics): laws/kinematics.py function by function, under the same names; quantities return
(value, g) or (value, g, gs) tuples in place of kinematics.Quantity: g is the gradient w.r.t.
w_a - w_b (rad/s -> rate), gs w.r.t. the neck slide velocity sdot (m/s -> rate). Body axes are
Bowman's (rows i, j, k, world components); s is the neck vector in e_1 (m).

Warp's float literals are float32: every constant here is a float64 constant.
"""

import math

try:
    import warp as wp
except ImportError as exc:  # pragma: no cover - the gpu (or test) extra installs it
    raise ImportError("the Warp path needs the gpu extra: pip install -e '.[gpu]'") from exc

f64 = wp.float64
ZERO = wp.constant(f64(0.0))
HALF = wp.constant(f64(0.5))
ONE = wp.constant(f64(1.0))
TWO = wp.constant(f64(2.0))
THREE = wp.constant(f64(3.0))
FOUR = wp.constant(f64(4.0))
HALF_PI = wp.constant(f64(math.pi / 2.0))
TINY, TINY2 = wp.constant(f64(1e-14)), wp.constant(f64(1e-28))  # kinematics._TINY, its square
Z3 = wp.constant(wp.vec3d(0.0, 0.0, 0.0))
APEX_ANGLE = wp.constant(f64(1e-6))  # kinematics.APEX_ANGLE (rad)
APEX_RATE = wp.constant(f64(1e-300))  # kinematics.APEX_RATE
PI = wp.constant(f64(math.pi))

# ---------------------------------------------------------------------------------------------
# Kinematics (laws/kinematics.py; SPEC §4.1)

@wp.func
def _angle_between(p: wp.vec3d, q: wp.vec3d):
    """acos(p.q) for unit p fixed in a and q fixed in b; gradient w.r.t. w_a - w_b."""
    cr = wp.cross(p, q)
    s = wp.sqrt(wp.dot(cr, cr))
    g = Z3
    if s > TINY:
        g = -cr / s
    return wp.atan2(s, wp.dot(p, q)), g


@wp.func
def _atan2_grad(n: wp.float64, d: wp.float64, gn: wp.vec3d, gd: wp.vec3d):
    den = n * n + d * d
    if den < TINY2:
        return Z3
    return (d * gn - n * gd) / den


@wp.func
def bending(a: wp.mat33d, b: wp.mat33d):
    """R_i = acos(k_a . k_b) (rad) and its gradient."""
    return _angle_between(a[2], b[2])


@wp.func
def heading(a: wp.mat33d, b: wp.mat33d, ta: wp.float64, la: wp.float64, tb: wp.float64):
    """Theta_i (rad): heading of a's mass centre seen from b's, in b's i-j plane (4.6.9)."""
    u = ta * a[0] - HALF * la * a[2]
    nn = wp.dot(u, b[1])
    dd = -tb + wp.dot(u, b[0])
    return wp.atan2(nn, dd), _atan2_grad(nn, dd, wp.cross(u, b[1]), wp.cross(u, b[0]))


@wp.func
def twist(a: wp.mat33d, b: wp.mat33d):
    """psi'_i = atan2(i_b . j_a, i_b . i_a) (rad): yaw of b relative to a (4.6.45)."""
    nn = wp.dot(b[0], a[1])
    dd = wp.dot(b[0], a[0])
    return wp.atan2(nn, dd), _atan2_grad(nn, dd, wp.cross(a[1], b[0]), wp.cross(a[0], b[0]))


@wp.func
def elastic_bending(a: wp.mat33d, b: wp.mat33d, w0: wp.vec3d):
    """S_i = acos(w . w0) (rad), w = k_a in e_b components, w0 its reference (4.6.55)."""
    return _angle_between(a[2], wp.transpose(b) @ w0)


@wp.func
def torso_w(a: wp.mat33d, b: wp.mat33d):
    """Components of k_a in e_b (the w of S_i)."""
    return b @ a[2]


@wp.func
def neutral_axes(a: wp.mat33d, n: wp.mat33d):
    """a' = N a: the upper axes measured from the joint's neutral frame (N = I: a itself)."""
    return n @ a


@wp.func
def neck_length(s: wp.vec3d):
    """Neck length l = |s| (m); gradient s/l w.r.t. sdot."""
    length = wp.sqrt(wp.dot(s, s))
    return length, Z3, s / length


@wp.func
def nt_bending(s: wp.vec3d):
    """R = atan2(sqrt(x^2 + y^2), -z) at N-T (rad)."""
    rho = wp.sqrt(s[0] * s[0] + s[1] * s[1])
    gs = Z3
    if rho > TINY:
        gs = wp.vec3d(-s[2] * s[0] / rho, -s[2] * s[1] / rho, rho) / wp.dot(s, s)
    return wp.atan2(rho, -s[2]), Z3, gs


@wp.func
def nt_heading(s: wp.vec3d):
    """Theta = atan2(y, x) at N-T (rad)."""
    rho2 = s[0] * s[0] + s[1] * s[1]
    gs = Z3
    if rho2 > TINY2:
        gs = wp.vec3d(-s[1], s[0], ZERO) / rho2
    return wp.atan2(s[1], s[0]), Z3, gs


@wp.func
def nt_elastic(s: wp.vec3d, s0: wp.vec3d):
    """S = acos(l . l0 / (l l0)) (rad), components in e_1 (4.7.36)."""
    length = wp.sqrt(wp.dot(s, s))
    u = s / length
    u0 = s0 / wp.sqrt(wp.dot(s0, s0))
    cos_s = wp.dot(u, u0)
    perp = u0 - u * cos_s
    sin_s = wp.sqrt(wp.dot(perp, perp))
    gs = Z3
    if sin_s > TINY:
        gs = -perp / (sin_s * length)
    return wp.atan2(sin_s, cos_s), Z3, gs


@wp.func
def _head_dot_neck(p: wp.vec3d, c1: wp.mat33d, s: wp.vec3d):
    """p . L for p fixed in the head and L = s in e_1 (c1 = chest axes); value and gradients."""
    vec = wp.transpose(c1) @ s
    return wp.dot(p, vec), wp.cross(p, vec), c1 @ p


@wp.func
def _head_dot_unit_neck(p: wp.vec3d, c1: wp.mat33d, s: wp.vec3d):
    length = wp.sqrt(wp.dot(s, s))
    val, g, gs = _head_dot_neck(p, c1, s)
    cosv = val / length
    return cosv, g / length, gs / length - cosv * s / (length * length)


@wp.func
def _acos_of(cosv: wp.float64, g: wp.vec3d, gs: wp.vec3d, sin_v: wp.float64):
    value = wp.atan2(sin_v, cosv)
    if sin_v < TINY:
        return value, Z3, Z3
    return value, -g / sin_v, -gs / sin_v


@wp.func
def _unit_neck_angle(p: wp.vec3d, c1: wp.mat33d, s: wp.vec3d):
    """acos(p . l/l) for p fixed in the head, with its gradients (nh_bending, nh_elastic)."""
    cosv, g, gs = _head_dot_unit_neck(p, c1, s)
    cr = wp.cross(p, wp.transpose(c1) @ s)
    sin_v = wp.sqrt(wp.dot(cr, cr)) / wp.sqrt(wp.dot(s, s))
    return _acos_of(cosv, g, gs, sin_v)


@wp.func
def nh_bending(h: wp.mat33d, c1: wp.mat33d, s: wp.vec3d):
    """R' = acos(-k_h . l/l) at N-H (rad); gradients w.r.t. w_head - w_chest and sdot."""
    return _unit_neck_angle(-h[2], c1, s)


@wp.func
def nh_heading(h: wp.mat33d, c1: wp.mat33d, s: wp.vec3d):
    """Theta' = atan2(-l . j_h, -l . i_h) at N-H (rad)."""
    nn, gn, gsn = _head_dot_neck(-h[1], c1, s)
    dd, gd, gsd = _head_dot_neck(-h[0], c1, s)
    return wp.atan2(nn, dd), _atan2_grad(nn, dd, gn, gd), _atan2_grad(nn, dd, gsn, gsd)


@wp.func
def nh_elastic_axis(h: wp.mat33d, c0: wp.vec3d):
    """c0 in world components: the unit vector fixed in the head that S' is measured from."""
    return wp.transpose(h) @ c0


@wp.func
def nh_elastic(h: wp.mat33d, c1: wp.mat33d, s: wp.vec3d, c0: wp.vec3d):
    """S' = acos(c . c0) (rad), c = l/l in e_h components, c0 its reference (4.7.45-46)."""
    return _unit_neck_angle(nh_elastic_axis(h, c0), c1, s)


@wp.func
def nh_c(h: wp.mat33d, c1: wp.mat33d, s: wp.vec3d):
    """Components of l/l in e_h (the c of S')."""
    vec = wp.transpose(c1) @ s
    return h @ (vec / wp.sqrt(wp.dot(vec, vec)))


@wp.func
def head_twist(h: wp.mat33d, c1: wp.mat33d):
    """psi^h = atan2(i_h . j_1, i_h . i_1) (rad), gradient w.r.t. w_head - w_chest (4.7.28)."""
    value, g = twist(c1, h)
    return value, -g


# The apex of a bending angle (kinematics.apex_torso, apex_neck, apex_head): an angle at 0 or pi
# (within APEX_ANGLE) takes the gradient of its rate just after it, along the motion.

@wp.func
def _apex_sign(value: wp.float64):
    """+1 within APEX_ANGLE of 0, -1 within it of pi, 0 elsewhere (kinematics._apex_sign)."""
    if value <= APEX_ANGLE:
        return ONE
    if value >= PI - APEX_ANGLE:
        return -ONE
    return ZERO


@wp.func
def _across(u: wp.vec3d, x: wp.vec3d):
    """x less its component along the unit vector u (kinematics._across)."""
    return x - u * wp.dot(u, x)


@wp.func
def apex_torso(value: wp.float64, g: wp.vec3d, p: wp.vec3d, w_rel: wp.vec3d):
    """R_i or S_i at its apex (p = k_a): the gradient of its rate |w_rel x p|; g elsewhere."""
    sign = _apex_sign(value)
    if sign == ZERO:
        return g
    v = wp.cross(w_rel, p)
    n = wp.sqrt(wp.dot(v, v))
    if n < APEX_RATE:
        return g
    return sign * wp.cross(p, v / n)


@wp.func
def apex_neck(value: wp.float64, gs: wp.vec3d, s: wp.vec3d, sd: wp.vec3d):
    """R or S at N-T at its apex: the gradient (gs) of its rate |sdot across l| / l."""
    sign = _apex_sign(value)
    if sign == ZERO:
        return gs
    length = wp.sqrt(wp.dot(s, s))
    v = _across(s / length, sd)
    n = wp.sqrt(wp.dot(v, v))
    if n < APEX_RATE:
        return gs
    return sign * v / (n * length)


@wp.func
def apex_head(value: wp.float64, g: wp.vec3d, gs: wp.vec3d, p: wp.vec3d, c1: wp.mat33d,
              s: wp.vec3d, w_rel: wp.vec3d, sd: wp.vec3d):
    """R' or S' at N-H at its apex (p fixed in the head): the gradients of its rate
    |w_rel x p - c1^T (sdot across l) / l|; (g, gs) elsewhere."""
    sign = _apex_sign(value)
    if sign == ZERO:
        return g, gs
    length = wp.sqrt(wp.dot(s, s))
    u = s / length
    v = wp.cross(w_rel, p) - wp.transpose(c1) @ _across(u, sd) / length
    n = wp.sqrt(wp.dot(v, v))
    if n < APEX_RATE:
        return g, gs
    e = v / n
    return sign * wp.cross(p, e), -sign * _across(u, c1 @ e) / length
