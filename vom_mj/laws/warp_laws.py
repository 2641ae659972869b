"""The SPEC §4 laws as Warp functions and one Warp kernel, float64, batched over worlds.

A third implementation of the laws (after laws/reference.py and plugins/occupant/), for MuJoCo
Warp, which runs no C engine plugins. It mirrors laws/kinematics.py (joint quantities with
their rate gradients, SPEC §4.1) and laws/elements.py (one function per law, §4.2-§4.5)
function by function, under the same names; quantities return (value, g) or (value, g, gs)
tuples in place of kinematics.Quantity: g is the gradient w.r.t. w_a - w_b (rad/s -> rate),
gs w.r.t. the neck slide velocity sdot (m/s -> rate).

`occupant_laws` evaluates every law per world (thread = world) from float64 work arrays:
  axes[w, s]    Bowman axes (rows i, j, k, world components) of slot s: elements 1..n, head
  omega[w, s]   angular velocity of slot s (rad/s, world components)
  cdof[w, j]    rotation axis of dof j (world; zero for slides): MuJoCo's cdof, angular part
  mask[s, j]    1 where dof j moves slot s's body (the rotational Jacobian is mask * cdof)
  sq, sv [w]    neck vector s (m, e_1 components) and its rate (m/s)
  act[w, a]     act states: Maxwell forces (N m, or N for the neck length), then energy (J)
and writes qfrc[w, j] (N or N m) and rate[w, a] (Maxwell force rates, N m/s or N/s, and the
dissipated power, W, at their act addresses). A moment M on a quantity with gradient g is a
torque +M g on the joint's upper body, -M g on the lower (SPEC §4.1): Q = J_rot^T torque + M gs.

Per-world parameters: the struct `Params` (arrays, world first; blocks: torso joints 1..n-1,
N-T, N-H, H-T). Warp's float literals are float32: every constant here is a float64 constant.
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


@wp.struct
class Params:
    """The laws' parameters of every world (SI: rad, N m/rad^j, N m s^j/rad^j, N/m^j, m)."""

    stop_angles: wp.array3d(dtype=wp.float64)  # (world, block, 5): front, back, side, twist, ramp
    stop: wp.array3d(dtype=wp.vec3d)           # (world, block, 4): bending k, c; twist k, c
    elastic: wp.array3d(dtype=wp.vec3d)        # (world, block, 4): bending k, c; twist k, c
    muscle: wp.array3d(dtype=wp.vec2d)         # (world, block, 2): (k, c) of bending, twist
    slot: wp.array2d(dtype=wp.int32)           # (block, 2): act address of those, or -1
    neutral: wp.array2d(dtype=wp.mat33d)       # (world, joint): N (identity where straight)
    segment: wp.array2d(dtype=wp.vec3d)        # (world, joint): t_a, l_a, t_b (m)
    kelvin: wp.array2d(dtype=wp.vec3d)         # (world, 2): neck length k, c
    l_eq: wp.array(dtype=wp.float64)           # (world): neck equilibrium length (m)
    neck_muscle: wp.array(dtype=wp.vec2d)      # (world): (k, c) of the neck-length element
    neck_slot: int                             # its act address, or -1
    w0: wp.array2d(dtype=wp.vec3d)             # (world, joint): elastic reference k_a in e_b
    psi0: wp.array2d(dtype=wp.float64)         # (world, joint): elastic reference twist
    s0: wp.array(dtype=wp.vec3d)               # (world): N-T elastic reference neck vector
    c0: wp.array(dtype=wp.vec3d)               # (world): N-H elastic reference l/l in e_h
    psih0: wp.array(dtype=wp.float64)          # (world): H-T elastic reference twist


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
def nh_elastic(h: wp.mat33d, c1: wp.mat33d, s: wp.vec3d, c0: wp.vec3d):
    """S' = acos(c . c0) (rad), c = l/l in e_h components, c0 its reference (4.7.45-46)."""
    return _unit_neck_angle(wp.transpose(h) @ c0, c1, s)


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


# ---------------------------------------------------------------------------------------------
# The laws (laws/elements.py; SPEC §4.2-§4.5)

@wp.func
def _sgn(x: wp.float64):
    """math.copysign(1, x) for x != -0."""
    return wp.where(x < ZERO, -ONE, ONE)


@wp.func
def spring(k: wp.vec3d, x: wp.float64):
    """M = -sum k_j |x|^j sgn(x) and V = sum k_j |x|^(j+1)/(j+1) (SPEC §4.2-§4.4)."""
    ax = wp.abs(x)
    m = -(k[0] * ax + k[1] * ax * ax + k[2] * ax * ax * ax) * _sgn(x)
    v = k[0] * ax * ax / TWO + k[1] * ax * ax * ax / THREE + k[2] * ax * ax * ax * ax / FOUR
    return m, v


@wp.func
def damper(c: wp.vec3d, xdot: wp.float64):
    """M = -sum c_j |xdot|^j sgn(xdot)."""
    a = wp.abs(xdot)
    return -(c[0] * a + c[1] * a * a + c[2] * a * a * a) * _sgn(xdot)


@wp.func
def cone(theta: wp.float64, front: wp.float64, back: wp.float64, side: wp.float64):
    """Stop angle f(Theta) of the two half-ellipse cone and its slope f'(Theta) (4.6.13)."""
    ax = back
    if wp.abs(theta) <= HALF_PI:
        ax = front
    if ax == ZERO and side == ZERO:
        return ZERO, ZERO
    s = wp.sin(theta)
    c = wp.cos(theta)
    den = (ax * s) * (ax * s) + (side * c) * (side * c)
    if den == ZERO:
        return ZERO, ZERO
    f = side * ax / wp.sqrt(den)
    fp = -side * ax * (ax * ax - side * side) * s * c / (den * wp.sqrt(den))
    return f, fp


@wp.func
def ramp(delta: wp.float64, length: wp.float64):
    """Stop-damping scale min(1, delta/Delta); 1 when the ramp length is 0 (4.6.32 fn.)."""
    if length <= ZERO:
        return ONE
    return wp.min(ONE, delta / length)


@wp.func
def bending_stop(r: wp.float64, theta: wp.float64, rdot: wp.float64, front: wp.float64,
                 back: wp.float64, side: wp.float64, k: wp.vec3d, c: wp.vec3d,
                 ramp_length: wp.float64):
    """Bending stop: (spring moment, f', damper moment, potential); force M_s (dR/dq - f'
    dTheta/dq) (4.6.22) + M_d dR/dq (4.6.33); nothing while R <= f(Theta)."""
    f, fp = cone(theta, front, back, side)
    delta = r - f
    if delta <= ZERO:
        return ZERO, ZERO, ZERO, ZERO
    ms, v = spring(k, delta)
    md = ramp(delta, ramp_length) * damper(c, rdot)
    return ms, fp, md, v


@wp.func
def twist_stop(psi: wp.float64, psidot: wp.float64, stop: wp.float64, k: wp.vec3d,
               c: wp.vec3d, ramp_length: wp.float64):
    """Twist stop: (spring moment, damper moment, potential) on psi (4.6.48-4.6.51)."""
    delta = wp.abs(psi) - stop
    if delta <= ZERO:
        return ZERO, ZERO, ZERO
    ms, v = spring(k, delta)
    md = ramp(delta, ramp_length) * damper(c, psidot)
    return ms * _sgn(psi), md, v


@wp.func
def maxwell_rate(force: wp.float64, k: wp.float64, c: wp.float64, xdot: wp.float64):
    """Fdot = -(k/c) F - k xdot of a Maxwell element on quantity x (§4.8)."""
    return -(k / c) * force - k * xdot


@wp.func
def pull_only_rate(force: wp.float64, rate: wp.float64):
    """The neck-length muscle only pulls: held at 0 while it would turn positive (§4.8)."""
    if force >= ZERO and rate > ZERO:
        return ZERO
    return rate


@wp.func
def maxwell_energy(force: wp.float64, k: wp.float64):
    """Stored energy F^2/(2k) of a Maxwell element (J)."""
    return force * force / (TWO * k)

@wp.func
def maxwell_dissipation(force: wp.float64, c: wp.float64):
    """Dissipation rate F^2/c of a Maxwell element (W)."""
    return force * force / c


# ---------------------------------------------------------------------------------------------
# The laws over the whole occupant (laws/reference.py: Laws.evaluate)

@wp.func
def _muscle(w: int, slot: int, kc: wp.vec2d, xdot: wp.float64, pull_only: bool,
            act: wp.array2d(dtype=wp.float64), rate: wp.array2d(dtype=wp.float64)):
    """A Maxwell element on a quantity of rate xdot: its force (the act state; the neck-length
    element reads min(F, 0)) and dissipation rate; writes its force rate. (0, 0) if inactive."""
    if slot < 0:
        return ZERO, ZERO
    force = act[w, slot]
    if pull_only:
        force = wp.min(force, ZERO)
        rate[w, slot] = pull_only_rate(force, maxwell_rate(force, kc[0], kc[1], xdot))
    else:
        rate[w, slot] = maxwell_rate(force, kc[0], kc[1], xdot)
    return force, maxwell_dissipation(force, kc[1])


@wp.func
def _neck_bending_joint(w: int, blk: int, p: Params, r: wp.float64, rg: wp.vec3d,
                        rgs: wp.vec3d, th: wp.float64, thg: wp.vec3d, thgs: wp.vec3d,
                        sn: wp.float64, sng: wp.vec3d, sngs: wp.vec3d, w_rel: wp.vec3d,
                        sd: wp.vec3d, act: wp.array2d(dtype=wp.float64),
                        rate: wp.array2d(dtype=wp.float64)):
    """N-T or N-H: stop cone on (R, Theta), elastic on S, muscle on R. Returns the torque on
    the head (N m, world), the force on the neck slides (N, e_1) and the dissipated power."""
    rdot = wp.dot(rg, w_rel) + wp.dot(rgs, sd)
    sdot = wp.dot(sng, w_rel) + wp.dot(sngs, sd)
    ms, fp, md, _v = bending_stop(r, th, rdot, p.stop_angles[w, blk, 0], p.stop_angles[w, blk, 1],
                                 p.stop_angles[w, blk, 2], p.stop[w, blk, 0], p.stop[w, blk, 1],
                                 p.stop_angles[w, blk, 4])
    tau = (ms + md) * rg
    fs = (ms + md) * rgs
    tau = tau + (-ms * fp) * thg
    fs = fs + (-ms * fp) * thgs
    me, _ve = spring(p.elastic[w, blk, 0], sn)
    mde = damper(p.elastic[w, blk, 1], sdot)
    tau = tau + (me + mde) * sng
    fs = fs + (me + mde) * sngs
    f, pmu = _muscle(w, p.slot[blk, 0], p.muscle[w, blk, 0], rdot, False, act, rate)
    tau = tau + f * rg
    fs = fs + f * rgs
    return tau, fs, -md * rdot - mde * sdot + pmu


@wp.kernel
def occupant_laws(nj: int, nv: int, slide_dof: int, act_diss: int, p: Params,
                  axes: wp.array2d(dtype=wp.mat33d), omega: wp.array2d(dtype=wp.vec3d),
                  cdof: wp.array2d(dtype=wp.vec3d), mask: wp.array2d(dtype=wp.int32),
                  sq: wp.array(dtype=wp.vec3d), sv: wp.array(dtype=wp.vec3d),
                  act: wp.array2d(dtype=wp.float64), torque: wp.array2d(dtype=wp.vec3d),
                  qfrc: wp.array2d(dtype=wp.float64), rate: wp.array2d(dtype=wp.float64)):
    """Every SPEC §4 law of world w: qfrc[w] (N, N m), rate[w] (act rates; see the docstring).
    torque[w] is scratch: the torque on each slot (N m, world components)."""
    w = wp.tid()
    n = nj + 1
    for slot in range(n + 1):
        torque[w, slot] = Z3
    for ai in range(rate.shape[1]):
        rate[w, ai] = ZERO
    power = ZERO

    for i in range(nj):
        a = neutral_axes(axes[w, i], p.neutral[w, i])
        b = axes[w, i + 1]
        w_rel = omega[w, i] - omega[w, i + 1]
        seg = p.segment[w, i]
        r, gr = bending(a, b)
        th, gth = heading(a, b, seg[0], seg[1], seg[2])
        psi, gpsi = twist(a, b)
        sv_, gs_ = elastic_bending(a, b, p.w0[w, i])
        rdot = wp.dot(gr, w_rel)
        psidot = wp.dot(gpsi, w_rel)
        sdot = wp.dot(gs_, w_rel)
        ms, fp, md, _v = bending_stop(r, th, rdot, p.stop_angles[w, i, 0], p.stop_angles[w, i, 1],
                                     p.stop_angles[w, i, 2], p.stop[w, i, 0], p.stop[w, i, 1],
                                     p.stop_angles[w, i, 4])
        tau = ms * (gr - fp * gth) + md * gr
        power = power - md * rdot
        mts, mtd, _vti = twist_stop(psi, psidot, p.stop_angles[w, i, 3], p.stop[w, i, 2],
                                  p.stop[w, i, 3], p.stop_angles[w, i, 4])
        tau = tau + (mts + mtd) * gpsi
        power = power - mtd * psidot
        me, _ve = spring(p.elastic[w, i, 0], sv_)
        mde = damper(p.elastic[w, i, 1], sdot)
        tau = tau + (me + mde) * gs_
        power = power - mde * sdot
        mw, _vwi = spring(p.elastic[w, i, 2], psi - p.psi0[w, i])
        mdw = damper(p.elastic[w, i, 3], psidot)
        tau = tau + (mw + mdw) * gpsi
        power = power - mdw * psidot
        fb, pb = _muscle(w, p.slot[i, 0], p.muscle[w, i, 0], rdot, False, act, rate)
        ft, pt = _muscle(w, p.slot[i, 1], p.muscle[w, i, 1], psidot, False, act, rate)
        tau = tau + fb * gr + ft * gpsi
        power = power + pb + pt
        torque[w, i] = torque[w, i] + tau
        torque[w, i + 1] = torque[w, i + 1] - tau

    h = axes[w, n]
    c1 = axes[w, 0]
    s = sq[w]
    sd = sv[w]
    w_rel = omega[w, n] - omega[w, 0]
    # N-T: R, Theta from the neck vector; elastic on S.
    r, rg, rgs = nt_bending(s)
    th, thg, thgs = nt_heading(s)
    sn, sng, sngs = nt_elastic(s, p.s0[w])
    tau, fs, pw = _neck_bending_joint(w, nj, p, r, rg, rgs, th, thg, thgs, sn, sng, sngs,
                                      w_rel, sd, act, rate)
    power = power + pw
    # N-H: R', Theta' of the neck seen from the head; elastic on S'.
    r, rg, rgs = nh_bending(h, c1, s)
    th, thg, thgs = nh_heading(h, c1, s)
    sn, sng, sngs = nh_elastic(h, c1, s, p.c0[w])
    t2, f2, pw = _neck_bending_joint(w, nj + 1, p, r, rg, rgs, th, thg, thgs, sn, sng, sngs,
                                     w_rel, sd, act, rate)
    tau = tau + t2
    fs = fs + f2
    power = power + pw
    # H-T: head twist relative to the chest.
    ht = nj + 2
    psi, gpsi = head_twist(h, c1)
    psidot = wp.dot(gpsi, w_rel)
    mts, mtd, _vt = twist_stop(psi, psidot, p.stop_angles[w, ht, 3], p.stop[w, ht, 2],
                              p.stop[w, ht, 3], p.stop_angles[w, ht, 4])
    tau = tau + (mts + mtd) * gpsi
    power = power - mtd * psidot
    mw, _vw = spring(p.elastic[w, ht, 2], psi - p.psih0[w])
    mdw = damper(p.elastic[w, ht, 3], psidot)
    tau = tau + (mw + mdw) * gpsi
    power = power - mdw * psidot
    f, pmu = _muscle(w, p.slot[ht, 1], p.muscle[w, ht, 1], psidot, False, act, rate)
    tau = tau + f * gpsi
    power = power + pmu
    # Neck length: Kelvin element and the pull-only muscle.
    ln, _lg, lgs = neck_length(s)
    ldot = wp.dot(lgs, sd)
    mk, _vk = spring(p.kelvin[w, 0], ln - p.l_eq[w])
    mdk = damper(p.kelvin[w, 1], ldot)
    fs = fs + (mk + mdk) * lgs
    power = power - mdk * ldot
    f, pmu = _muscle(w, p.neck_slot, p.neck_muscle[w], ldot, True, act, rate)
    fs = fs + f * lgs
    power = power + pmu
    torque[w, n] = torque[w, n] + tau
    torque[w, 0] = torque[w, 0] - tau

    # Q = J_rot^T torque over the slots, plus the neck slides' force.
    for j in range(nv):
        q = ZERO
        for k in range(n + 1):
            if mask[k, j] != 0:
                q = q + wp.dot(cdof[w, j], torque[w, k])
        if j >= slide_dof and j < slide_dof + 3:
            q = q + fs[j - slide_dof]
        qfrc[w, j] = q
    if act_diss >= 0:
        rate[w, act_diss] = power
