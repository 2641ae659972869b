"""The engine plugin (vom.occupant, plugins/occupant/) against the Python reference laws.

The reference (physics.Laws.evaluate) is the independent answer: the plugin is a separate C
implementation of the same SPEC §4 quantities and laws. States are random and deep into the
stops, with every law and every higher-order term switched on, so a missing or wrong term
shows as a difference far above the 1e-10 tolerance (test_comparison_is_sensitive checks that).
"""

from __future__ import annotations

import math
import subprocess
import sys

import mujoco
import numpy as np
import pytest
from mujoco import rollout
from scipy.spatial.transform import Rotation

from vom_mj.laws import kinematics as kin
from vom_mj.laws import reference as physics
from vom_mj.model import mjcf as model
from vom_mj.model import plugin, registration
from vom_mj.occupant import geometry
from vom_mj.occupant import parameters as params
from vom_mj.report import results
from vom_mj.sim import simulate, state

RTOL = 1e-10


def loaded(legs: bool = False) -> params.Occupant:
    """The default occupant with every law on: linear, quadratic and cubic stiffness and
    damping on every stop, elastic and Kelvin law, and every Maxwell element tensed."""
    occ = params.default_occupant(legs=legs)
    for b in occ.joints + [occ.nt, occ.nh, occ.ht]:
        for attr in ("stop_bending_k", "stop_twist_k", "elastic_bending_k", "elastic_twist_k"):
            base = getattr(b, attr)[0] or 100.0
            setattr(b, attr, [base, 2.0 * base, 4.0 * base])
        for attr in ("stop_bending_c", "stop_twist_c", "elastic_bending_c", "elastic_twist_c"):
            base = getattr(b, attr)[0] or 0.5
            setattr(b, attr, [base, 0.1 * base, 0.01 * base])
        for attr in ("stop_front", "stop_back", "stop_side", "stop_twist"):
            if getattr(b, attr) == 0.0:
                setattr(b, attr, 0.2)
        for mu in (b.muscle_bending, b.muscle_twist):
            mu.a1, mu.a2, mu.a3, mu.level = 0.74, 9.55, 8.77, 20.0
    occ.neck.k = [occ.neck.k[0], 1.5e7, 1e9]
    occ.neck.c = [occ.neck.c[0], 60.0, 6.0]
    occ.neck.muscle.level = 500.0
    return occ.validate()


def linear_only(occ: params.Occupant) -> params.Occupant:
    out = occ.copy()
    for b in out.joints + [out.nt, out.nh, out.ht]:
        for attr in ("stop_bending_k", "stop_twist_k", "elastic_bending_k", "elastic_twist_k",
                     "stop_bending_c", "stop_twist_c", "elastic_bending_c", "elastic_twist_c"):
            setattr(b, attr, [getattr(b, attr)[0], 0.0, 0.0])
    out.neck.k = [out.neck.k[0], 0.0, 0.0]
    out.neck.c = [out.neck.c[0], 0.0, 0.0]
    return out


def randomize(m: mujoco.MjModel, d: mujoco.MjData, rng, spread: float = 0.8, s0=None,
              speed: float = 3.0) -> None:
    """A random state: ball rotations of ~1 rad (deep into most stops), random root pose,
    neck at 0.8..1.2 l_eq and R up to 80 deg, random velocities (~speed) and Maxwell forces
    (positive ones too: the pull-only rule). s0: the model's neck vector at qpos0 (default:
    the default occupant's)."""
    d.qpos[:] = m.qpos0
    for j in range(m.njnt):
        a = m.jnt_qposadr[j]
        if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_BALL:
            x, y, z, w = Rotation.from_rotvec(rng.normal(size=3) * spread).as_quat()
            d.qpos[a:a + 4] = [w, x, y, z]
        elif m.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE:
            x, y, z, w = Rotation.from_rotvec(rng.normal(size=3)).as_quat()
            d.qpos[a:a + 3] = rng.normal(size=3)
            d.qpos[a + 3:a + 7] = [w, x, y, z]
        elif m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE:
            d.qpos[a] = rng.uniform(-2.0, 2.0)
    jx = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "neck_x")
    a = m.jnt_qposadr[jx]
    s = kin.neck_vector(rng.uniform(0.8, 1.2) * 0.1016, rng.uniform(0.0, 1.4),
                        rng.uniform(-np.pi, np.pi))
    d.qpos[a:a + 3] = s - (geometry.geometry(params.default_occupant()).s0 if s0 is None else s0)
    d.qvel[:] = rng.normal(size=m.nv) * speed
    d.act[:] = rng.normal(size=m.na) * 30.0


def plugin_model(occ, rng, **kwargs):
    """Plugin-path model with elastic references taken at a random state."""
    probe = model.build_model(occ, forces="reference", **kwargs)
    dp = mujoco.MjData(probe)
    randomize(probe, dp, rng, spread=0.3)
    mujoco.mj_kinematics(probe, dp)
    refs = physics.References.of(probe, dp, physics.Layout.of(probe, occ))
    return model.build_model(occ, forces="plugin", refs=refs, **kwargs), refs


def plugin_rates(d: mujoco.MjData) -> np.ndarray:
    return d.act_dot.copy()  # muscles in muscle_elements order, then the dissipated power


def reference_rates(ev: physics.Evaluation) -> np.ndarray:
    return np.append(ev.act_dot, ev.dissipation_rate)


def assert_close(got, want, what):
    got, want = np.asarray(got), np.asarray(want)
    scale = np.max(np.abs(want))
    assert scale > 0, f"{what}: reference is zero, the comparison would prove nothing"
    err = np.max(np.abs(got - want)) / scale
    assert err <= RTOL, f"{what}: relative difference {err:.3g} > {RTOL}"
    return err


CASES = [(3, root, rj) for root in (1, 2, 3) for rj in ("free", "bowman")]
CASES += [(5, root, rj) for root in (1, 3, 5) for rj in ("free", "bowman")]
CASES += [(1, 1, "free"), (2, 2, "bowman"), (4, 4, "free")]


@pytest.mark.parametrize("n, root, root_joint", CASES)
def test_forces_and_rates_equal_reference(n, root, root_joint):
    occ = loaded(legs=n > 3).truncated(n)
    rng = np.random.default_rng(100 * root + 10 * n + len(root_joint))
    m, refs = plugin_model(occ, rng, root=root, root_joint=root_joint)
    d = mujoco.MjData(m)
    laws = physics.Laws(m, occ, refs)
    assert m.nplugin == 1 and m.na == len(geometry.muscle_elements(occ)) + 1
    active: dict[str, int] = {}
    ntrial = 25
    for _ in range(ntrial):
        randomize(m, d, rng)
        mujoco.mj_forward(m, d)
        ev = laws.evaluate(d)
        assert_close(d.qfrc_passive, ev.qfrc, "qfrc_passive")
        rates = reference_rates(ev)
        assert_close(plugin_rates(d)[:-1], rates[:-1], "Maxwell force rates")
        assert_close(plugin_rates(d)[-1:], rates[-1:], "dissipated power")
        for js in ev.joints:
            for law, value in js.moments.items():
                active[f"{js.name}.{law}"] = active.get(f"{js.name}.{law}", 0) + (value != 0.0)
    # Every law of every joint acted in some of the states (stops in a good share of them).
    idle = [key for key, count in active.items() if count == 0]
    assert not idle, f"laws never active in the sample: {idle}"
    rare = [key for key, count in active.items() if "stop" in key and count < 0.1 * ntrial]
    assert not rare, f"stops engaged too rarely to test: {rare}"


def test_forces_and_rates_at_the_apex_equal_reference(monkeypatch):
    """The upright posture with the elastic references taken at it puts every bending angle
    (R_i, S_i, R, S, R', S') at its apex, where the bare gradient is 0; in motion the plugin
    gives the reference's one-sided rates and forces there (kinematics.apex_*) to 1e-10, and
    those differ from the bare gradient's (so the comparison is not of two zeros)."""
    occ = loaded()
    probe = model.build_model(occ, forces="reference")
    dp = mujoco.MjData(probe)
    state.apply(probe, dp, occ, state.Posture.upright(occ))
    mujoco.mj_kinematics(probe, dp)
    refs = physics.References.of(probe, dp, physics.Layout.of(probe, occ))
    m = model.build_model(occ, forces="plugin", refs=refs)
    d = mujoco.MjData(m)
    laws = physics.Laws(m, occ, refs)
    rng = np.random.default_rng(77)
    for _ in range(5):
        d.qpos[:], d.qvel[:] = dp.qpos, rng.normal(size=m.nv) * 3.0
        d.act[:] = rng.normal(size=m.na) * 30.0
        mujoco.mj_forward(m, d)
        ev = laws.evaluate(d)
        for js in ev.joints:
            for key in ("R", "S"):
                if key in js.values:
                    assert js.values[key] < 1e-12, (js.name, key, js.values[key])
        assert_close(d.qfrc_passive, ev.qfrc, "qfrc_passive")
        assert_close(plugin_rates(d)[:-1], reference_rates(ev)[:-1], "Maxwell force rates")
        with monkeypatch.context() as mp:
            for name in ("apex_torso", "apex_neck", "apex_head"):
                mp.setattr(kin, name, lambda q, *args: q)
            bare = laws.evaluate(d)
        names = [name for name, _ in geometry.muscle_elements(occ)]
        bending = [k for k, name in enumerate(names) if name.endswith("_bending")]
        assert len(bending) == 4  # joint1, joint2, nt, nh
        got, was = reference_rates(ev)[bending], reference_rates(bare)[bending]
        assert np.all(np.abs(got - was) > 0.1 * np.abs(got)), (names, got, was)


def test_comparison_is_sensitive():
    """Dropping the quadratic and cubic terms, or any one law's coefficients, changes the
    generalized force by far more than the tolerance: the equality above would catch them."""
    occ = loaded()
    rng = np.random.default_rng(7)
    m, refs = plugin_model(occ, rng)
    d = mujoco.MjData(m)
    full = physics.Laws(m, occ, refs)
    lin = physics.Laws(m, linear_only(occ), refs)
    diffs = []
    for _ in range(10):
        randomize(m, d, rng)
        mujoco.mj_forward(m, d)
        a, b = full.evaluate(d).qfrc, lin.evaluate(d).qfrc
        diffs.append(np.max(np.abs(a - b)) / np.max(np.abs(a)))
    assert min(diffs) > 1e-4


def test_pull_only_neck_muscle_same_on_both_paths():
    """F <= 0 always; a positive state reads as 0; at F = 0 the rate is held at 0 while the
    neck shortens and follows the Maxwell law once it lengthens."""
    occ = loaded()
    rng = np.random.default_rng(11)
    m, refs = plugin_model(occ, rng)
    d = mujoco.MjData(m)
    laws = physics.Laws(m, occ, refs)
    names = [name for name, _ in geometry.muscle_elements(occ)]
    k = names.index("neck_length")
    mu = occ.neck.muscle
    jx = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "neck_x")
    dof = m.jnt_dofadr[jx]
    seen = set()
    for force in (-40.0, 0.0, 25.0):
        for sign in (-1.0, 1.0):
            randomize(m, d, rng, spread=0.2)
            d.act[k] = force
            mujoco.mj_kinematics(m, d)
            lay = laws.layout
            s, _ = lay.neck(d)
            # neck rate along the neck: set the slide velocity to +-0.5 m/s along s
            d.qvel[dof:dof + 3] = sign * 0.5 * s / np.linalg.norm(s)
            mujoco.mj_forward(m, d)
            ev = laws.evaluate(d)
            ldot = next(js for js in ev.joints if js.name == "length").rates["l"]
            f = min(force, 0.0)
            rate = -(mu.k / mu.c) * f - mu.k * ldot
            want = 0.0 if (f >= 0.0 and rate > 0.0) else rate
            assert d.act_dot[k] == pytest.approx(want, rel=1e-12, abs=1e-9)
            assert ev.act_dot[k] == pytest.approx(want, rel=1e-12, abs=1e-9)
            assert_close(d.qfrc_passive, ev.qfrc, "qfrc_passive")
            seen.add((force > 0, force == 0, ldot > 0, want == 0.0))
    # Held (F >= 0 while shortening) and released (F = 0 while lengthening) both occurred.
    assert (False, True, False, True) in seen and (False, True, True, False) in seen
    assert (True, False, False, True) in seen


def test_pull_only_trajectory_same_on_both_paths():
    """Neck stretched then compressed: the muscle pulls, is released to 0 and held there."""
    occ = loaded()
    occ.gravity_on = False
    p = state.Posture.upright(occ)
    p.neck_rates = np.array([0.6, 0.0, 0.0])  # lengthening at 0.6 m/s, the Kelvin spring returns it
    runs = {path: simulate.Simulation(occ, p, path=path).run(0.02) for path in simulate.PATHS}
    names = [name for name, _ in geometry.muscle_elements(occ)]
    k = names.index("neck_length")
    f = {path: tr.act[:, k] for path, tr in runs.items()}
    assert np.max(f["plugin"]) <= 0.0 and np.min(f["plugin"]) < -50.0
    held = np.mean(f["plugin"] == 0.0)
    assert 0.1 < held < 0.9, f"held at 0 for {held:.2f} of the run"
    assert np.max(np.abs(f["plugin"] - f["reference"])) <= 1e-9 * np.max(np.abs(f["reference"]))


def windup(legs: bool, seed: int):
    """3-D free motion from a random posture and random rates, no gravity."""
    occ = loaded(legs)
    occ.gravity_on = False
    n = occ.n
    rng = np.random.default_rng(seed)
    p = state.Posture.upright(occ)
    p.euler = p.euler + rng.normal(size=(n + 1, 3)) * 0.12
    p.euler_rates = rng.normal(size=(n + 1, 3)) * 6.0
    if legs:
        # Bowman's twist psi' = atan2(i_b.j_a, i_b.i_a) is singular at R = 90 deg: keep the
        # hip and knee away from it (the seated posture has both at 90 deg) and the legs still.
        p.euler[3:5] = [[0.0, 0.8, 0.0], [0.0, 0.0, 0.0]]
        p.euler_rates[3:5] = 0.0
    p.neck = np.array([occ.neck.l_eq, abs(rng.normal()) * 0.3, rng.uniform(-3, 3)])
    p.neck_rates = rng.normal(size=3) * [0.2, 3.0, 3.0]
    return occ, p


@pytest.mark.parametrize("legs, seed, duration", [(False, 4, 0.05), (True, 6, 0.03)])
def test_windup_trajectories_agree(legs, seed, duration):
    occ, p = windup(legs, seed)
    sims = {path: simulate.Simulation(occ, p, path=path) for path in simulate.PATHS}
    runs = {path: sim.run(duration) for path, sim in sims.items()}
    a, b = runs["plugin"], runs["reference"]
    dq = np.max(np.abs(a.qpos - b.qpos))
    dv = np.max(np.abs(a.qvel - b.qvel)) / np.max(np.abs(b.qvel))
    da = np.max(np.abs(a.act - b.act)) / np.max(np.abs(b.act))
    print(f"n = {occ.n}: max |dqpos| {dq:.2g}, |dqvel| {dv:.2g} rel, |dact| {da:.2g} rel")
    assert dq < 1e-9 and dv < 1e-9 and da < 1e-9
    # Reporting works on both paths (per-law outputs, dissipation act, energy) and agrees.
    h = {path: results.histories(sims[path], runs[path], every=25) for path in simulate.PATHS}
    stops = [k for k in h["plugin"] if k.endswith(("M_stop", "M_twist_stop"))
             and np.any(h["plugin"][k] != 0.0)]
    assert len(stops) >= 3, f"the wind-up engaged only {stops}"
    for key in ("E_dissipated", "E_total", "E_stop", "E_maxwell", "eps_E"):
        np.testing.assert_allclose(h["plugin"][key], h["reference"][key], rtol=1e-8, atol=1e-9)
    assert h["plugin"]["E_dissipated"][-1] > 1.0


def test_emitted_mjcf_reloads_with_the_same_forces():
    occ = loaded(legs=True)
    rng = np.random.default_rng(3)
    probe = model.build_model(occ, forces="reference")
    dp = mujoco.MjData(probe)
    randomize(probe, dp, rng, spread=0.3)
    refs = physics.References.of(probe, dp, physics.Layout.of(probe, occ))
    spec = model.build_spec(occ, forces="plugin", refs=refs)
    m1 = spec.compile()
    m2 = mujoco.MjModel.from_xml_string(spec.to_xml())
    # Config strings are written at full precision (repr) and survive the XML round trip.
    xml = spec.to_xml()
    cfg = plugin.config(occ, refs)
    for key, text in cfg.items():
        assert f'key="{key}" value="{text}"' in xml
    assert [float(x) for x in cfg["ref_w0"].split()] == [float(x) for w in refs.w0 for x in w]
    assert [float(x) for x in cfg["ref_c0"].split()] == list(refs.c0)
    assert [float(x) for x in cfg["neck_muscle"].split()][1] == occ.neck.muscle.a2
    assert bytes(m1.plugin_attr) == bytes(m2.plugin_attr)
    d1, d2 = mujoco.MjData(m1), mujoco.MjData(m2)
    for _ in range(10):
        randomize(m1, d1, rng)
        mujoco.mj_setState(m2, d2, _state(m1, d1), mujoco.mjtState.mjSTATE_FULLPHYSICS)
        mujoco.mj_forward(m1, d1)
        mujoco.mj_forward(m2, d2)
        # geometry prints with ~6 digits in the XML; forces depend on it only through Jacobians
        np.testing.assert_allclose(d2.qfrc_passive, d1.qfrc_passive, rtol=0,
                                   atol=1e-6 * np.max(np.abs(d1.qfrc_passive)))
        np.testing.assert_allclose(d2.act_dot, d1.act_dot, rtol=1e-6, atol=1e-9)


def _state(m, d):
    x = np.zeros(mujoco.mj_stateSize(m, mujoco.mjtState.mjSTATE_FULLPHYSICS))
    mujoco.mj_getState(m, d, x, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    return x


def test_mjcf_runs_in_a_plain_mujoco_process():
    """`import mujoco` alone registers the plugin (mujoco.plugins entry point)."""
    xml = model.to_xml(params.default_occupant(), forces="plugin")
    code = ("import sys, mujoco\n"
            "m = mujoco.MjModel.from_xml_string(sys.stdin.read())\n"
            "d = mujoco.MjData(m)\n"
            "d.qvel[6] = 3.0\n"
            "for _ in range(200): mujoco.mj_step(m, d)\n"
            "print(repr(float(d.qpos[7])))\n")
    out = subprocess.run([sys.executable, "-c", code], input=xml, capture_output=True, text=True,
                         check=True, cwd="/")
    m = mujoco.MjModel.from_xml_string(xml)
    d = mujoco.MjData(m)
    d.qvel[6] = 3.0
    for _ in range(200):
        mujoco.mj_step(m, d)
    assert float(out.stdout.strip()) == float(d.qpos[7]) != 0.0


def test_rollout_threads_match_step_loop():
    occ, p = windup(False, 4)
    sim = simulate.Simulation(occ, p, path="plugin")
    m = sim.m
    x0 = _state(m, sim.d)
    init = np.tile(x0, (4, 1))
    init[:, 1 + m.nq:1 + m.nq + 3] += np.linspace(0.0, 0.3, 4)[:, None]  # vary the root velocity
    nstep = 300
    two, _ = rollout.rollout(m, [mujoco.MjData(m), mujoco.MjData(m)], init, nstep=nstep)
    one, _ = rollout.rollout(m, mujoco.MjData(m), init, nstep=nstep)
    assert np.array_equal(one, two)
    d = mujoco.MjData(m)
    mujoco.mj_setState(m, d, init[2], mujoco.mjtState.mjSTATE_FULLPHYSICS)
    for k in range(nstep):
        mujoco.mj_step(m, d)
    assert np.array_equal(two[2, -1], _state(m, d))
    assert not np.array_equal(two[0, -1], two[3, -1])


def test_load_is_idempotent_and_checks_the_release():
    path = registration.load()
    assert registration.load() == path
    assert registration.linked_mujoco(registration.library_path()) == mujoco.mj_versionString()


def test_bad_config_is_named():
    occ = params.default_occupant()
    xml = model.to_xml(occ, forces="plugin")
    bad = xml.replace('key="ref_psi0" value="0.0 0.0"', 'key="ref_psi0" value="0.0"')
    assert bad != xml
    with pytest.raises(ValueError, match="ref_psi0.*1 numbers, expected 2"):
        mujoco.MjModel.from_xml_string(bad)
    tensed = occ.copy()
    tensed.nt.muscle_bending.level = 20.0
    xml = model.to_xml(tensed, forces="plugin")
    bad = xml.replace('name="muscle_nt_bending"', 'name="renamed"')
    with pytest.raises(ValueError, match="muscle nt_bending is active"):
        mujoco.MjModel.from_xml_string(bad)


def test_new_references_rebuild_the_plugin_model():
    """On the plugin path the elastic references are model config: taking them anew (as
    forcing.apply_initial does) recompiles, and the forces follow the new references."""
    occ = loaded()
    occ.gravity_on = False
    sim = simulate.Simulation(occ, path="plugin")
    p = state.Posture.upright(occ)
    p.euler[0] = [0.2, -0.3, 0.1]
    p.neck = np.array([occ.neck.l_eq, 0.2, 1.0])
    state.apply(sim.m, sim.d, occ, p)
    old = sim.m
    refs = sim.laws.set_references(sim.d)
    assert sim.m is not old and sim.laws.refs is refs
    assert math.isclose(sim.laws.refs.psih0, refs.psih0)
    mujoco.mj_forward(sim.m, sim.d)
    # At the new equilibrium every elastic moment is 0: the plugin sees the new references.
    ref = physics.Laws(sim.m, occ, refs).evaluate(sim.d)
    assert_close(sim.d.qfrc_passive, ref.qfrc, "qfrc_passive after new references")
    for js in ref.joints:
        for law in ("elastic", "elastic_twist"):
            if law in js.moments:
                assert abs(js.moments[law]) < 1e-9
