"""The generator: tree shape, geometry, and coordinate-free dynamics whatever the root."""

import mujoco
import numpy as np
import pytest

from vom_mj.laws import kinematics as kin
from vom_mj.model import mjcf as model
from vom_mj.occupant import geometry
from vom_mj.occupant import parameters as params
from vom_mj.report import results
from vom_mj.sim import simulate, state


@pytest.fixture(scope="module")
def occ():
    return params.default_occupant()


def _posture(occ, seed=0):
    rng = np.random.default_rng(seed)
    p = state.Posture.upright(occ)
    p.euler = rng.uniform(-0.2, 0.2, (occ.n + 1, 3))
    if occ.n >= 4:
        p.euler[3, 1] += np.pi / 2
    p.euler_rates = rng.uniform(-4, 4, (occ.n + 1, 3))
    p.position = np.array([0.1, -0.05, 0.2])
    p.velocity = np.array([1.0, 0.5, -0.3])
    p.neck = np.array([occ.neck.l_eq * 1.01, 0.3, -0.5])
    p.neck_rates = np.array([0.05, 1.0, 2.0])
    return p


def test_dof_counts(occ):
    """MuJoCo's dofs are as many as Bowman's generalized coordinates, N = 12 + 3(n - 1)."""
    for n in (1, 2, 3):
        assert model.build_model(occ.truncated(n)).nv == 12 + 3 * (n - 1)
    assert model.build_model(params.default_occupant(legs=True)).nv == 12 + 3 * 4


def test_joint_points_coincide(occ):
    """Both halves of every torso joint sit at one point, in any posture."""
    sim = simulate.Simulation(occ, _posture(occ))
    geo = geometry.geometry(occ)
    d = sim.d
    for i in range(occ.n - 1):
        a, b = sim.laws.layout.elements[i], sim.laws.layout.elements[i + 1]
        pa = d.xpos[a] + d.xmat[a].reshape(3, 3) @ (kin.C @ geo.joint_lower[i])
        pb = d.xpos[b] + d.xmat[b].reshape(3, 3) @ (kin.C @ geo.joint_upper[i])
        np.testing.assert_allclose(pa, pb, atol=1e-12)
    # Neck: N-H minus N-T is the neck vector in e_1.
    c1 = d.xmat[sim.laws.layout.elements[0]].reshape(3, 3)
    h = d.xmat[sim.laws.layout.head].reshape(3, 3)
    nt = d.xpos[sim.laws.layout.elements[0]] + c1 @ (kin.C @ geo.nt)
    nh = d.xpos[sim.laws.layout.head] + h @ (kin.C @ geo.nh)
    s, _ = sim.laws.layout.neck(d)
    np.testing.assert_allclose(kin.bowman_axes(c1.reshape(9)) @ (nh - nt), s, atol=1e-12)


def test_posture_round_trip(occ):
    p = _posture(occ, 3)
    sim = simulate.Simulation(occ, p)
    got = state.read(sim.m, sim.d, occ)
    np.testing.assert_allclose(got["euler"], p.euler, atol=1e-12)
    np.testing.assert_allclose(got["position"][0], p.position, atol=1e-12)
    np.testing.assert_allclose(got["neck"], kin.neck_vector(*p.neck), atol=1e-12)


@pytest.mark.parametrize("root,root_joint", [(1, "bowman"), (2, "free"), (3, "bowman"), (3, "free")])
def test_root_choice_gives_same_motion(occ, root, root_joint):
    """The dynamics are coordinate-free: re-rooting the tree changes nothing observable."""
    p = _posture(occ, 1)
    ref = simulate.Simulation(occ, p)
    alt = simulate.Simulation(occ, p, root=root, root_joint=root_joint)
    ra = results.histories(ref, ref.run(0.02), every=50)
    rb = results.histories(alt, alt.run(0.02), every=50)
    np.testing.assert_allclose(rb["euler"], ra["euler"], atol=1e-9)
    np.testing.assert_allclose(rb["position"], ra["position"], atol=1e-10)
    np.testing.assert_allclose(rb["neck"], ra["neck"], atol=1e-10)


def test_legs_model_loads_from_xml():
    occ5 = params.default_occupant(legs=True)
    xml = model.to_xml(occ5, forces="reference")
    m = mujoco.MjModel.from_xml_string(xml)
    assert m.nbody == 1 + 5 + 1
    geo = geometry.geometry(occ5)
    # The hip sits where the file says, not at Bowman's default (-t3, l3/2).
    np.testing.assert_allclose(geo.joint_lower[2], [occ5.hip[0], 0.0, occ5.hip[1]])


def test_bad_root(occ):
    with pytest.raises(ValueError, match="root = 4: allowed range is 1..3"):
        model.build_spec(occ, root=4)
    with pytest.raises(ValueError, match="root_joint"):
        model.build_spec(occ, root_joint="hinge")


@pytest.mark.parametrize("root,root_joint", [(1, "free"), (2, "bowman")])
def test_energy_and_momentum_against_body_jacobians(occ, root, root_joint):
    """results.energy_and_momentum (from cvel, vectorised over the bodies) against each body's
    own Jacobian at its origin (mj_jacBody), on a moving posture, re-rooted."""
    sim = simulate.Simulation(occ, _posture(occ, 2), root=root, root_joint=root_joint)
    sim.run(0.01)
    m, d = sim.m, sim.d
    mujoco.mj_forward(m, d)
    got = results.energy_and_momentum(sim)
    lay = sim.laws.layout
    jp, jr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
    p_tot, h_tot, p_abs, h_abs, gravity = np.zeros(3), np.zeros(3), 0.0, 0.0, 0.0
    for b in lay.elements + [lay.head]:
        mujoco.mj_jacBody(m, d, jp, jr, b)
        rot = d.xmat[b].reshape(3, 3)
        p = m.body_mass[b] * (jp @ d.qvel)
        h = np.cross(d.xpos[b], p) + rot @ np.diag(m.body_inertia[b]) @ rot.T @ (jr @ d.qvel)
        p_tot, h_tot = p_tot + p, h_tot + h
        p_abs, h_abs = p_abs + np.linalg.norm(p), h_abs + np.linalg.norm(h)
        gravity -= m.body_mass[b] * float(m.opt.gravity @ d.xpos[b])
    assert np.linalg.norm(p_tot) > 1.0 and np.linalg.norm(h_tot) > 0.1   # it moves
    np.testing.assert_allclose(got["P"], kin.C @ p_tot, rtol=0, atol=1e-12 * p_abs)
    np.testing.assert_allclose(got["H"], kin.C @ h_tot, rtol=0, atol=1e-12 * h_abs)
    assert got["P_abs"] == pytest.approx(p_abs, rel=1e-13)
    assert got["H_abs"] == pytest.approx(h_abs, rel=1e-13)
    assert got["gravity"] == pytest.approx(gravity, rel=1e-13)
    mv = np.zeros(m.nv)
    mujoco.mj_mulM(m, d, mv, d.qvel)
    assert got["kinetic"] == pytest.approx(0.5 * d.qvel @ mv, rel=1e-14)


def test_structure_keys_what_a_compiled_model_depends_on(occ):
    """occupant.geometry.structure: equal for occupants that differ only in laws (stops,
    elastic coefficients, inactive-to-inactive muscle changes, the neck's Kelvin element), and
    different for any change a compiled model or a kinematic result reads (an element's
    length, a mass, gravity, a neutral frame, the neck's rest length, a muscle made active).
    Compiled models and kinematic memos (model.mjcf.kinematic_model, the excitations' centres,
    frontal_rates) are kept by it."""
    import copy
    import dataclasses
    import pickle

    from vom_mj.occupant.geometry import structure

    def same(a, b) -> bool:
        return pickle.dumps(structure(a)) == pickle.dumps(structure(b))

    laws = copy.deepcopy(occ)
    laws.nt.stop_front *= 1.1
    laws.nh.elastic_bending_k = [2 * k for k in laws.nh.elastic_bending_k]
    laws.joints[0].stop_twist_k = [3 * k for k in laws.joints[0].stop_twist_k]
    laws.neck.k = [2 * k for k in laws.neck.k]
    assert same(occ, laws)
    changes = []
    for edit in (lambda o: setattr(o.elements[1], "length", o.elements[1].length * 1.01),
                 lambda o: setattr(o.head, "mass", o.head.mass * 1.01),
                 lambda o: setattr(o, "gravity_on", not o.gravity_on),
                 lambda o: setattr(o.joints[0], "neutral", (0.0, 0.1, 0.0)),
                 lambda o: setattr(o.neck, "l_eq", o.neck.l_eq * 1.01),
                 lambda o: setattr(o.nt, "muscle_bending",
                                   dataclasses.replace(o.nt.muscle_bending, a1=1.0, level=5.0))):
        o = copy.deepcopy(occ)
        edit(o)
        changes.append(same(occ, o))
    assert not any(changes), changes
    assert model.kinematic_model(laws) is model.kinematic_model(occ)
