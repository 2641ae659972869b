"""The SPEC §4 laws as Warp functions and one Warp kernel, float64, batched over worlds.

A third implementation of the laws (after laws/reference.py and plugins/occupant/), for MuJoCo
Warp, which runs no C engine plugins. It mirrors laws/elements.py (one function per law,
§4.2-§4.5) function by function, under the same names, on the joint quantities of
laws/warp_kinematics.py (laws/kinematics.py's mirror: (value, g) or (value, g, gs) tuples in
place of kinematics.Quantity: g is the gradient w.r.t. w_a - w_b (rad/s -> rate), gs w.r.t. the
neck slide velocity sdot (m/s -> rate)).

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

try:
    import warp as wp
except ImportError as exc:  # pragma: no cover - the gpu (or test) extra installs it
    raise ImportError("the Warp path needs the gpu extra: pip install -e '.[gpu]'") from exc


from .warp_kinematics import (
    FOUR,
    HALF_PI,
    ONE,
    THREE,
    TWO,
    Z3,
    ZERO,
    apex_head,
    apex_neck,
    apex_torso,
    bending,
    elastic_bending,
    head_twist,
    heading,
    neck_length,
    neutral_axes,
    nh_bending,
    nh_elastic,
    nh_elastic_axis,
    nh_heading,
    nt_bending,
    nt_elastic,
    nt_heading,
    twist,
)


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
        gr = apex_torso(r, gr, a[2], w_rel)
        th, gth = heading(a, b, seg[0], seg[1], seg[2])
        psi, gpsi = twist(a, b)
        sv_, gs_ = elastic_bending(a, b, p.w0[w, i])
        gs_ = apex_torso(sv_, gs_, a[2], w_rel)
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
    rgs = apex_neck(r, rgs, s, sd)
    th, thg, thgs = nt_heading(s)
    sn, sng, sngs = nt_elastic(s, p.s0[w])
    sngs = apex_neck(sn, sngs, s, sd)
    tau, fs, pw = _neck_bending_joint(w, nj, p, r, rg, rgs, th, thg, thgs, sn, sng, sngs,
                                      w_rel, sd, act, rate)
    power = power + pw
    # N-H: R', Theta' of the neck seen from the head; elastic on S'.
    r, rg, rgs = nh_bending(h, c1, s)
    rg, rgs = apex_head(r, rg, rgs, -h[2], c1, s, w_rel, sd)
    th, thg, thgs = nh_heading(h, c1, s)
    sn, sng, sngs = nh_elastic(h, c1, s, p.c0[w])
    sng, sngs = apex_head(sn, sng, sngs, nh_elastic_axis(h, p.c0[w]), c1, s, w_rel, sd)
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
