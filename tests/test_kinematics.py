"""Frames, Euler angles and joint quantities (SPEC §2, §3, §4.1).

Sign conventions are checked both on the pure functions and through the MuJoCo model (a posture
applied with vom_mj.sim.state, read back from MuJoCo's xmat/xpos); every rate gradient is checked
against central differences of its quantity along random angular velocities and slide rates.
"""

import math

import mujoco
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from vom_mj.laws import kinematics as kin
from vom_mj.model import mjcf as model
from vom_mj.occupant import parameters as params
from vom_mj.sim import state

RNG = np.random.default_rng(2024)
EPS = 1e-6


def rand_axes(rng=RNG):
    """Bowman axes (rows i, j, k) of a random orientation in some common frame."""
    return Rotation.random(random_state=rng.integers(1 << 31)).as_matrix().T


def rotated(axes, w, t):
    """Axes after turning with angular velocity w (common-frame components) for time t."""
    return axes @ Rotation.from_rotvec(w * t).as_matrix().T


def fd(fun, *args):
    """Central difference of fun(t) at t = 0."""
    return (fun(EPS, *args) - fun(-EPS, *args)) / (2 * EPS)


# -- sign conventions ---------------------------------------------------------------------------

@pytest.fixture(scope="module")
def occ():
    return params.default_occupant()


@pytest.fixture(scope="module")
def mj(occ):
    m = model.build_model(occ)
    return m, mujoco.MjData(m)


def _posed(mj, occ, chest_euler):
    m, d = mj
    p = state.Posture.upright(occ)
    p.euler[0] = chest_euler
    state.apply(m, d, occ, p)
    top = kin.C @ d.site("nt").xpos
    bottom = kin.C @ d.site("joint1_site").xpos
    a = kin.bowman_matrix(d.body("element1").xmat)
    return top - bottom, a


def test_flexion_is_negative_pitch(mj, occ):
    up, _ = _posed(mj, occ, [0.0, -0.3, 0.0])
    assert up[0] > 0.05  # the top of the chest moved forward (Bowman x)
    up, _ = _posed(mj, occ, [0.0, 0.3, 0.0])
    assert up[0] < -0.05


def test_right_lean_is_positive_roll(mj, occ):
    up, _ = _posed(mj, occ, [0.0, 0.0, 0.3])
    assert up[1] > 0.05  # toward Bowman y = the occupant's right
    assert abs(up[0]) < 1e-12


def test_right_turn_is_positive_yaw(mj, occ):
    _, a = _posed(mj, occ, [0.3, 0.0, 0.0])
    front = a[0]
    assert front[1] == pytest.approx(math.sin(0.3)) and front[0] == pytest.approx(math.cos(0.3))


def test_bowman_z_is_down(mj, occ):
    m, d = mj
    state.apply(m, d, occ, state.Posture.upright(occ))
    pos = state.read(m, d, occ)["position"]
    assert pos[-1, 2] < pos[0, 2] < pos[1, 2] < pos[2, 2]  # head above chest above pelvis
    upright, a = _posed(mj, occ, [0.0, 0.0, 0.0])
    assert upright[2] < 0 and np.allclose(a, np.eye(3))


def test_matrix_matches_spec_formulas():
    for _ in range(20):
        psi, th, ph = RNG.uniform(-3, 3), RNG.uniform(-1.5, 1.5), RNG.uniform(-3, 3)
        cps, sps, cth, sth, cph, sph = (math.cos(psi), math.sin(psi), math.cos(th),
                                        math.sin(th), math.cos(ph), math.sin(ph))
        spec = np.array([
            [cps * cth, sps * cth, -sth],
            [cps * sth * sph - sps * cph, sps * sth * sph + cps * cph, cth * sph],
            [cps * sth * cph + sps * sph, sps * sth * cph - cps * sph, cth * cph],
        ])
        assert np.allclose(kin.matrix_from_euler(psi, th, ph), spec, atol=1e-14)
        # and scipy's intrinsic z-y-x rotation, transposed (A's rows are the body axes)
        lib = Rotation.from_euler("ZYX", [psi, th, ph]).as_matrix().T
        assert np.max(np.abs(kin.matrix_from_euler(psi, th, ph) - lib)) < 1e-15


def test_bowman_matrix_is_c_r_c():
    r = Rotation.random(random_state=3).as_matrix()
    assert np.allclose(kin.bowman_matrix(r.ravel()), (kin.C @ r @ kin.C).T, atol=1e-15)
    assert np.allclose(kin.bowman_axes(r.ravel()), (r @ kin.C).T, atol=1e-15)


# -- Euler round trips --------------------------------------------------------------------------

def test_euler_round_trip():
    for _ in range(50):
        e = np.array([RNG.uniform(-3.1, 3.1), RNG.uniform(-1.5, 1.5), RNG.uniform(-3.1, 3.1)])
        assert np.allclose(kin.euler_from_matrix(kin.matrix_from_euler(*e)), e, atol=1e-12)


def test_euler_from_matrices_is_euler_from_matrix_of_each():
    # a stack (4, 5, 3, 3) of A matrices, some near the pitch singularity and off orthogonal by
    # round-off, as a run's rows give them: the same numbers as one call per matrix
    angles = np.column_stack([RNG.uniform(-3.1, 3.1, 20), RNG.uniform(-1.5707, 1.5707, 20),
                              RNG.uniform(-3.1, 3.1, 20)])
    mats = np.array([kin.matrix_from_euler(*e) for e in angles])
    mats = (mats + 1e-12 * RNG.standard_normal(mats.shape)).reshape(4, 5, 3, 3)
    got = kin.euler_from_matrices(mats)
    assert got.shape == (4, 5, 3)
    each = np.array([[kin.euler_from_matrix(a) for a in row] for row in mats])
    assert np.array_equal(got, each)
    np.testing.assert_allclose(got.reshape(-1, 3), angles, atol=1e-10)
    assert kin.euler_from_matrices(mats[0, 0]).shape == (3,)


def test_relative_euler_round_trip():
    for _ in range(20):
        a_ref = rand_axes()
        rel = np.array([RNG.uniform(-3, 3), RNG.uniform(-1.5, 1.5), RNG.uniform(-3, 3)])
        a_body = kin.matrix_from_euler(*rel) @ a_ref  # body axes given in e_ref
        assert np.allclose(kin.relative_euler(a_ref, a_body), rel, atol=1e-12)


def test_euler_rates_to_omega_against_finite_differences():
    for _ in range(20):
        e = np.array([RNG.uniform(-3, 3), RNG.uniform(-1.4, 1.4), RNG.uniform(-3, 3)])
        rates = RNG.normal(size=3)
        a = kin.matrix_from_euler(*e)
        adot = (kin.matrix_from_euler(*(e + EPS * rates)) -
                kin.matrix_from_euler(*(e - EPS * rates))) / (2 * EPS)
        skew = -a.T @ adot  # rows of A turn as r' = w x r, so A' = -A [w]x
        w_inertial = np.array([skew[2, 1], skew[0, 2], skew[1, 0]])
        assert np.allclose(a @ w_inertial, kin.euler_rates_to_omega(e, rates), atol=1e-8)


def test_posture_round_trip_through_mujoco(occ):
    for root, root_joint in ((1, "free"), (2, "bowman"), (3, "free")):
        m = model.build_model(occ, root=root, root_joint=root_joint)
        d = mujoco.MjData(m)
        p = state.Posture.upright(occ)
        p.euler = RNG.uniform(-0.8, 0.8, p.euler.shape)
        p.euler_rates = RNG.normal(size=p.euler.shape)
        p.position = RNG.normal(size=3) * 0.1
        p.velocity = RNG.normal(size=3)
        p.neck = np.array([0.1, 0.3, -1.0])
        p.neck_rates = RNG.normal(size=3)
        state.apply(m, d, occ, p)
        back = state.read(m, d, occ)
        assert np.allclose(back["euler"], p.euler, atol=1e-12)
        assert np.allclose(back["position"][0], p.position, atol=1e-12)
        assert np.allclose(back["neck"], kin.neck_vector(*p.neck), atol=1e-12)
        mujoco.mj_forward(m, d)
        jp, jr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
        for k in range(occ.n + 1):
            body = f"element{k + 1}" if k < occ.n else "head"
            mujoco.mj_jacBody(m, d, jp, jr, m.body(body).id)
            w = kin.C @ (jr @ d.qvel)  # Bowman inertial components
            a = kin.matrix_from_euler(*p.euler[k])
            assert np.allclose(a @ w, kin.euler_rates_to_omega(p.euler[k], p.euler_rates[k]),
                               atol=1e-10)
            if k == 0:
                assert np.allclose(kin.C @ (jp @ d.qvel), p.velocity, atol=1e-10)


def test_body_euler_reads_back_the_postures_angles(occ):
    # record.body_euler (the accuracy tests' head angles) from qpos rows of known postures,
    # across a yaw wrap: made continuous, so the second row's yaw is near the first's
    from vom_mj.report.record import body_euler

    m = model.build_model(occ, root=1, root_joint="free")
    d = mujoco.MjData(m)
    rows, want = [], []
    for yaw in (3.1, 3.1 + 0.1):
        p = state.Posture.upright(occ)
        p.euler = RNG.uniform(-0.8, 0.8, p.euler.shape)
        p.euler[-1] = (yaw, 0.4, -0.3)
        state.apply(m, d, occ, p)
        rows.append(d.qpos.copy())
        want.append(p.euler[-1])
    got = body_euler(m, np.array(rows), "head")
    np.testing.assert_allclose(got, want, atol=1e-12)   # 3.2 rad, not 3.2 - 2 pi
    with pytest.raises(ValueError, match="no such body"):
        body_euler(m, np.array(rows), "hat")


# -- joint quantities: values with known answers ------------------------------------------------

def test_torso_joint_values():
    a0 = np.eye(3)
    b = np.eye(3)
    t, ell = 0.1, 0.3
    for pitch in (-0.4, 0.4):
        a = kin.matrix_from_euler(0.0, pitch, 0.0)
        assert kin.bending(a, b).value == pytest.approx(abs(pitch))
        theta = kin.heading(a, b, t, ell, t).value
        if pitch < 0:  # flexion: the upper mass centre is in front (0)
            assert abs(theta) < 1e-12
        else:  # extension: behind (180 deg)
            assert abs(abs(theta) - math.pi) < 1e-12
    a = kin.matrix_from_euler(0.0, 0.0, 0.3)  # upper element leans right
    assert kin.heading(a, b, t, ell, t).value == pytest.approx(math.pi / 2)
    yawed = kin.matrix_from_euler(0.25, 0.0, 0.0) @ a0  # lower body turned right of upper
    assert kin.twist(a0, yawed).value == pytest.approx(0.25)
    w0 = kin.torso_w(a0, b)
    assert kin.elastic_bending(kin.matrix_from_euler(0.0, 0.2, 0.1), b, w0).value == \
        pytest.approx(kin.bending(kin.matrix_from_euler(0.0, 0.2, 0.1), b).value)


def test_neck_values():
    s = kin.neck_vector(0.1, 0.3, 0.7)
    assert np.allclose(s, [0.1 * math.sin(0.3) * math.cos(0.7), 0.1 * math.sin(0.3) *
                           math.sin(0.7), -0.1 * math.cos(0.3)])
    assert kin.nt_bending(s).value == pytest.approx(0.3)
    assert kin.nt_heading(s).value == pytest.approx(0.7)
    assert kin.neck_length(s).value == pytest.approx(0.1)
    assert kin.nt_heading(np.array([0.0, 0.02, -0.1])).value == pytest.approx(math.pi / 2)
    chest = np.eye(3)
    upright = np.array([0.0, 0.0, -0.1])
    assert kin.nh_bending(chest, chest, upright).value == pytest.approx(0.0, abs=1e-12)
    flexed = kin.matrix_from_euler(0.0, -0.2, 0.0)  # head nodded forward
    assert kin.nh_bending(flexed, chest, upright).value == pytest.approx(0.2)
    assert kin.nh_heading(flexed, chest, upright).value == pytest.approx(0.0, abs=1e-12)
    turned = kin.matrix_from_euler(0.4, 0.0, 0.0)  # head turned right
    assert kin.head_twist(turned, chest).value == pytest.approx(0.4)
    c0 = kin.nh_c(chest, chest, upright)
    assert kin.nh_elastic(flexed, chest, upright, c0).value == pytest.approx(0.2)
    s0 = kin.neck_vector(0.1, 0.2, 0.0)
    assert kin.nt_elastic(kin.neck_vector(0.11, 0.5, 0.0), s0).value == pytest.approx(0.3)


# -- every gradient against finite differences --------------------------------------------------

TORSO = {
    "bending": lambda a, b: kin.bending(a, b),
    "heading": lambda a, b: kin.heading(a, b, 0.117, 0.288, 0.09),
    "twist": lambda a, b: kin.twist(a, b),
    "elastic_bending": lambda a, b: kin.elastic_bending(a, b, np.array([0.3, -0.2, 0.93]) /
                                                        np.linalg.norm([0.3, -0.2, 0.93])),
}


@pytest.mark.parametrize("name", sorted(TORSO))
def test_torso_gradients(name):
    f = TORSO[name]
    for _ in range(25):
        a, b = rand_axes(), rand_axes()
        wa, wb = RNG.normal(size=3) * 3, RNG.normal(size=3) * 3
        q = f(a, b)

        def value(t, a=a, b=b, wa=wa, wb=wb):
            return f(rotated(a, wa, t), rotated(b, wb, t)).value

        rate = fd(value)
        assert np.all(q.gs == 0)
        assert q.rate(wa - wb, np.zeros(3)) == pytest.approx(rate, rel=1e-6, abs=1e-8)


S0 = np.array([0.02, -0.03, -0.095])
C0 = np.array([0.1, 0.2, -0.97]) / np.linalg.norm([0.1, 0.2, -0.97])
NECK = {
    "length": lambda h, c, s: kin.neck_length(s),
    "nt_bending": lambda h, c, s: kin.nt_bending(s),
    "nt_heading": lambda h, c, s: kin.nt_heading(s),
    "nt_elastic": lambda h, c, s: kin.nt_elastic(s, S0),
    "nh_bending": lambda h, c, s: kin.nh_bending(h, c, s),
    "nh_heading": lambda h, c, s: kin.nh_heading(h, c, s),
    "nh_elastic": lambda h, c, s: kin.nh_elastic(h, c, s, C0),
    "head_twist": lambda h, c, s: kin.head_twist(h, c),
}


@pytest.mark.parametrize("name", sorted(NECK))
def test_neck_gradients(name):
    """Neck quantities: rate = g . (w_head - w_chest) + gs . sdot, s in e_1 components."""
    f = NECK[name]
    for _ in range(25):
        h, c = rand_axes(), rand_axes()
        s = RNG.normal(size=3) * 0.05 + np.array([0.0, 0.0, -0.1])
        wh, wc = RNG.normal(size=3) * 3, RNG.normal(size=3) * 3
        sdot = RNG.normal(size=3) * 0.5
        q = f(h, c, s)

        def value(t, h=h, c=c, s=s, wh=wh, wc=wc, sdot=sdot):
            return f(rotated(h, wh, t), rotated(c, wc, t), s + t * sdot).value

        assert q.rate(wh - wc, sdot) == pytest.approx(fd(value), rel=1e-6, abs=1e-8)


def test_straight_joint_has_zero_gradient_not_nan():
    a = np.eye(3)
    for q in (kin.bending(a, a), kin.twist(a, a), kin.elastic_bending(a, a, kin.torso_w(a, a)),
              kin.nt_bending(np.array([0.0, 0.0, -0.1])),
              kin.nt_elastic(np.array([0.0, 0.0, -0.1]), np.array([0.0, 0.0, -0.1]))):
        assert np.all(np.isfinite(q.g)) and np.all(np.isfinite(q.gs))


# -- the apex of a bending angle ----------------------------------------------------------------

def forward_rate(value, t=1e-7):
    """One-sided (t > 0) second-order difference of value(t) at t = 0: the rate just after."""
    return (4.0 * value(t) - value(2.0 * t) - 3.0 * value(0.0)) / (2.0 * t)


def _apex_cases(h, c, s, wh, wc, sdot):
    """name: (the quantity of (h, c, s), its apex resolution) of the four neck angles from an
    apex state (h, c, s) moving with (wh, wc, sdot)."""
    c0 = kin.nh_c(h, c, s)
    return {
        "nt_bending": (lambda h_, c_, s_: kin.nt_bending(s_),
                       lambda q: kin.apex_neck(q, s, sdot)),
        "nt_elastic": (lambda h_, c_, s_: kin.nt_elastic(s_, s),
                       lambda q: kin.apex_neck(q, s, sdot)),
        "nh_bending": (lambda h_, c_, s_: kin.nh_bending(h_, c_, s_),
                       lambda q: kin.apex_head(q, -h[2], c, s, wh - wc, sdot)),
        "nh_elastic": (lambda h_, c_, s_: kin.nh_elastic(h_, c_, s_, c0),
                       lambda q: kin.apex_head(q, h.T @ c0, c, s, wh - wc, sdot)),
    }


def _torso_apex_check(a, wa, wb, f):
    w_rel = wa - wb
    bare = f(a, a)
    assert bare.rate(w_rel, kin._Z3) == 0.0
    q = kin.apex_torso(bare, a[2], w_rel)
    expected = forward_rate(lambda t: f(rotated(a, wa, t), rotated(a, wb, t)).value)
    assert expected == pytest.approx(np.linalg.norm(np.cross(w_rel, a[2])), rel=1e-5)
    assert q.rate(w_rel, kin._Z3) == pytest.approx(expected, rel=1e-5)


def test_torso_angle_at_its_apex_takes_the_rate_just_after_it():
    """R_i and S_i from the apex (a = b, S's reference the posture itself) in motion: the
    resolved rate is the one-sided rate of the angle, |w_rel x k_a|, not the 0 of the bare
    gradient; away from the apex, or at rest, apex_torso changes nothing."""
    for _ in range(10):
        a = rand_axes()
        wa, wb = RNG.normal(size=3) * 3, RNG.normal(size=3) * 3
        w0 = kin.torso_w(a, a)
        _torso_apex_check(a, wa, wb, kin.bending)
        _torso_apex_check(a, wa, wb, lambda x, y, w0=w0: kin.elastic_bending(x, y, w0))
        off = kin.bending(a, rand_axes())
        assert kin.apex_torso(off, a[2], wa - wb) is off
        assert kin.apex_torso(kin.bending(a, a), a[2], np.zeros(3)).rate(wa - wb, kin._Z3) == 0.0


def test_neck_angles_at_their_apex_take_the_rate_just_after_them():
    """R, S at N-T and R', S' at N-H from their apex (upright neck, head aligned with the
    chest, references the posture itself) with the neck vector and the head in motion."""
    for _ in range(10):
        c = rand_axes()
        s = np.array([0.0, 0.0, -0.1])
        h = c.copy()  # -k_h along l/l: R' = 0
        wh, wc = RNG.normal(size=3) * 3, RNG.normal(size=3) * 3
        sdot = RNG.normal(size=3) * 0.5
        for name, (f, resolve) in _apex_cases(h, c, s, wh, wc, sdot).items():
            _neck_apex_check(name, f, resolve, h, c, s, wh, wc, sdot)


def _neck_apex_check(name, f, resolve, h, c, s, wh, wc, sdot):
    bare = f(h, c, s)
    assert bare.value == pytest.approx(0.0, abs=1e-7), name
    q = resolve(bare)
    expected = forward_rate(lambda t: f(rotated(h, wh, t), rotated(c, wc, t), s + t * sdot).value)
    assert expected > 1e-3, name
    assert q.rate(wh - wc, sdot) == pytest.approx(expected, rel=1e-5), name
