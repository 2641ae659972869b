"""Ellipsoid-plane contact (vom_mj.laws.contact, plugins/contact/, vom_mj.model.contact): the
force-deflection and unloading curves of a quasi-static press, the generalized force against
the potential's gradient, plugin against reference, energy balance of a dropped ball, rest under
gravity, and bad configs refused naming the attribute. The expected numbers are written out here
(not taken from the module) so that a wrong formula in either path fails."""

from __future__ import annotations

import contextlib
import dataclasses
import math

import mujoco
import numpy as np
import pytest

from vom_mj.laws import contact as laws
from vom_mj.laws.contact import ContactLaws, ContactPair
from vom_mj.model import contact as model
from vom_mj.model import plugin

G = 9.81


def f_load(k, x):
    return k[0] * x + k[1] * x**2 + k[2] * x**3


def f_unload(k, s, q, x, dm):
    dp = s * dm
    return 0.0 if x <= dp else f_load(k, dm) * ((x - dp) / (dm - dp)) ** q


def random_quat(rng):
    q = rng.normal(size=4)
    return q / np.linalg.norm(q)


def quat_mat(q):
    out = np.zeros(9)
    mujoco.mju_quat2Mat(out, np.asarray(q, dtype=float) / np.linalg.norm(q))
    return out.reshape(3, 3)


def reach(pair, rot_body, normal_world):
    """sqrt(n' M n): how far the ellipsoid reaches from its centre along -n."""
    e = rot_body @ quat_mat(pair.quat)
    w = e.T @ normal_world
    return math.sqrt(float(np.dot(w, np.square(pair.semi_axes) * w)))


def free_body(spec, name, pos, mass=1.0, inertia=(0.02, 0.03, 0.04)):
    body = spec.worldbody.add_body(name=name, pos=list(pos))
    body.add_freejoint(name=name)
    body.mass = mass
    body.inertia = list(inertia)
    body.explicitinertial = True
    return body


def new_spec(h=1e-4, gravity=0.0):
    spec = mujoco.MjSpec()
    spec.option.timestep = h
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_RK4
    spec.option.gravity = [0.0, 0.0, -gravity]
    spec.option.enableflags |= mujoco.mjtEnableBit.mjENBL_ENERGY
    return spec


def rel(a, b, floor=0.0):
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), floor))


# ---------------------------------------------------------------------------------------------
# (1) quasi-static press: the loading and unloading curves, on both paths


PRESS = ContactPair("press", "ram", "world", semi_axes=(0.12, 0.08, 0.05),
                    stiffness=(2.0e4, 3.0e5, 4.0e7), quat=(0.9, 0.3, -0.2, 0.25),
                    center=(0.01, -0.02, 0.005), set_fraction=0.4, unload_exponent=4.0)
GAP, DEPTH, PERIOD, H_PRESS = 1e-3, 0.02, 0.2, 1e-4


def press_model(forces):
    """A ram on a vertical slide forced by vom.forcing along z(t) = -(GAP + DEPTH)(1 - cos(2 pi t
    / PERIOD))/2 into the floor and back; the ellipsoid starts GAP above it."""
    spec = new_spec(h=H_PRESS)
    top = reach(PRESS, np.eye(3), np.array([0.0, 0.0, 1.0]))
    ram = spec.worldbody.add_body(name="ram", pos=[0, 0, top + GAP - PRESS.center[2]])
    ram.add_joint(name="z", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, 0, 1])
    ram.mass, ram.inertia, ram.explicitinertial = 2.0, [0.01, 0.01, 0.01], True
    model.add_contacts(spec, [PRESS], forces=forces)
    t = np.arange(0.0, PERIOD + H_PRESS, H_PRESS / 2)
    a, w = (GAP + DEPTH) / 2, 2 * math.pi / PERIOD
    table = (t, -a * (1 - np.cos(w * t)), -a * w * np.sin(w * t), -a * w * w * np.cos(w * t))
    spec.activate_plugin(plugin.FORCING_NAME)
    forcing = spec.add_plugin(name="forcing", plugin_name=plugin.FORCING_NAME, active=True)
    forcing.config = plugin.forcing_config([table], [0.0])
    act = spec.add_actuator(name="forcing_z", target="z")
    act.trntype, act.gear[0], act.gainprm[0] = mujoco.mjtTrn.mjTRN_JOINT, 1.0, 0.0
    act.biastype = mujoco.mjtBias.mjBIAS_NONE
    act.plugin.plugin_name, act.plugin.name, act.plugin.active = plugin.FORCING_NAME, "forcing", True
    return spec.compile()


def run_press(forces):
    m = press_model(forces)
    d = mujoco.MjData(m)
    ref = ContactLaws(m, [PRESS])
    samples = []   # (depth, normal force, dmax held) before each step
    nefc = 0

    def sample():
        mujoco.mj_forward(m, d)
        if forces == "plugin":
            ch = model.contact_channels(m, d.sensordata)
            dm = float(model.largest_depths(m, d)[0])
            samples.append((float(ch["press.depth"]), float(ch["press.normal_force"]), dm))
        else:
            ev = ref.evaluate(d)
            samples.append((ev.pairs[0].depth, ev.pairs[0].normal_force, float(ref.dmax[0])))

    with ref.install() if forces == "reference" else contextlib.nullcontext():
        for _ in range(round(PERIOD / H_PRESS)):
            sample()
            nefc = max(nefc, d.nefc)
            mujoco.mj_step(m, d)
            if forces == "reference":
                ref.advance(d)
        sample()
    return np.array(samples), model.dissipated(m, d), nefc


@pytest.mark.parametrize("forces", ["plugin", "reference"])
def test_quasi_static_press_recovers_loading_and_unloading(forces):
    k, s, q = PRESS.stiffness, PRESS.set_fraction, PRESS.unload_exponent
    samples, dissipated, nefc = run_press(forces)
    assert nefc == 0
    depth, force, held = samples.T
    top = int(np.argmax(depth))
    dm = depth[top]
    assert abs(dm - DEPTH) < 1e-6                      # the ram went DEPTH into the floor
    # the held largest depth is the largest depth of the step ends so far (this state's too:
    # the step that reached it updated it)
    assert np.array_equal(held, np.maximum.accumulate(depth))
    load = (depth > 0) & (np.arange(depth.size) <= top)
    unload = (depth > s * dm + 1e-9) & (np.arange(depth.size) > top)
    assert load.sum() > 500 and unload.sum() > 500
    err_load = rel(force[load], f_load(k, depth[load]))
    err_unload = rel(force[unload], [f_unload(k, s, q, x, dm) for x in depth[unload]])
    assert err_load < 1e-9 and err_unload < 1e-9, (err_load, err_unload)
    # no force below the permanent set s dm, none above the floor
    assert np.all(force[(np.arange(depth.size) > top) & (depth <= s * dm)] == 0.0)
    assert np.all(force[depth == 0.0] == 0.0)
    # the loop's area is dissipated: V(dm) - f(dm) (1 - s) dm / (q + 1) (the hysteresis loss
    # is booked when a step raises dm, so no RK4 error enters: 2.4e-15 measured)
    loop = (k[0] * dm**2 / 2 + k[1] * dm**3 / 3 + k[2] * dm**4 / 4
            - f_load(k, dm) * (1 - s) * dm / (q + 1))
    assert abs(dissipated - loop) / loop < 1e-9, (dissipated, loop)


# ---------------------------------------------------------------------------------------------
# (2), (3): several pairs, rotated ellipsoids, both bodies moving


def scene(damping=0.0, friction=0.0, hysteresis=True, ramp=0.0):
    """A free plate with two bounded planes, three free ellipsoid bodies; e1 carries a second
    ellipsoid against the world floor (z = 0)."""
    s1, s2 = (0.3, 4.0) if hysteresis else (0.0, 3.0)
    return [
        ContactPair("p1", "e1", "plate", semi_axes=(0.09, 0.06, 0.04), stiffness=(3e4, 2e5, 5e6),
                    quat=(0.8, 0.1, 0.5, -0.3), center=(0.02, 0.0, -0.01), point=(0.0, 0.0, 0.05),
                    normal=(0.0, 0.1, 1.0), axis=(1.0, 0.0, 0.2), extent=(0.4, 0.3),
                    damping=damping, friction=friction, slip_velocity=0.01, set_fraction=s1,
                    unload_exponent=s2, damping_ramp=ramp),
        ContactPair("p2", "e2", "plate", semi_axes=(0.05, 0.07, 0.1), stiffness=(5e4, 0.0, 0.0),
                    quat=(0.3, -0.6, 0.2, 0.7), point=(0.1, 0.2, -0.05), normal=(0.3, -1.0, -0.2),
                    axis=(0.0, 0.0, 1.0), damping=0.5 * damping, friction=0.5 * friction),
        ContactPair("p3", "e3", "world", semi_axes=(0.1, 0.1, 0.06), stiffness=(1e4, 1e6, 0.0),
                    quat=(0.5, 0.5, 0.5, 0.5), damping=damping, friction=friction,
                    set_fraction=0.5 * s1, unload_exponent=2.0 if hysteresis else 3.0,
                    damping_ramp=0.5 * ramp),
        ContactPair("p4", "e1", "world", semi_axes=(0.03, 0.03, 0.03), stiffness=(2e4, 0.0, 1e8),
                    center=(-0.05, 0.04, 0.0), damping=damping, friction=friction),
    ]


def scene_model(pairs, forces="plugin"):
    spec = new_spec()
    for name in ("plate", "e1", "e2", "e3"):
        free_body(spec, name, (0.0, 0.0, 0.0))
    model.add_contacts(spec, pairs, forces=forces)
    return spec.compile()


def set_free(m, d, name, pos, quat, vel=None):
    j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)
    a, v = m.jnt_qposadr[j], m.jnt_dofadr[j]
    d.qpos[a:a + 3], d.qpos[a + 3:a + 7] = pos, quat
    if vel is not None:
        d.qvel[v:v + 6] = vel


def random_state(m, d, pairs, rng, vel=1.0):
    """The plate at a random pose; each of e1, e2, e3 placed so that its pair (p1, p2, p3)
    penetrates 1..15 mm at a random spot over the plane; random velocities."""
    pq = random_quat(rng)
    set_free(m, d, "plate", rng.uniform(-0.1, 0.1, 3), pq, rng.normal(scale=vel, size=6))
    rp = quat_mat(pq)
    plate = d.qpos[m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "plate")]:][:3]
    for pair in pairs[:3]:
        eq = random_quat(rng)
        re = quat_mat(eq)
        if pair.plane_body == "plate":
            _, n, u, v = pair.frames()
            nw, uw, vw = rp @ n, rp @ u, rp @ v
            p = plate + rp @ np.asarray(pair.point)
        else:
            nw, uw, vw, p = np.array([0, 0, 1.0]), np.array([1.0, 0, 0]), np.array([0, 1.0, 0]), 0
        delta = rng.uniform(1e-3, 15e-3)
        spot = p + rng.uniform(-0.2, 0.2) * uw + rng.uniform(-0.2, 0.2) * vw
        centre = spot + (reach(pair, re, nw) - delta) * nw
        set_free(m, d, pair.ellipsoid_body, centre - re @ np.asarray(pair.center), eq,
                 rng.normal(scale=vel, size=6))


def test_generalized_force_is_minus_the_potential_gradient():
    """c = mu = 0, no hysteresis: Q = -dV/dq by central differences (both paths)."""
    pairs = scene(hysteresis=False)
    m = scene_model(pairs)
    d = mujoco.MjData(m)
    ref = ContactLaws(m, pairs)
    rng = np.random.default_rng(7)
    worst = {"reference": 0.0, "plugin": 0.0}
    for _ in range(4):
        random_state(m, d, pairs, rng, vel=0.0)
        mujoco.mj_forward(m, d)
        q0 = d.qpos.copy()
        active = sum(p.normal_force > 0 for p in ref.evaluate(d).pairs)
        assert active >= 3
        q_ref, q_plugin = ref.evaluate(d).qfrc, d.qfrc_passive.copy()
        grad, grad_plugin = np.zeros(m.nv), np.zeros(m.nv)
        eps = 1e-6
        for i in range(m.nv):
            vals = []
            for sign in (1.0, -1.0):
                dq = np.zeros(m.nv)
                dq[i] = sign * eps
                d.qpos[:] = q0
                mujoco.mj_integratePos(m, d.qpos, dq, 1.0)
                mujoco.mj_forward(m, d)
                ch = model.contact_channels(m, d.sensordata)
                vals.append((ref.evaluate(d).energy,
                             sum(float(ch[f"{p.name}.energy"]) for p in pairs)))
            grad[i] = (vals[0][0] - vals[1][0]) / (2 * eps)
            grad_plugin[i] = (vals[0][1] - vals[1][1]) / (2 * eps)
        d.qpos[:] = q0
        worst["reference"] = max(worst["reference"], rel(q_ref, -grad))
        worst["plugin"] = max(worst["plugin"], rel(q_plugin, -grad_plugin))
    print(f"Q against -grad V: {worst}")
    assert worst["reference"] < 1e-7 and worst["plugin"] < 1e-7, worst


@pytest.mark.parametrize("ramp", [0.0, 0.01])
def test_plugin_matches_reference_at_random_states(ramp):
    pairs = scene(damping=80.0, friction=0.6, ramp=ramp)
    m = scene_model(pairs)
    d = mujoco.MjData(m)
    ref = ContactLaws(m, pairs)
    act = m.actuator_actadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR,
                                              model.DISSIPATION)]
    rng = np.random.default_rng(11)
    worst, seen = 0.0, {"unloading": 0, "loading": 0, "friction": 0}
    for _ in range(40):
        random_state(m, d, pairs, rng)
        dmax = rng.uniform(0.0, 0.02, len(pairs))
        model.largest_depths(m, d)[:] = dmax
        mujoco.mj_forward(m, d)
        ev = ref.evaluate(d, dmax=dmax)
        ch = model.contact_channels(m, d.sensordata)
        scale = max(1.0, float(np.max(np.abs(ev.qfrc))))
        worst = max(worst, float(np.max(np.abs(d.qfrc_passive - ev.qfrc))) / scale)
        for st in ev.pairs:
            for key, want in (("depth", st.depth), ("normal_force", st.normal_force),
                              ("friction_force", np.linalg.norm(st.friction)),
                              ("energy", st.energy)):
                worst = max(worst, abs(float(ch[f"{st.name}.{key}"]) - want) / max(1e-3, abs(want)))
            if st.normal_force > 0:
                i = [p.name for p in pairs].index(st.name)
                seen["unloading" if st.depth < dmax[i] else "loading"] += pairs[i].set_fraction > 0
                seen["friction"] += np.linalg.norm(st.friction) > 0
        worst = max(worst, abs(d.act_dot[act] - ev.dissipation_rate) / max(1.0, ev.dissipation_rate))
    print(f"plugin against reference: {worst:.3g}; active branches {seen}")
    assert worst < 1e-10, worst
    assert min(seen.values()) >= 10, seen


# ---------------------------------------------------------------------------------------------
# (4), (5): a ball under gravity


def ball_model(pair, mass=1.5, h=1e-4, height=0.05, forces="plugin", joint="free"):
    spec = new_spec(h=h, gravity=G)
    rise = reach(pair, np.eye(3), np.array([0.0, 0.0, 1.0]))
    if joint == "free":
        free_body(spec, "ball", (0.0, 0.0, rise + height - pair.center[2]), mass=mass)
    else:
        body = spec.worldbody.add_body(name="ball", pos=[0, 0, rise + height - pair.center[2]])
        body.add_joint(name="z", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, 0, 1])
        body.mass, body.inertia, body.explicitinertial = mass, [0.01, 0.01, 0.01], True
    model.add_contacts(spec, [pair], forces=forces)
    return spec.compile()


def test_dropped_ball_energy_balance():
    """T + U_gravity + E_el + dissipated = const (plugin path; damping, friction, hysteresis,
    a spinning, sliding, rotated ellipsoid). h = 2.5e-5 s: a penalty contact's onset and
    separation are kinks of the force (and the damper's onset a jump), which cost RK4 an O(h^2)
    error at each: the drift (over the energy dissipated) is 1.1e-6 at h = 1e-4 and 1.8e-7 at
    2.5e-5 for this case."""
    pair = ContactPair("floor", "ball", "world", semi_axes=(0.08, 0.06, 0.05),
                       stiffness=(2e4, 1e5, 1e7), quat=(0.9, 0.2, 0.3, 0.1), damping=15.0,
                       friction=0.4, slip_velocity=0.05, set_fraction=0.2, unload_exponent=3.5)
    h = 2.5e-5
    m = ball_model(pair, h=h)
    d = mujoco.MjData(m)
    d.qvel[:6] = [0.8, -0.3, 0.0, 2.0, -1.0, 3.0]
    mujoco.mj_forward(m, d)
    total = []
    for _ in range(round(0.3 / h)):
        ch = model.contact_channels(m, d.sensordata)
        total.append(d.energy[0] + d.energy[1] + float(ch["floor.energy"])
                     + model.dissipated(m, d))
        mujoco.mj_step(m, d)
        mujoco.mj_forward(m, d)
    total = np.array(total)
    exchanged = model.dissipated(m, d)
    assert exchanged > 0.5 and float(np.max(model.largest_depths(m, d))) > 1e-3
    drift = float(np.max(np.abs(total - total[0]))) / exchanged
    print(f"energy drift {drift:.3g} of {exchanged:.4f} J dissipated")
    assert drift < 1e-6, drift


@pytest.mark.parametrize("forces", ["plugin", "reference"])
def test_ball_at_rest_carries_its_weight(forces):
    mass = 2.0
    pair = ContactPair("floor", "ball", "world", semi_axes=(0.1, 0.1, 0.1),
                       stiffness=(1e4, 2e5, 3e6), quat=(0.7, 0.1, -0.4, 0.2), damping=300.0)
    m = ball_model(pair, mass=mass, h=1e-3, height=0.002, forces=forces, joint="slide")
    d = mujoco.MjData(m)
    ref = ContactLaws(m, [pair])
    with ref.install() if forces == "reference" else contextlib.nullcontext():
        for _ in range(1500):
            mujoco.mj_step(m, d)
        mujoco.mj_forward(m, d)
        ev = ref.evaluate(d)
    fn = ev.pairs[0].normal_force
    if forces == "plugin":
        fn = float(model.contact_channels(m, d.sensordata)["floor.normal_force"])
    k = pair.stiffness
    roots = np.roots([k[2], k[1], k[0], -mass * G])
    want = float(min(r.real for r in roots if abs(r.imag) < 1e-12 and r.real > 0))
    assert abs(fn - mass * G) / (mass * G) < 1e-9, fn
    assert abs(ev.pairs[0].depth - want) / want < 1e-9, (ev.pairs[0].depth, want)


# ---------------------------------------------------------------------------------------------
# (6) bad configs refused, naming the attribute


GOOD = {"name": "p", "ellipsoid_body": "ball", "plane_body": "world",
        "semi_axes": (0.1, 0.1, 0.1), "stiffness": (1e4, 0.0, 0.0)}


@pytest.mark.parametrize("change, key", [
    ({"semi_axes": (0.1, -0.1, 0.1)}, "semi_axes"),
    ({"normal": (0.0, 0.0, 0.0)}, "normal"),
    ({"stiffness": (0.0, 0.0, 0.0)}, "stiffness"),
    ({"stiffness": (-1.0, 0.0, 0.0)}, "stiffness"),
    ({"friction": -0.1}, "friction"),
    ({"axis": (0.0, 0.0, 2.0)}, "axis"),
    ({"slip_velocity": 0.0}, "slip_velocity"),
    ({"set_fraction": 1.0}, "set_fraction"),
    ({"stiffness": (1.0, 0.0, 1.0), "set_fraction": 0.5, "unload_exponent": 2.0},
     "unload_exponent"),
    ({"extent": (0.1, -1.0)}, "extent"),
    ({"damping": float("nan")}, "damping"),
])
def test_bad_pair_is_refused_naming_the_attribute(change, key):
    with pytest.raises(ValueError, match=rf"contact pair p: {key} = "):
        ContactPair(**{**GOOD, **change})


def test_unknown_body_is_refused():
    pair = ContactPair(**{**GOOD, "plane_body": "dashboard"})
    spec = new_spec()
    free_body(spec, "ball", (0, 0, 1))
    with pytest.raises(ValueError, match="plane_body = 'dashboard': no such body"):
        model.add_contacts(spec, [pair])


@pytest.mark.parametrize("key, value, expect", [
    ("semi_axes", "0.1 -0.1 0.1", "each must be > 0"),
    ("normal", "0 0 0", "non-zero"),
    ("stiffness", "0 0 0", "not all 0"),
    ("friction", "-0.5", "mu must be >= 0"),
    ("plane_body", "dashboard", "no body named 'dashboard'"),
    ("center", "1 2", "expected 3"),
    ("damping", "x", "not a number"),
    ("extent", "base64:abc", "base64"),
])
def test_plugin_refuses_bad_config_naming_the_attribute(key, value, expect):
    spec = new_spec()
    free_body(spec, "ball", (0, 0, 1))
    model.add_contacts(spec, [ContactPair(**GOOD)])
    instance = spec.plugins[0]
    cfg = dict(model.contact_config([ContactPair(**GOOD)]))
    cfg[key] = value
    instance.config = cfg
    with pytest.raises(ValueError) as err:
        mujoco.MjData(spec.compile())
    assert f"'{key}'" in str(err.value) and "vom.contact" in str(err.value) and expect in str(
        err.value), str(err.value)


def test_laws_module_functions_match_their_equations():
    """Spot values of the pure functions (the reference path's building blocks)."""
    k = (2.0, 3.0, 5.0)
    assert laws.loading_force(k, 0.5) == pytest.approx(2 * 0.5 + 3 * 0.25 + 5 * 0.125, rel=1e-15)
    assert laws.loading_potential(k, 0.5) == pytest.approx(
        2 * 0.25 / 2 + 3 * 0.125 / 3 + 5 * 0.0625 / 4, rel=1e-15)
    x = laws.support_point(np.zeros(3), np.eye(3), np.array([1.0, 2.0, 3.0]),
                           np.array([0.0, 0.0, 1.0]))
    assert np.allclose(x, [0, 0, -3.0], atol=1e-15)
    n = np.array([1.0, 1.0, 0.0]) / math.sqrt(2)
    x = laws.support_point(np.zeros(3), np.eye(3), np.array([1.0, 2.0, 3.0]), n)
    assert np.allclose(x, -np.array([1.0, 4.0, 0.0]) / math.sqrt(5), atol=1e-15)
    ft = laws.friction_force(0.5, 10.0, np.array([3.0, 4.0, 0.0]), 1e-9)
    assert np.allclose(ft, [-3.0, -4.0, 0.0], rtol=1e-12)


# ---------------------------------------------------------------------------------------------
# chained with the occupant's laws: the head against a world plane on both paths


def test_occupant_and_contact_chained_on_both_paths():
    """The occupant's reference Laws and ContactLaws hooked together (laws.contact.install)
    give the same accelerations and act rates as vom.occupant + vom.contact."""
    from vom_mj.laws import reference
    from vom_mj.model import mjcf
    from vom_mj.occupant import parameters

    occ = parameters.default_occupant()
    for mu in (occ.nt.muscle_bending, occ.nh.muscle_bending):
        mu.level = 5.0
    occ.validate()
    rng = np.random.default_rng(3)
    probe = mjcf.build_model(occ, forces="reference")
    d = mujoco.MjData(probe)
    mujoco.mj_integratePos(probe, d.qpos, rng.normal(scale=0.05, size=probe.nv), 1.0)
    d.qvel[:] = rng.normal(scale=1.0, size=probe.nv)
    d.act[:] = rng.normal(scale=20.0, size=probe.na)
    mujoco.mj_kinematics(probe, d)
    head = mujoco.mj_name2id(probe, mujoco.mjtObj.mjOBJ_BODY, "head")
    n = np.array([-0.8, 0.1, 0.3]) / np.linalg.norm([-0.8, 0.1, 0.3])
    pair = ContactPair("dash", "head", "world", semi_axes=(0.1, 0.08, 0.12),
                       stiffness=(3e4, 1e6, 0.0), quat=(0.95, 0.0, 0.3, 0.0), damping=60.0,
                       friction=0.5, slip_velocity=0.05, set_fraction=0.25, unload_exponent=2.5,
                       normal=tuple(n), axis=(0.0, 1.0, 0.0))
    centre, rot = d.xpos[head], d.xmat[head].reshape(3, 3)
    deepest = laws.support_point(centre, rot @ quat_mat(pair.quat), np.array(pair.semi_axes), n)
    pair = dataclasses.replace(pair, point=tuple(deepest + 0.01 * n))   # 10 mm deep
    refs = reference.References.of(probe, d, reference.Layout.of(probe, occ))

    spec = mjcf.build_spec(occ, forces="reference")
    model.add_contacts(spec, [pair], forces="reference")
    m_ref = spec.compile()
    spec = mjcf.build_spec(occ, forces="plugin", refs=refs)
    model.add_contacts(spec, [pair])
    m_plug = spec.compile()
    assert m_ref.na == m_plug.na == probe.na + 1

    out = {}
    for path, m in (("reference", m_ref), ("plugin", m_plug)):
        dd = mujoco.MjData(m)
        dd.qpos[:], dd.qvel[:], dd.act[:probe.na] = d.qpos, d.qvel, d.act
        contacts = ContactLaws(m, [pair])
        contacts.dmax[:] = 0.004
        if path == "plugin":
            model.largest_depths(m, dd)[:] = 0.004
            mujoco.mj_forward(m, dd)
        else:
            occupant = reference.Laws(m, occ, refs)
            with laws.install(contacts, occupant):
                mujoco.mj_forward(m, dd)
        out[path] = (dd.qacc.copy(), dd.act_dot.copy(), contacts.evaluate(dd).pairs[0])
    (qa, ra, st), (qb, rb, _) = out["plugin"], out["reference"]
    assert st.normal_force > 100.0 and np.linalg.norm(st.friction) > 10.0
    print(f"chained: qacc {rel(qa, qb):.3g}, act_dot {rel(ra, rb):.3g}")
    assert rel(qa, qb) < 1e-10 and rel(ra, rb) < 1e-10, (rel(qa, qb), rel(ra, rb))


def test_damping_ramp_makes_the_force_continuous_at_first_touch():
    """With a ramp the damper's share c (delta / ramp) delta_dot vanishes with the depth, so
    F_n -> 0 at first touch whatever the closing speed; beyond the ramp it is c delta_dot."""
    from vom_mj.laws.contact import normal_force

    c, rate, ramp = 300.0, 2.0, 0.004
    for delta in (1e-9, 1e-6, 1e-4):
        assert normal_force(1e4 * delta, c, rate, delta, ramp) == pytest.approx(
            1e4 * delta + c * rate * delta / ramp, rel=1e-12)
    assert normal_force(0.5, c, rate, 0.01, ramp) == pytest.approx(0.5 + c * rate, rel=1e-12)
    assert normal_force(0.0, c, rate, 1e-9, 0.0) == pytest.approx(c * rate, rel=1e-12)
