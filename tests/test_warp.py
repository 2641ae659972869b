"""The Warp path (vom_mj.laws.warp_laws, vom_mj.sim.warp_path) against the Python reference.

The reference (laws.reference.Laws.evaluate) is the independent answer. On Warp's CPU device:
- the float64 Warp laws at random states deep in the stops, every law and term on, several
  worlds each with its own coefficients and elastic references: forces and act rates to 1e-10;
- a float64 trajectory of CPU MuJoCo driven by the Warp kernel against the reference path: 1e-8;
- MuJoCo Warp (float32 throughout in 4.0.0) with the laws as its passive and act_dyn
  callbacks: forces at random states and 20 ms trajectories of several worlds, to float32
  tolerances that a wrong law (the linear-only occupant) misses by orders of magnitude;
- the refusals of what the path does not run. GPU tests are skipped where no CUDA device is.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from vom_mj.laws import reference as physics
from vom_mj.model import mjcf
from vom_mj.occupant import geometry
from vom_mj.occupant import parameters as params
from vom_mj.sim import state

wp = pytest.importorskip("warp", reason="warp-lang is not installed (the test extra has it)")
pytest.importorskip("mujoco_warp", reason="mujoco-warp is not installed (the test extra has it)")
wp.config.quiet = True

from test_plugin import (  # the every-law occupant and the random states of the C-path tests
    linear_only,
    loaded,
    randomize,
    reference_rates,
)

from vom_mj.laws.warp_params import Unsupported, WarpLaws
from vom_mj.sim.forcing import Forcing
from vom_mj.sim.warp_path import WarpBatch, install_cpu

RTOL = 1e-10
DEVICE = "cpu"


def varied(occ: params.Occupant, rng) -> params.Occupant:
    """A world's own occupant: every law coefficient, stop angle, ramp and muscle level scaled
    by its own random factor in [0.5, 2] (the model structure unchanged)."""
    out = occ.copy()
    for b in out.joints + [out.nt, out.nh, out.ht]:
        for attr in ("stop_bending_k", "stop_twist_k", "elastic_bending_k", "elastic_twist_k",
                     "stop_bending_c", "stop_twist_c", "elastic_bending_c", "elastic_twist_c"):
            setattr(b, attr, [x * rng.uniform(0.5, 2.0) for x in getattr(b, attr)])
        for attr in ("stop_front", "stop_back", "stop_side", "stop_twist", "ramp"):
            setattr(b, attr, getattr(b, attr) * rng.uniform(0.7, 1.3))
        for mu in (b.muscle_bending, b.muscle_twist):
            mu.level *= rng.uniform(0.5, 2.0)
    out.neck.k = [x * rng.uniform(0.5, 2.0) for x in out.neck.k]
    out.neck.c = [x * rng.uniform(0.5, 2.0) for x in out.neck.c]
    out.neck.muscle.level *= rng.uniform(0.5, 2.0)
    return out.validate()


def batch(base: params.Occupant, nworld: int, rng, **kwargs):
    """A model, nworld varied occupants and their elastic references (each from its own random
    state, so the states below are away from S = 0, where the elastic damper's direction is
    undefined)."""
    m = mjcf.build_model(base, forces="reference", **kwargs)
    s0 = geometry.geometry(base).s0
    occs = [varied(base, rng) for _ in range(nworld)]
    refs = []
    for occ in occs:
        d = mujoco.MjData(m)
        randomize(m, d, rng, spread=0.3, s0=s0)
        refs.append(physics.References.of(m, d, physics.Layout.of(m, occ)))
    return m, s0, occs, refs


def rel(got, want) -> float:
    scale = np.max(np.abs(want))
    assert scale > 0, "reference is zero: the comparison would prove nothing"
    return float(np.max(np.abs(np.asarray(got) - want)) / scale)


@pytest.mark.parametrize("legs, root, root_joint", [(False, 1, "free"), (True, 3, "bowman")])
def test_float64_laws_equal_reference_at_random_states(legs, root, root_joint):
    rng = np.random.default_rng(10 + root)
    m, s0, occs, refs = batch(loaded(legs), 4, rng, root=root, root_joint=root_joint)
    laws = WarpLaws(m, occs, refs, device=DEVICE)
    active: dict[str, int] = {}
    worst = 0.0
    for _ in range(6):
        datas = []
        for _w in occs:
            d = mujoco.MjData(m)
            randomize(m, d, rng, s0=s0)
            mujoco.mj_forward(m, d)
            datas.append(d)
        qfrc, rates = laws.evaluate(datas)
        for w, d in enumerate(datas):
            ev = physics.Laws(m, occs[w], refs[w]).evaluate(d)
            worst = max(worst, rel(qfrc[w], ev.qfrc), rel(rates[w], reference_rates(ev)))
            for js in ev.joints:
                for law, value in js.moments.items():
                    active[f"{js.name}.{law}"] = active.get(f"{js.name}.{law}", 0) + (value != 0.0)
    assert worst <= RTOL, f"Warp laws vs reference: relative difference {worst:.3g} > {RTOL}"
    idle = [key for key, count in active.items() if count == 0]
    assert not idle, f"laws never active in the sample: {idle}"


def test_float64_comparison_is_sensitive():
    """The linear-only occupant (no quadratic or cubic terms) differs by far more than 1e-10."""
    rng = np.random.default_rng(3)
    m, s0, occs, refs = batch(loaded(), 2, rng)
    laws = WarpLaws(m, [linear_only(o) for o in occs], refs, device=DEVICE)
    datas = []
    for _ in occs:
        d = mujoco.MjData(m)
        randomize(m, d, rng, s0=s0)
        mujoco.mj_forward(m, d)
        datas.append(d)
    qfrc, _ = laws.evaluate(datas)
    for w, d in enumerate(datas):
        assert rel(qfrc[w], physics.Laws(m, occs[w], refs[w]).evaluate(d).qfrc) > 1e-4


def physical_start(m, occ, rng):
    """Upright, gravity on, random joint and neck velocities (~2 rad/s, 0.2 m/s)."""
    d = mujoco.MjData(m)
    state.apply(m, d, occ, state.Posture.upright(occ))
    d.qvel[6:] = rng.normal(size=m.nv - 6) * 2.0
    lay = physics.Layout.of(m, occ)
    d.qvel[lay.slide_dof:lay.slide_dof + 3] = rng.normal(size=3) * 0.2
    mujoco.mj_forward(m, d)
    return d


def mild(rng) -> params.Occupant:
    """Bowman's occupant with every Maxwell element tensed, stops that engage within 20 ms and
    quadratic and cubic stop terms (30% and 10% of the linear one 0.03 rad into the stop)."""
    occ = params.default_occupant()
    for b in occ.joints + [occ.nt, occ.nh, occ.ht]:
        for mu in (b.muscle_bending, b.muscle_twist):
            mu.a1, mu.a2, mu.a3, mu.level = 0.74, 9.55, 8.77, 20.0
        b.stop_front = b.stop_back = b.stop_side = b.stop_twist = 0.02
        for attr in ("stop_bending_k", "stop_twist_k"):
            k1 = getattr(b, attr)[0] or 100.0
            setattr(b, attr, [k1, 10.0 * k1, 100.0 * k1])
    occ.neck.muscle.a1, occ.neck.muscle.a2, occ.neck.muscle.a3 = 0.74, 9.55, 8.77
    occ.neck.muscle.level = 200.0
    return occ.validate()


def reference_trajectory(m, occ, refs, start, steps, warp_laws=False):
    d = mujoco.MjData(m)
    d.qpos[:], d.qvel[:], d.act[:] = start.qpos, start.qvel, start.act
    ctx = install_cpu(m, occ, refs, DEVICE) if warp_laws else physics.Laws(m, occ, refs).install()
    out = [d.qpos.copy()]
    with ctx:
        for _ in range(steps):
            mujoco.mj_step(m, d)
            out.append(d.qpos.copy())
    return np.array(out), d.act.copy()


def test_cpu_mujoco_with_warp_laws_follows_the_reference_trajectory():
    """30 ms of CPU MuJoCo RK4 (float64) with the Warp kernel as its passive and act_dyn
    callbacks against the same with Laws.install: qpos and the act states to 1e-8."""
    rng = np.random.default_rng(5)
    m, _, occs, refs = batch(mild(rng), 1, rng, timestep=2e-4)
    start = physical_start(m, occs[0], rng)
    want, act_want = reference_trajectory(m, occs[0], refs[0], start, 150)
    got, act_got = reference_trajectory(m, occs[0], refs[0], start, 150, warp_laws=True)
    assert rel(got - want[0], want - want[0]) <= 1e-8
    assert rel(act_got, act_want) <= 1e-8


@pytest.fixture(scope="module")
def warp_worlds():
    """Three worlds of one model, each its own occupant, references and state, on MuJoCo Warp
    (compiled once for the module's tests)."""
    rng = np.random.default_rng(8)
    m, _, occs, refs = batch(mild(rng), 3, rng, timestep=1e-4)
    starts = [physical_start(m, occ, rng) for occ in occs]
    return m, occs, refs, starts, WarpBatch(m, occs, refs, starts, device=DEVICE)


def test_mujoco_warp_callbacks_give_the_reference_forces(warp_worlds):
    """qfrc_passive and act_dot of MuJoCo Warp's forward at random states: float32 accuracy
    (1e-5 of the largest entry); the linear-only laws differ by more than 1e-3."""
    m, occs, refs, starts, wb = warp_worlds
    rng = np.random.default_rng(9)
    s0 = geometry.geometry(occs[0]).s0
    datas = []
    for _ in occs:
        d = mujoco.MjData(m)
        randomize(m, d, rng, spread=0.5, s0=s0, speed=1.0)
        mujoco.mj_forward(m, d)
        datas.append(d)
    wb.set_state(datas)
    wb.forward()
    qfrc, act_dot = wb.dw.qfrc_passive.numpy(), wb.dw.act_dot.numpy()
    for w, d in enumerate(datas):
        ev = physics.Laws(m, occs[w], refs[w]).evaluate(d)
        assert rel(qfrc[w], ev.qfrc) <= 1e-5
        assert rel(act_dot[w], reference_rates(ev)) <= 1e-5
        lin = physics.Laws(m, linear_only(occs[w]), refs[w]).evaluate(d)
        assert rel(qfrc[w], lin.qfrc) > 1e-3
    wb.set_state(starts)


def test_mujoco_warp_trajectories_follow_the_reference(warp_worlds):
    """20 ms of three worlds on MuJoCo Warp's RK4 (float32) against the float64 reference path
    per world: qpos within 1e-4 of its motion, the Maxwell forces within 5e-4 of their range
    (float32 gives ~2e-5); the linear-only laws' trajectory is more than 1e-2 away."""
    m, occs, refs, starts, wb = warp_worlds
    wb.set_state(starts)
    res = wb.run(200, every=200)
    for w in range(len(occs)):
        want, act_want = reference_trajectory(m, occs[w], refs[w], starts[w], 200)
        motion = want[-1] - want[0]
        assert np.max(np.abs(motion)) > 0.005
        assert rel(res["qpos"][w, -1] - want[0], motion) <= 1e-4
        assert rel(res["act"][w, -1], act_want) <= 5e-4
        wrong, _ = reference_trajectory(m, linear_only(occs[w]), refs[w], starts[w], 200)
        assert rel(wrong[-1] - want[0], motion) > 1e-2


def test_refusals():
    occ = params.default_occupant()
    plugin_model = mjcf.build_model(occ, forces="plugin")
    m = mjcf.build_model(occ, forces="reference")
    d = mujoco.MjData(m)
    refs = physics.References.of(m, d, physics.Layout.of(m, occ))
    with pytest.raises(Unsupported, match="engine plugin"):
        WarpBatch(plugin_model, [occ], [refs], [d], device=DEVICE)
    bowman = mjcf.build_model(occ, forces="reference", root_joint="bowman")
    db = mujoco.MjData(bowman)
    with pytest.raises(Unsupported, match="needs nstep"):
        WarpBatch(bowman, [occ], [refs], [db], device=DEVICE, forcings=[Forcing({"pitch": 0.0})])
    with pytest.raises(Unsupported, match="different coordinates"):
        WarpBatch(bowman, [occ, occ], [refs, refs], [db, db], device=DEVICE, nstep=10,
                  forcings=[Forcing({"pitch": 0.0}), Forcing({"roll": 0.0})])
    euler = mjcf.build_model(occ, forces="reference", root_joint="bowman")
    euler.opt.integrator = mujoco.mjtIntegrator.mjINT_EULER
    with pytest.raises(Unsupported, match="RK4"):
        WarpBatch(euler, [occ], [refs], [mujoco.MjData(euler)], device=DEVICE, nstep=10,
                  forcings=[Forcing({"pitch": 0.0})])
    heavy = occ.copy()
    heavy.elements[0].mass *= 1.1
    with pytest.raises(Unsupported, match="world 1: .*elements"):
        WarpLaws(m, [occ, heavy], [refs, refs], device=DEVICE)
    implicit = mjcf.build_model(occ, forces="reference")
    implicit.opt.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    with pytest.raises(Unsupported, match="integrator"):
        WarpBatch(implicit, [occ], [refs], [d], device=DEVICE)


def test_gpu_batch_runs():
    """On a CUDA device: 64 worlds step and stay finite. Skipped (with the reason) without one."""
    if not wp.is_cuda_available():
        pytest.skip("no CUDA device: the Warp GPU path is unmeasured here (CPU device tested)")
    rng = np.random.default_rng(1)
    m, _, occs, refs = batch(mild(rng), 64, rng)
    starts = [physical_start(m, occ, rng) for occ in occs]
    res = WarpBatch(m, occs, refs, starts, device="cuda:0").run(100, every=100)
    assert np.all(np.isfinite(res["qpos"]))
