"""Exact forcing in C (plugin vom.forcing, plugins/forcing/forcing.c) against the Python forcing.

The independent answer is vom_mj.sim.forcing's mjcb_control (the same generalized force solved in
Python with MuJoCo's mj_solveM at each RK4 stage, evaluating the prescription exactly at the
stage time), and the prescription itself for the forced coordinates. Runs are short (20-30 ms):
the occupant amplifies a 1e-13 velocity perturbation to ~1e-10 over 200 ms of a side impact, so
longer runs would only measure that sensitivity.
"""

from __future__ import annotations

import contextlib
import math
import subprocess
import sys

import mujoco
import numpy as np
import pytest
from click.testing import CliRunner
from mujoco import rollout

from vom_mj.model import mjcf as model
from vom_mj.model import plugin
from vom_mj.occupant import parameters as params
from vom_mj.sim import simulate
from vom_mj.sim.forcing import Forcing, root_element
from vom_mj.sim.prescription import Constant, ForcingError, Function, SplineTable, Table
from vom_mj.verify import forcing as vf

H = 1e-4
FULL = mujoco.mjtState.mjSTATE_FULLPHYSICS


@pytest.fixture(scope="module")
def occ():
    return params.default_occupant()


def _damped(rate0: float, w: float, zeta: float, base: float = 0.0) -> Function:
    """theta = base + (rate0/wd) e^(-zeta w t) sin(wd t) and its derivatives (the frontal
    run's pitch surrogate)."""
    wd = w * math.sqrt(1 - zeta * zeta)
    s = zeta * w

    def q(t):
        return base + rate0 / wd * np.exp(-s * t) * np.sin(wd * t)

    def qd(t):
        return rate0 / wd * np.exp(-s * t) * (wd * np.cos(wd * t) - s * np.sin(wd * t))

    def qa(t):
        return rate0 / wd * np.exp(-s * t) * ((s * s - wd * wd) * np.sin(wd * t)
                                              - 2 * s * wd * np.cos(wd * t))

    return Function(q, qd, qa, "damped sine")


def chest_six(_occ) -> Forcing:
    """Side-impact-like: the chest forced in all six coordinates by analytic functions, with a
    lateral velocity, a roll and enough motion to drive the neck."""
    f = vf.trajectory_forcing(1, scale=0.6)
    y = Function(lambda t: -8.5 * t + 0.9 * (1 - np.cos(40 * t)) / 40 ** 2 * 200,
                 lambda t: -8.5 + 0.9 * np.sin(40 * t) / 40 * 200,
                 lambda t: 0.9 * np.cos(40 * t) * 200)
    f.prescriptions["y"] = y
    return f


def pitch_only(_occ) -> Forcing:
    """Frontal-like: element 2's pitch alone."""
    return Forcing({"pitch": _damped(-12.0, 12.0, 0.9, base=-0.05)}, element=2)


def tables(occ) -> Forcing:
    """Tables whose knots do not fall on the stage times (1.3 ms apart), a smoothing-spline
    table of q alone, and a constant, on element 2."""
    t = np.arange(0.0, 0.0601, 0.0013)
    th = _damped(-10.0, 15.0, 0.5)
    q, qd, qa = th.sample(t)
    tz = np.linspace(0.0, 0.06, 61)
    z = 0.3 + 0.01 * np.sin(30 * tz) + 0.002 * np.cos(77 * tz)
    return Forcing({"pitch": Table(t, q, qd, qa), "z": SplineTable(tz, z, lam=1e-9),
                    "neck_z": Constant(-occ.neck.l_eq * 1.01), "yaw": 0.0}, element=2)


CASES = {"chest_six": chest_six, "pitch_only": pitch_only, "tables": tables}


def _sims(occ, make, duration=0.03, **kwargs):
    f = make(occ)
    posture = vf.trajectory_posture(occ)
    posture.euler[occ.n] = np.radians([2.0, -8.0, 2.0])
    out = {}
    for how in ("native", "python"):
        sim = f.simulation(occ, posture, timestep=H, forcing_path=how, **kwargs)
        hooks = []
        traj = sim.run(duration, progress=lambda _n, seen=hooks: seen.append(
            mujoco.get_mjcb_control()))
        out[how] = (sim, traj)
        assert sim.forcing_native == (how == "native")
        # the native run calls no Python forcing at any step; the Python one does
        assert all((h is None) == (how == "native") for h in hooks)
    return f, out


@pytest.mark.parametrize("case", list(CASES))
def test_native_matches_python_forcing(occ, case):
    f, out = _sims(occ, CASES[case])
    (ns, nt), (ps, pt) = out["native"], out["python"]
    assert ns.m.nu == ps.m.nu + len(f.names) and ps.forcing_outputs is None
    motion = np.max(np.ptp(nt.qpos, axis=0))
    assert motion > 0.05                                    # real motion (rad, m)
    assert np.max(np.abs(nt.qpos - pt.qpos)) < 1e-12
    assert np.max(np.abs(nt.qvel - pt.qvel)) < 1e-10
    assert np.max(np.abs(nt.act - pt.act)) < 1e-9
    # force history (reports) from the actuator forces on the native path
    a = f.force_history(ns, nt, every=25)
    b = f.force_history(ps, pt, every=25)
    for key in b:
        scale = np.max(np.abs(b[key])) + 1e-300
        assert np.max(np.abs(a[key] - b[key])) <= 1e-9 * scale, key
    assert all(np.max(np.abs(a[f"Q_{n}"])) > 1.0 for n in f.names if n in ("y", "roll", "pitch"))


def test_native_matches_python_with_applied_forces(occ):
    """Other forces on the forced model (xfrc_applied on element 2, qfrc_applied on a neck
    slide) enter the solve as they do in Python. (Not on the head: its slides and ball make it
    a free body relative to the chest, so a load on it does not reach the forced chest.)"""
    f = chest_six(occ)
    p = vf.trajectory_posture(occ)
    runs = []
    for how in ("native", "python"):
        sim = f.simulation(occ, p, timestep=H, forcing_path=how)
        body = mujoco.mj_name2id(sim.m, mujoco.mjtObj.mjOBJ_BODY, "element2")
        sim.d.xfrc_applied[body] = [40.0, -25.0, 30.0, 2.0, -1.5, 1.0]
        neck_y = sim.m.jnt_dofadr[mujoco.mj_name2id(sim.m, mujoco.mjtObj.mjOBJ_JOINT, "neck_y")]
        sim.d.qfrc_applied[neck_y] = 30.0
        runs.append(sim.run(0.02))
    free = f.simulation(occ, p, timestep=H).run(0.02)    # the same without the loads
    assert np.max(np.abs(runs[0].qpos - free.qpos)) > 1e-4
    assert np.max(np.abs(runs[0].qpos - runs[1].qpos)) < 1e-12


def test_other_actuators_enter_the_solve(occ):
    """A built-in motor on a free dof (force-limited, so MuJoCo clamps it after the plugins
    ran) and one on a forced dof: the C forcing takes their clamped forces, as the Python
    forcing does through qfrc_actuator."""
    f = chest_six(occ)
    sim = f.simulation(occ, vf.trajectory_posture(occ), timestep=H, forcing_path="python")
    nstep = 200
    runs = []
    for native in (True, False):
        spec = model.build_spec(occ, root=1, root_joint="bowman", timestep=H, forces="plugin",
                                refs=sim.laws.refs)
        for target, limit in (("neck_y", 25.0), ("root_roll", 1e9)):
            motor = spec.add_actuator(name=f"motor_{target}", target=target)
            motor.trntype = mujoco.mjtTrn.mjTRN_JOINT
            motor.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
            motor.forcerange = [-limit, limit]
        if native:
            plugin.add_forcing(spec, f, nstep * H, model=sim.m)
        m = spec.compile()
        d = mujoco.MjData(m)
        d.qpos[:], d.qvel[:] = sim.d.qpos, sim.d.qvel
        ids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, f"motor_{t}")
               for t in ("neck_y", "root_roll")]
        d.ctrl[ids] = [40.0, 15.0]                          # the first is clamped to 25 N
        hold = type("Hold", (), {"m": m, "d": d})()
        with (f.install(hold) if not native else contextlib.nullcontext()):
            out = np.empty((nstep, m.nq))
            for k in range(nstep):
                mujoco.mj_step(m, d)
                out[k] = d.qpos
        runs.append(out)
        if native:
            assert d.actuator_force[ids[0]] == 25.0
    assert np.max(np.abs(runs[0] - runs[1])) < 1e-12


@pytest.mark.parametrize("case", ["chest_six", "pitch_only"])
def test_forced_coordinates_follow_the_prescription(occ, case):
    f, out = _sims(occ, CASES[case])
    sim, traj = out["native"]
    dev = f.deviation(sim.m, traj)
    assert max(v[0] for v in dev.values()) < 1e-12
    assert max(v[1] for v in dev.values()) < 1e-9


def test_run_in_parts_equals_one_run(occ):
    """The native model is rebuilt (longer tables) when a run goes past its horizon: the
    state carries over and the motion is the same as one run."""
    f = chest_six(occ)
    p = vf.trajectory_posture(occ)
    one = f.simulation(occ, p, timestep=H)
    a = one.run(0.02)
    two = f.simulation(occ, p, timestep=H)
    b1 = two.run(0.01)
    m_first = two.m
    b2 = two.run(0.01)
    assert two.m is not m_first
    np.testing.assert_array_equal(np.vstack([b1.qpos, b2.qpos[1:]]), a.qpos)


def model_root(sim):
    return root_element(sim.m)


def _forced_model(sim, forcing, horizon):
    """The sweep's construction: occupant spec + add_forcing, compiled; its initial state."""
    spec = model.build_spec(sim.occ, root=model_root(sim), root_joint="bowman", timestep=H,
                            forces="plugin", refs=sim.laws.refs)
    names = plugin.add_forcing(spec, forcing, horizon, model=sim.m)
    m = spec.compile()
    d = mujoco.MjData(m)
    d.qpos[:], d.qvel[:], d.act[:] = sim.d.qpos, sim.d.qvel, sim.d.act
    x0 = np.empty(mujoco.mj_stateSize(m, FULL))
    mujoco.mj_getState(m, d, x0, FULL)
    return spec, m, x0, names


def _steps(m, x0, nstep):
    d = mujoco.MjData(m)
    mujoco.mj_setState(m, d, x0, FULL)
    out = np.empty((nstep + 1, m.nq))
    out[0] = d.qpos
    for k in range(nstep):
        mujoco.mj_step(m, d)
        out[k + 1] = d.qpos
    return out


def test_add_forcing_model_is_the_simulation_model(occ):
    f = chest_six(occ)
    sim = f.simulation(occ, vf.trajectory_posture(occ), timestep=H)
    _spec, m, x0, names = _forced_model(sim, f, 0.02)
    assert names == [f"forcing_{n}" for n in f.names]
    traj = sim.run(0.02)
    np.testing.assert_array_equal(_steps(m, x0, 200), traj.qpos)


def test_rollout_threads_match_the_step_loop(occ):
    f = chest_six(occ)
    sim = f.simulation(occ, vf.trajectory_posture(occ), timestep=H)
    nstep = 150
    _spec, m, x0, _ = _forced_model(sim, f, nstep * H)
    init = np.tile(x0, (4, 1))
    head = 1 + m.nq + m.nv - 3           # the head's angular velocity (not forced)
    init[:, head:head + 3] += np.linspace(0.0, 2.0, 4)[:, None]
    assert mujoco.get_mjcb_control() is None
    two, _ = rollout.rollout(m, [mujoco.MjData(m), mujoco.MjData(m)], init, nstep=nstep)
    one, _ = rollout.rollout(m, mujoco.MjData(m), init, nstep=nstep)
    np.testing.assert_array_equal(one, two)
    loop = _steps(m, init[3], nstep)
    np.testing.assert_array_equal(two[3, :, 1:1 + m.nq], loop[1:])
    assert not np.array_equal(two[0, -1], two[3, -1])
    # every case keeps the forced coordinates on the prescription
    dofs = f.dofs(m)
    q, _, _ = f.table(np.arange(1, nstep + 1) * H)
    for k, dof in enumerate(dofs):
        assert np.max(np.abs(two[:, :, 1 + dof.qpos] - dof.offset - q[:, k])) < 1e-12


def test_mjcf_reloads_and_runs_in_a_plain_mujoco_process(occ):
    f = chest_six(occ)
    sim = f.simulation(occ, vf.trajectory_posture(occ), timestep=H)
    nstep = 200
    spec, m1, x0, _ = _forced_model(sim, f, nstep * H)
    xml = spec.to_xml()
    m2 = mujoco.MjModel.from_xml_string(xml)
    assert bytes(m1.plugin_attr) == bytes(m2.plugin_attr)    # the tables survive exactly
    a, b = _steps(m1, x0, nstep), _steps(m2, x0, nstep)
    # geometry prints with ~6 digits in XML, so the free motion differs at that level...
    assert np.max(np.abs(a - b)) < 1e-4
    # ...while the forced coordinates still follow the prescription to round-off
    q, _, _ = f.table(np.arange(nstep + 1) * H)
    for k, dof in enumerate(f.dofs(m2)):
        assert np.max(np.abs(b[:, dof.qpos] - dof.offset - q[:, k])) < 1e-12
    code = ("import sys, mujoco, numpy as np\n"
            "m = mujoco.MjModel.from_xml_string(sys.stdin.read().split('\\n#STATE\\n')[0])\n"
            "d = mujoco.MjData(m)\n"
            f"x = np.array([float(v) for v in {[repr(float(v)) for v in x0]!r}])\n"
            "mujoco.mj_setState(m, d, x, mujoco.mjtState.mjSTATE_FULLPHYSICS)\n"
            f"for _ in range({nstep}): mujoco.mj_step(m, d)\n"
            "print(' '.join(repr(float(v)) for v in d.qpos))\n")
    out = subprocess.run([sys.executable, "-c", code], input=xml, capture_output=True, text=True,
                         check=True, cwd="/")
    np.testing.assert_array_equal(np.array([float(v) for v in out.stdout.split()]), b[-1])


def test_forcing_sensors_record_the_loads_in_rollout(occ):
    f = chest_six(occ)
    sim = f.simulation(occ, vf.trajectory_posture(occ), timestep=H)
    spec = model.build_spec(occ, root=1, root_joint="bowman", timestep=H, forces="plugin",
                            refs=sim.laws.refs)
    names = plugin.add_forcing(spec, f, 0.011, model=sim.m, sensors=True)
    m = spec.compile()
    d = mujoco.MjData(m)
    d.qpos[:], d.qvel[:] = sim.d.qpos, sim.d.qvel
    x0 = np.empty(mujoco.mj_stateSize(m, FULL))
    mujoco.mj_getState(m, d, x0, FULL)
    _, sens = rollout.rollout(m, mujoco.MjData(m), x0[None], nstep=110)
    traj = sim.run(0.011)
    loads = f.force_history(sim, traj, every=10)
    adr = [m.sensor_adr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SENSOR, n)] for n in names]
    got = sens[0, ::10][:, adr]                      # sensors of step k: time k h
    want = np.column_stack([loads[f"Q_{n}"] for n in f.names])[:got.shape[0]]
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9)
    assert np.max(np.abs(want)) > 100.0


def test_decimal_base64_and_numeric_tables_read_the_same(occ):
    f = pitch_only(occ)
    sim = f.simulation(occ, vf.trajectory_posture(occ), timestep=H)
    spec, m1, x0, _ = _forced_model(sim, f, 0.01)
    cfg = dict(spec.plugins[-1].config)
    assert cfg["time"].startswith("base64:")                 # long arrays are packed
    tab = f.native_tables(0.01, H)[0]
    for key, col in zip(("time", "q", "qdot", "qacc"), tab):
        np.testing.assert_array_equal(plugin.unpack(cfg[key]), col)
    spec.plugins[-1].config = {k: (" ".join(repr(float(x)) for x in plugin.unpack(v))
                                   if k in ("time", "q", "qdot", "qacc") else v)
                               for k, v in cfg.items()}
    m2 = spec.compile()
    assert bytes(m1.plugin_attr) != bytes(m2.plugin_attr)
    np.testing.assert_array_equal(_steps(m1, x0, 100), _steps(m2, x0, 100))
    # the tables as the model's numeric elements ("numeric:<name>", a sweep template's form)
    names = {key: f"t_{key}" for key in plugin.FORCING_TABLES}
    numeric_cfg, data = plugin.forcing_config([tab], [plugin.unpack(cfg["qpos_offset"])[0]],
                                              numeric=names)
    assert numeric_cfg["time"] == "numeric:t_time"
    spec.plugins[-1].config = {**cfg, **numeric_cfg}
    for name, values in data.items():
        spec.add_numeric(name=name, data=values)
    m3 = spec.compile()
    np.testing.assert_array_equal(_steps(m1, x0, 100), _steps(m3, x0, 100))


# Three free masses on slides, each forced: the forced accelerations are the tables' qacc.
SLIDES = """
<mujoco>
  <option gravity="0 0 0"><flag contact="disable"/></option>
  <worldbody>
    <body name="a"><joint name="a" type="slide" axis="1 0 0"/><geom size="0.1" mass="2"/></body>
    <body name="b"><joint name="b" type="slide" axis="0 1 0"/><geom size="0.1" mass="3"/></body>
    <body name="c"><joint name="c" type="slide" axis="0 0 1"/><geom size="0.1" mass="5"/></body>
  </worldbody>
</mujoco>
"""


def test_plugin_lookup_is_the_python_tables_on_even_uneven_and_one_row_tables(warnings):
    # vom_forcing_search guesses the knot from the spacing and checks it (bisection else): an
    # uneven table must read as numpy's searchsorted does, at knots, beside them (1 ulp) and
    # between, in any order of times (an adaptive step's stages go back after a rejection).
    rng = np.random.default_rng(7)
    t_uneven = np.concatenate([[0.0], np.cumsum(rng.exponential(1e-4, 300))])
    t_uneven[100:110] = t_uneven[100] + np.arange(10) * 1e-9   # a cluster of close knots
    t_uneven[110:] += 1e-9 * 10
    t_even = np.arange(401) * 5e-6
    end = min(t_uneven[-1], t_even[-1])
    tabs = []
    for t in (t_uneven, t_even):
        qa = rng.normal(size=t.size)
        tabs.append((t, np.zeros(t.size), np.zeros(t.size), qa))
    tabs.append((np.zeros(1), np.zeros(1), np.zeros(1), np.zeros(1)))
    spec = mujoco.MjSpec.from_string(SLIDES)
    spec.activate_plugin(plugin.FORCING_NAME)
    inst = spec.add_plugin(name="f", plugin_name=plugin.FORCING_NAME, active=True)
    inst.config = plugin.forcing_config(tabs, [0.0, 0.0, 0.0])
    for joint in "abc":
        act = spec.add_actuator(name=joint, target=joint)
        act.trntype = mujoco.mjtTrn.mjTRN_JOINT
        act.gainprm[0] = 0.0
        act.plugin.plugin_name = plugin.FORCING_NAME
        act.plugin.name = "f"
        act.plugin.active = True
    m = spec.compile()
    d = mujoco.MjData(m)
    probes = np.concatenate([t_even, t_even[:-1] + 2.5e-6, t_uneven, t_uneven[:-1] + 3e-7,
                             np.nextafter(t_uneven, np.inf), np.nextafter(t_uneven, -np.inf),
                             np.nextafter(t_even, np.inf), np.nextafter(t_even, -np.inf),
                             rng.uniform(0.0, end, 500)])
    probes = rng.permutation(probes[(probes >= 0.0) & (probes <= end)])
    expected = np.array([[Table(*tab)(x)[2] for tab in tabs[:2]] for x in probes])
    got = np.empty_like(expected)
    for i, x in enumerate(probes):
        d.time = x
        mujoco.mj_forward(m, d)
        got[i] = d.qacc[:2]
        assert d.qacc[2] == 0.0
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-12)


# -- what the C side reports --------------------------------------------------------------------

@pytest.fixture
def warnings():
    said = []
    old = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(lambda text: said.append(text))
    try:
        yield said
    finally:
        mujoco.set_mju_user_warning(old)


def test_plugin_warns_on_an_inconsistent_start(occ, warnings):
    f = pitch_only(occ)
    sim = f.simulation(occ, vf.trajectory_posture(occ), timestep=H)
    _spec, m, x0, _ = _forced_model(sim, f, 0.005)
    d = mujoco.MjData(m)
    mujoco.mj_setState(m, d, x0, FULL)
    pitch = f.dofs(m)[0]
    d.qpos[pitch.qpos] += 0.01
    for _ in range(20):
        mujoco.mj_step(m, d)
    assert len(warnings) == 1 and "forcing_pitch" in warnings[0]
    assert "prescription gives q = -0.05" in warnings[0]
    with pytest.raises(ForcingError, match="initial state inconsistent"):
        sim.d.qpos[pitch.qpos] += 0.01
        sim.run(0.001)


def test_plugin_stops_past_its_table(occ, warnings):
    f = pitch_only(occ)
    sim = f.simulation(occ, vf.trajectory_posture(occ), timestep=H)
    _spec, m, x0, _ = _forced_model(sim, f, 0.001)
    m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_AUTORESET
    d = mujoco.MjData(m)
    mujoco.mj_setState(m, d, x0, FULL)
    for _ in range(10):
        mujoco.mj_step(m, d)
    assert np.all(np.isfinite(d.qpos))
    mujoco.mj_step(m, d)
    assert any("outside its table's range" in w for w in warnings)
    assert not np.any(np.isfinite(d.qvel[[dof.dof for dof in f.dofs(m)]]))  # the run stops


def test_plugin_refuses_constraints(occ, warnings):
    f = pitch_only(occ)
    sim = f.simulation(occ, vf.trajectory_posture(occ), timestep=H)
    spec = model.build_spec(occ, root=2, root_joint="bowman", forces="plugin",
                            refs=sim.laws.refs)
    plugin.add_forcing(spec, f, 0.01, model=sim.m)
    joint = spec.joint("neck_x")
    joint.limited = mujoco.mjtLimited.mjLIMITED_TRUE
    joint.range = [0.05, 0.06]                               # violated at the start
    m = spec.compile()
    d = mujoco.MjData(m)
    d.qpos[:], d.qvel[:] = sim.d.qpos, sim.d.qvel
    mujoco.mj_forward(m, d)
    assert d.nefc > 0 and np.isnan(d.actuator_force[plugin.forcing_outputs(m)]).all()
    assert any("active constraints" in w for w in warnings)


def test_bad_forcing_models_are_rejected(occ):
    f = pitch_only(occ)
    sim = f.simulation(occ, vf.trajectory_posture(occ), timestep=H, forcing_path="python")

    def spec_with(forcing_first=False):
        spec = model.build_spec(occ, root=2, root_joint="bowman",
                                forces="reference" if forcing_first else "plugin",
                                refs=sim.laws.refs)
        if forcing_first:
            for act in list(spec.actuators):       # the reference path's state actuators
                spec.delete(act)
        plugin.add_forcing(spec, f, 0.01, model=sim.m)
        if forcing_first:
            plugin.add_plugin(spec, occ, sim.laws.refs)
        return spec

    spec = spec_with()
    spec.plugins[-1].config = {**spec.plugins[-1].config, "knots": "3 4"}
    with pytest.raises(ValueError, match="'knots' has 2 values for 1 forcing actuators"):
        spec.compile()
    spec = spec_with()
    spec.actuator("forcing_pitch").gear[0] = 2.0
    with pytest.raises(ValueError, match="forcing_pitch' needs gear 1"):
        spec.compile()
    spec = spec_with()
    spec.actuator("forcing_pitch").forcerange = [-10.0, 10.0]
    spec.actuator("forcing_pitch").forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
    with pytest.raises(ValueError, match="force limits"):
        spec.compile()
    with pytest.raises(ValueError, match="must be the last actuator plugin"):
        spec_with(forcing_first=True).compile()
    spec = spec_with()
    cfg = spec.plugins[-1].config
    spec.plugins[-1].config = {**cfg, "time": cfg["time"][:-4]}
    with pytest.raises(ValueError, match="config 'time'"):
        spec.compile()


def test_simulation_forcing_paths(occ):
    f = pitch_only(occ)
    p = vf.trajectory_posture(occ)
    assert f.simulation(occ, p).forcing_native                       # the plugin default
    assert not f.simulation(occ, p, path="reference").forcing_native
    assert not f.simulation(occ, p, forcing_path="python").forcing_native
    with pytest.raises(ValueError, match="needs path = 'plugin'"):
        f.simulation(occ, p, path="reference", forcing_path="native")
    with pytest.raises(ValueError, match="forcing_path = 'cuda'"):
        f.simulation(occ, p, forcing_path="cuda")
    with pytest.raises(ForcingError, match="outside the table's range"):
        tables(occ).simulation(occ, p, timestep=H).run(0.07)


def test_native_tables_sample_the_stage_times(occ):
    f = tables(occ)
    tab = dict(zip(f.names, f.native_tables(0.02, H)))
    assert tab["yaw"][0].size == 1 and tab["neck_z"][1][0] == -occ.neck.l_eq * 1.01
    assert tab["pitch"][0] is f.prescriptions["pitch"].t                # its own knots
    t = tab["z"][0]
    np.testing.assert_array_equal(t, np.arange(401) * (H / 2))        # every RK4 stage time
    np.testing.assert_allclose(tab["z"][3], f.prescriptions["z"].sample(t)[2], rtol=0, atol=0)


# -- the library scenarios and `vom verify` -----------------------------------------------------

@pytest.mark.parametrize("name", ["side", "frontal", "oblique-chest"])
def test_library_scenarios_native_vs_python(name):
    from vom_mj.crash import scenario

    scn = scenario.load(name, ["comparison=false", "video=false", "duration=0.02"])
    prep = scenario.prepare(scn)
    sim = prep.sim
    assert sim.forcing_native
    py = simulate.Simulation(sim.occ, sim.posture, root=model_root(sim),
                             root_joint="bowman", timestep=scn.timestep, forcing=prep.forcing,
                             forcing_path="python")
    a, b = sim.run(0.02), py.run(0.02)
    assert np.max(np.ptp(a.qpos, axis=0)) > 1e-3
    assert np.max(np.abs(a.qpos - b.qpos)) < 1e-12
    assert np.max(np.abs(a.qvel - b.qvel)) < 1e-10


def test_vom_verify_forcing_on_the_plugin_path():
    from vom_mj.cli import main

    r = vf.trajectory_problem(duration=0.005, reference=False, path="plugin")
    assert r["sim"].forcing_native
    res = CliRunner().invoke(main, ["verify", "--only", "forcing", "--path", "plugin"])
    assert res.exit_code == 0, res.output
    assert "4/4 passed on the plugin path" in res.output
