"""The occupant in a vehicle (issue 12): vehicle files, crash pulses, belts, settling, and the
checks with known answers (a belt's closed form, force and momentum balances, energy balance,
both force paths)."""

from __future__ import annotations

import copy
import math
import subprocess
import sys

import mujoco
import numpy as np
import pytest

from vom_mj.laws.contact import ContactLaws
from vom_mj.model import vehicle as vehicle_model
from vom_mj.model.contact import largest_depths
from vom_mj.model.plugin import add_forcing, forcing_outputs
from vom_mj.occupant.parameters import default_occupant
from vom_mj.occupant.units import ParameterError
from vom_mj.occupant.vehicle import load_vehicle, vehicle_from_dict
from vom_mj.sim import pulse
from vom_mj.sim import vehicle as vs
from vom_mj.sim.forcing import Forcing
from vom_mj.sim.prescription import Function

MPH = 0.44704


def _base_doc():
    return {
        "seat": {"pelvis": ["0 in", "0 in", "0 in"]},
        "surface": [{"name": "pan", "point": ["0 in", "0 in", "3.3 in"], "normal": [0, 0, -1],
                     "half_size": ["9 in", "9 in"], "stiffness": ["600 lbf/in"],
                     "touches": ["pelvis"]}],
        "belt": [{"name": "lap", "path": [["vehicle", "-1 in", "-8 in", "3 in"],
                                          ["pelvis", "4.4 in", "0 in", "0.5 in"],
                                          ["vehicle", "-1 in", "8 in", "3 in"]],
                  "stiffness": "22000 lbf"}],
    }


# -- the vehicle file ----------------------------------------------------------------------------

def test_shipped_vehicle_reads_in_si():
    v = load_vehicle("nbdl-sled")
    pan = v.surfaces[0]
    assert pan.name == "seat pan"
    assert pan.k[0] == pytest.approx(600 * 4.4482216152605 / 0.0254, rel=1e-12)
    assert np.allclose(pan.normal, [0, 0, -1])
    assert v.belts[2].ea == pytest.approx(22000 * 4.4482216152605, rel=1e-12)
    assert v.belts[0].slack == pytest.approx(0.25 * 0.0254, rel=1e-12)


@pytest.mark.parametrize("change, key", [
    (lambda d: d["surface"][0].update(stiffness=["0 lbf/in"]), "surface[0].stiffness"),
    (lambda d: d["surface"][0].update(normal=[0, 0, 0]), "surface[0].normal"),
    (lambda d: d["surface"][0].update(half_size=["9 in"]), "surface[0].half_size"),
    (lambda d: d["surface"][0].update(friction=-0.1), "surface[0].friction"),
    (lambda d: d["surface"][0].update(stiffness=["600 lbf"]), "surface[0].stiffness[0]"),
    (lambda d: d["belt"][0]["path"].pop(0), "belt[0].path"),
    (lambda d: d["belt"][0].update(slack="-1 in"), "belt[0].slack"),
    (lambda d: d["belt"][0].update(stiffness="0 lbf"), "belt[0].stiffness"),
    (lambda d: d["seat"].update(recline="95 deg"), "seat.recline"),
    (lambda d: d.update(colour="red"), "colour"),
    (lambda d: d["surface"][0].update(permanent_set=1.0), "surface[0].permanent_set"),
    (lambda d: d["surface"][0].update(stiffness=["1 lbf/in", "0 lbf/in**2", "1 lbf/in**3"],
                                      unloading_exponent=2), "surface[0].unloading_exponent"),
])
def test_bad_vehicle_file_is_refused_naming_the_key(change, key):
    doc = _base_doc()
    change(doc)
    with pytest.raises(ParameterError) as err:
        vehicle_from_dict(doc, where="car.toml")
    assert str(err.value).startswith("car.toml: ")
    assert key in str(err.value)


def test_unknown_body_is_refused():
    doc = _base_doc()
    doc["surface"][0]["touches"] = ["tail"]
    v = vehicle_from_dict(doc, where="car.toml")
    with pytest.raises(ParameterError, match=r"car.toml: surface\[0\].touches\[0\] = 'tail'"):
        vs.VehicleSimulation(default_occupant(), v)


def test_occupant_starting_inside_the_seat_is_refused():
    doc = _base_doc()
    doc["surface"][0]["point"] = ["0 in", "0 in", "3.0 in"]  # pelvis reaches 3.25 in down
    v = vehicle_from_dict(doc, where="car.toml")
    with pytest.raises(vs.VehicleInputError, match=r"car.toml: surface 'pan': the occupant "
                       r"starts inside it \(pelvis 6.35 mm deep"):
        vs.VehicleSimulation(default_occupant(), v)


def test_anchor_inside_the_occupant_is_refused():
    doc = _base_doc()
    doc["belt"][0]["path"][0] = ["vehicle", "0 in", "0 in", "0 in"]  # the pelvis centre
    v = vehicle_from_dict(doc, where="car.toml")
    with pytest.raises(vs.VehicleInputError, match=r"belt\[0\].path\[0\].*inside the element3"):
        vs.VehicleSimulation(default_occupant(), v)


# -- pulses ------------------------------------------------------------------------------------

@pytest.mark.parametrize("make", [
    lambda: pulse.half_sine(-6.7, 0.1, 0.01),
    lambda: pulse.trapezoid(-6.7, 0.1, 0.02, 0.01),
    lambda: pulse.acceleration_table([0.01, 0.03, 0.09, 0.11], [0.0, -83.75, -83.75, 0.0]),
])
def test_pulses_reach_their_delta_v_and_integrate_exactly(make):
    p = make()
    t = np.linspace(0.0, 0.2, 400001)
    q, qd, qa = p.sample(t)
    assert qd[-1] == pytest.approx(-6.7, rel=1e-12)
    # the pulse's displacement closed form: dv/2 T (symmetric pulses about their middle) + dv
    # times the time after the end
    assert q[-1] == pytest.approx(-6.7 * (0.05 + 0.09), rel=1e-12)
    # qdot is the integral of qacc and q that of qdot (trapezoid rule error ~ h^2 only)
    h = t[1] - t[0]
    assert np.allclose(np.cumsum((qa[1:] + qa[:-1]) / 2) * h, qd[1:], atol=1e-8)
    assert np.allclose(np.cumsum((qd[1:] + qd[:-1]) / 2) * h, q[1:], atol=1e-9)


def test_half_sine_peak():
    p = pulse.half_sine(-15 * MPH, 0.1)
    assert p(0.05)[2] == pytest.approx(-math.pi * 15 * MPH / 0.2, rel=1e-12)


# -- a belt's closed form ------------------------------------------------------------------------

def _belt_rig(k: float, mass: float, a: float, forcing_path: str):
    """A mass on a slide behind which a linear belt (anchor on the vehicle, length L0, no
    slack) holds it; the vehicle on vehicle_x with constant acceleration a from t = 0."""
    spec = mujoco.MjSpec()
    spec.option.timestep = 1e-4
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_RK4
    spec.option.gravity = [0, 0, 0]
    spec.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    veh = spec.worldbody.add_body(name="vehicle")
    veh.add_joint(name="vehicle_x", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[1, 0, 0])
    veh.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.05], mass=100.0)
    veh.add_site(name="anchor", pos=[-0.5, 0, 0])
    body = spec.worldbody.add_body(name="mass")
    body.add_joint(name="x", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[1, 0, 0])
    body.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.05], mass=mass)
    body.add_site(name="point")
    tendon = spec.add_tendon(name="belt")
    tendon.wrap_site("anchor")
    tendon.wrap_site("point")
    tendon.stiffness = [k, 0, 0]
    tendon.springlength = [0.0, 0.5]
    presc = Function(lambda t: 0.5 * a * np.asarray(t) ** 2, lambda t: a * np.asarray(t),
                     lambda t: np.full_like(np.asarray(t, dtype=float), a))
    forcing = Forcing({"vehicle_x": presc}, where="rig")
    if forcing_path == "native":
        m0 = spec.compile()
        add_forcing(spec, forcing, 0.1, model=m0)
    m = spec.compile()
    return m, mujoco.MjData(m), forcing


@pytest.mark.parametrize("forcing_path", ["native", "python"])
def test_single_body_on_a_linear_belt_under_constant_deceleration(forcing_path):
    """u = x_body - x_vehicle obeys u'' = -(k/m) u - a while the belt is taut: u(t) =
    (-a / w^2)(1 - cos w t), w = sqrt(k/m); the belt tension is k u."""
    k, mass, a = 2.0e5, 20.0, -100.0
    m, d, forcing = _belt_rig(k, mass, a, forcing_path)
    w = math.sqrt(k / mass)
    steps = 600  # 60 ms: about 1.9 periods, the belt stays taut (u >= 0)
    us, ts = [], []
    ctx = forcing.install(type("S", (), {"m": m, "d": d})()) if forcing_path == "python" \
        else None
    if ctx is not None:
        ctx.__enter__()
    try:
        for _ in range(steps):
            mujoco.mj_step(m, d)
            us.append(d.qpos[1] - d.qpos[0])
            ts.append(d.time)
    finally:
        if ctx is not None:
            ctx.__exit__(None, None, None)
    t = np.array(ts)
    exact = (-a / w**2) * (1 - np.cos(w * t))
    assert np.max(np.abs(np.array(us) - exact)) <= 1e-9 * np.max(exact)
    mujoco.mj_forward(m, d)
    tension = vehicle_model.belt_tension(m, d, 0)
    assert tension == pytest.approx(k * exact[-1], rel=1e-8)


# -- the occupant in the seat --------------------------------------------------------------------

@pytest.fixture(scope="module")
def nbdl():
    return default_occupant(), load_vehicle("nbdl-sled")


def _momentum_residual(sim: vs.VehicleSimulation) -> tuple[float, float, float]:
    """(|sum of external forces - M a_com| / W, vertical support force / W, W) at the state in
    sim.d: contact forces from the reference law, belt forces from the tendon springs, gravity;
    a_com from MuJoCo's accelerations of every occupant body."""
    m, d = sim.m, sim.d
    mujoco.mj_forward(m, d)
    mujoco.mj_rnePostConstraint(m, d)  # cacc: body accelerations
    occupant = [b for b in range(1, m.nbody)
                if mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b) != "vehicle"]
    mass = sum(m.body_mass[b] for b in occupant)
    weight = mass * abs(m.opt.gravity[2])
    ma = np.zeros(3)
    for b in occupant:
        acc = np.zeros(6)
        mujoco.mj_objectAcceleration(m, d, mujoco.mjtObj.mjOBJ_BODY, b, acc, 0)
        # at the body frame origin (= its mass centre: ipos 0), world frame; MuJoCo's body
        # accelerations carry gravity as the world's base acceleration (cacc of the world is
        # -g), so the true acceleration is acc + g
        ma += m.body_mass[b] * (acc[3:] + m.opt.gravity)
    ev = ContactLaws(m, sim.pairs).evaluate(d)
    contact = sum((st.normal_force * st.normal + st.friction for st in ev.pairs), np.zeros(3))
    belts = np.zeros(3)
    for belt in sim.vehicle.belts:
        t = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_TENDON, f"belt_{belt.name}")
        tension = vehicle_model.belt_tension(m, d, t)
        for j, p in enumerate(belt.path):
            if p.body == "vehicle":
                continue
            s = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, f"belt_{belt.name}_{i}")
                 for i in (j - 1, j, j + 1)]
            x = [d.site_xpos[i] for i in s]
            for other in (x[0], x[2]):
                u = other - x[1]
                belts += tension * u / np.linalg.norm(u)
    gravity = mass * np.asarray(m.opt.gravity)
    residual = float(np.linalg.norm(contact + belts + gravity - ma)) / weight
    return residual, float((contact + belts)[2]) / weight, weight


def test_settled_occupant_forces_balance_its_weight(nbdl):
    occ, v = nbdl
    settled = vs.settle(occ, v, duration=0.5)
    assert not settled.reused
    assert settled.speed <= 0.1
    sim = vs.VehicleSimulation(occ, v, forcing=vs.vehicle_forcing(), forcing_horizon=0.1)
    vs.start_settled(sim, settled)
    residual, support, _ = _momentum_residual(sim)
    # Newton for the whole occupant: seat and belt forces + gravity = sum m a, to round-off
    assert residual <= 1e-6
    # settled: the seat carries its weight (the held joints' creep leaves a few per cent)
    assert support == pytest.approx(1.0, abs=0.1)
    assert vs.settle(occ, v, duration=0.5).reused


def test_settled_states_are_kept_by_their_inputs(nbdl, monkeypatch):
    """settle keeps its end states by its inputs: the same inputs reuse one without building
    a simulation, other inputs (a muscle level, the duration) settle again, and the memo is
    bounded (Kept)."""
    from vom_mj.occupant.kept import Kept

    occ, v = nbdl
    monkeypatch.setattr(vs, "SETTLED", Kept(4))
    built = []
    real = vs.VehicleSimulation.__init__
    monkeypatch.setattr(vs.VehicleSimulation, "__init__",
                        lambda self, *a, **k: built.append(1) or real(self, *a, **k))
    first = vs.settle(occ, v, duration=0.05, tolerance=10.0)
    assert not first.reused and len(built) == 1
    again = vs.settle(occ, v, duration=0.05, tolerance=10.0)
    assert again.reused and len(built) == 1 and again.qpos.keys() == first.qpos.keys()
    assert all(np.array_equal(again.qpos[k], first.qpos[k]) for k in first.qpos)
    assert not vs.settle(occ, v, duration=0.04, tolerance=10.0).reused and len(built) == 2
    other = copy.deepcopy(occ)
    other.nt.muscle_bending.level = 5.0
    assert not vs.settle(other, v, duration=0.05, tolerance=10.0).reused and len(built) == 3
    for k in range(6):
        vs.settle(occ, v, duration=0.01 + 0.001 * k, tolerance=10.0)
    assert len(vs.SETTLED) == 4


@pytest.mark.parametrize("hysteresis", [False, True])
def test_both_force_paths_agree_in_a_pulse(nbdl, hysteresis):
    occ, v = nbdl
    if hysteresis:
        v = _hysteretic_nbdl(occ)
    forcing = vs.vehicle_forcing({"vehicle_x": pulse.half_sine(-8 * MPH, 0.03)})
    trajs = []
    for path in ("plugin", "reference"):
        sim = vs.VehicleSimulation(occ, v, forcing=forcing, path=path, forcing_horizon=0.04)
        trajs.append(sim.run(0.04))
    a, b = trajs
    assert np.max(np.abs(a.qpos - b.qpos)) <= 1e-8
    assert np.max(np.abs(a.qvel - b.qvel)) <= 1e-6 * (1 + np.max(np.abs(a.qvel)))


def test_stepper_takes_the_contacts_hysteresis_as_mj_step_does(nbdl):
    # the C stepper's fixed steps are MuJoCo's RK4 stages; after each step it must run the
    # plugins' advance as mj_step does (vom.contact's largest depths and the hysteresis loss
    # added to its dissipation act): the same states, depths and dissipation to round-off
    from vom_mj.sim import adaptive

    occ, _ = nbdl
    v = _hysteretic_nbdl(occ)
    forcing = vs.vehicle_forcing({"vehicle_x": pulse.half_sine(-15 * MPH, 0.03)})
    sim = vs.VehicleSimulation(occ, v, forcing=forcing, forcing_horizon=0.05)
    m, h = sim.m, sim.m.opt.timestep
    runs = []
    for stepper in (True, False):
        d = mujoco.MjData(m)
        d.qpos[:], d.qvel[:], d.act[:] = sim.d.qpos, sim.d.qvel, sim.d.act
        if stepper:
            adaptive.run_adaptive(m, d, 0.04, h0=h, fixed=True, method="rk43")
        else:
            mujoco.mj_forward(m, d)
            for _ in range(round(0.04 / h)):
                mujoco.mj_step(m, d)
        runs.append((d.qpos.copy(), d.qvel.copy(), d.act.copy(), largest_depths(m, d).copy()))
    (q1, v1, a1, dmax1), (q2, v2, a2, dmax2) = runs
    assert np.max(dmax2) > 1e-3                      # the seat was pressed: hysteresis ran
    np.testing.assert_allclose(dmax1, dmax2, rtol=0, atol=1e-12)
    np.testing.assert_allclose(a1, a2, rtol=1e-10, atol=1e-12)
    assert np.max(np.abs(q1 - q2)) < 1e-11 and np.max(np.abs(v1 - v2)) < 1e-9


def _energy(sim: vs.VehicleSimulation, d, dmax=None) -> dict[str, float]:
    """Energies (J) of the occupant and its vehicle at the state in d: kinetic (all dofs),
    gravity potential, belt springs, contacts' stored energy, occupant laws' potential,
    dissipated (occupant laws and contacts, act states)."""
    m = sim.m
    mujoco.mj_forward(m, d)
    full = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, full)
    kinetic = 0.5 * float(d.qvel @ full @ d.qvel)
    gravity = -sum(float(m.body_mass[b] * np.dot(m.opt.gravity, d.xipos[b]))
                   for b in range(1, m.nbody))
    belts = 0.0
    for t in vehicle_model.belt_ids(m, sim.vehicle).values():
        stretch = max(0.0, float(d.ten_length[t] - m.tendon_lengthspring[t, 1]))
        belts += 0.5 * float(m.tendon_stiffness[t]) * stretch**2
    ev = ContactLaws(m, sim.pairs).evaluate(d, dmax)
    contact = sum(st.energy for st in ev.pairs)
    laws = sum(sim.laws.evaluate(d).potential().values())
    diss = float(d.act[sim.laws.layout.act_dissipation])
    k = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, "contact_dissipation")
    diss += float(d.act[m.actuator_actadr[k]])
    return {"kinetic": kinetic, "gravity": gravity, "belts": belts, "contact": contact,
            "laws": laws, "dissipated": diss}


def _hysteretic_nbdl(occ):
    from vom_mj.occupant.files import read_toml

    where = load_vehicle("nbdl-sled").where
    doc = read_toml(where)
    doc["surface"][0]["permanent_set"] = 0.5   # the seat pan keeps half its largest depth
    doc["surface"][1]["permanent_set"] = 0.3
    return vehicle_from_dict(doc, where=where)


@pytest.mark.parametrize("hysteresis", [False, True])
def test_energy_balance_over_a_crash(nbdl, hysteresis):
    """Work of the vehicle's forcing = change of kinetic + potential + stored + dissipated
    energy, over a 15 mph half-sine frontal pulse (plugin path); with hysteresis at the seat,
    the stored energy is that of the unloading curve from the largest depth reached (the
    running maximum of the depth at the step ends, as the plugin keeps it)."""
    occ, v = nbdl
    if hysteresis:
        v = _hysteretic_nbdl(occ)
    forcing = vs.vehicle_forcing({"vehicle_x": pulse.half_sine(-15 * MPH, 0.08)})
    sim = vs.VehicleSimulation(occ, v, forcing=forcing, forcing_horizon=0.1)
    traj = sim.run(0.1)
    m = sim.m
    d = mujoco.MjData(m)
    outputs = forcing_outputs(m)
    _, vdof = vehicle_model.vehicle_dofs(m)
    depths, _ = vs.contact_depths(m, sim.pairs, traj.qpos)
    dmax = np.maximum.accumulate(depths, axis=0)
    power = np.empty(traj.time.size)
    totals = []
    for r in range(traj.time.size):
        d.qpos[:], d.qvel[:], d.act[:], d.time = (traj.qpos[r], traj.qvel[r], traj.act[r],
                                                  traj.time[r])
        # the plugin's state at that step (the forces, hence the forcing's, depend on it)
        largest_depths(m, d)[:] = dmax[r]
        e = _energy(sim, d, dmax[r] if hysteresis else None)
        totals.append(sum(e.values()))
        power[r] = float(d.actuator_force[outputs] @ d.qvel[vdof:vdof + 6])
    # Simpson's rule on the recorded steps (uniform h; an even number of intervals)
    h = traj.time[1] - traj.time[0]
    n = (traj.time.size - 1) // 2 * 2
    work = h / 3 * (power[0] + power[n] + 4 * power[1:n:2].sum() + 2 * power[2:n - 1:2].sum())
    change = totals[n] - totals[0]
    # measured against the work done on the occupant alone: the forcing also accelerates the
    # vehicle's nominal mass, whose kinetic energy (1/2 M v^2, its own block of the mass
    # matrix) would otherwise dwarf the occupant's terms
    v_end = traj.qvel[n, vdof]
    on_occupant = work - 0.5 * vehicle_model.VEHICLE_MASS * v_end**2
    assert on_occupant > 500.0   # the belts and the seat do real work on the occupant
    assert abs(change - work) <= 1e-4 * on_occupant


def test_vehicle_scenario_runs_from_the_command_line(tmp_path):
    scenario = tmp_path / "sled.toml"
    scenario.write_text(
        'name = "sled"\ntitle = "t"\nsource = "test"\nduration = "60 ms"\ntimestep = "0.1 ms"\n'
        '[excitation]\nkind = "vehicle"\nvehicle = "nbdl-sled"\nsettle = "0.2 s"\n'
        '[excitation.pulse]\nshape = "half-sine"\ndelta_v = ["-8 mph", "0 mph"]\n'
        'duration = "50 ms"\n', encoding="utf-8")
    out = tmp_path / "out"
    done = subprocess.run([sys.executable, "-m", "vom_mj.cli", "run", str(scenario),
                           "--no-video", "--out", str(out)], capture_output=True, text=True,
                          check=False, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert (out / "summary.json").is_file()


# -- the pulse-driven scenarios ------------------------------------------------------------------

PULSE_SCENARIOS = ("frontal-pulse", "side-pulse", "oblique-pulse", "sled-30mph")


@pytest.mark.parametrize("name", PULSE_SCENARIOS)
def test_pulse_driven_scenario_runs_a_short_span(name):
    from vom_mj.crash import scenario as S

    scn = S.load(name, ["duration=0.02"])
    assert "stated estimate" in scn.source or "estimates" in scn.source
    prep = S.prepare(scn)
    assert isinstance(prep.sim, vs.VehicleSimulation)
    assert prep.comparison is None
    traj = prep.sim.run(scn.duration)
    from vom_mj.sim.simulate import check_prescription

    worst = check_prescription(prep.forcing, prep.sim.m, traj)
    assert max(worst.values()) < 1e-9


def test_vehicle_scenario_on_auto_steps_end_to_end(tmp_path):
    # `vom run` of a pulse-driven scenario on error-controlled steps: the vehicle's own model
    # (contacts, belts, the vehicle's forced motion) through the C stepper, reports resampled
    from vom_mj.crash import scenario as S

    scn = S.load("frontal-pulse", ["duration=0.03", 'timestep="auto"', "video=false"])
    result = S.run(scn, tmp_path / "out", video=False, progress=False)
    steps = result.summary["scenario"]["step_control"]
    assert steps["timestep"] == "auto" and steps["tolerance"] == scn.tolerance == 5e-8
    assert 0 < steps["accepted_steps"] < 300
    rows = np.loadtxt(tmp_path / "out" / "timeseries.csv", delimiter=",", skiprows=1)
    assert np.allclose(np.diff(rows[:, 0]), scn.output_interval, rtol=0, atol=1e-12)


def _head_angles(m, qpos):
    from vom_mj.report.record import body_euler

    return np.degrees(body_euler(m, qpos, "head"))


def test_auto_steps_converge_where_the_fixed_step_does_not():
    # side-pulse over its 150 ms (head in the door 60-72 ms, the pelvis against door and seat
    # to the end). After ~80 ms this crash is ill-conditioned: 1e-13 rad/s added to one start
    # velocity moves the h = 12.5 us run's head angles by 0.04 deg, 1e-11 by 0.13-0.18 deg (the
    # difference grows ~500/s from 76 ms on, with tenfold jumps at 99 and 108 ms), so no two
    # integrations can agree closer than that, and a change of round-off (another order of the
    # forcing's sums) moved the auto run's distance from it between 0.026 and 0.059 deg. The
    # fixed 0.1 ms step is 2.9 deg off that run; auto steps at the file's tolerance stay within
    # the conditioning (< 0.25 deg), over ten times closer.
    from vom_mj.crash import scenario as S

    base = ["comparison=false", "video=false"]
    fine = S.prepare(S.load("side-pulse", base + ["timestep=1.25e-5"]))
    auto = S.prepare(S.load("side-pulse", base + ['timestep="auto"']))
    fixed = S.prepare(S.load("side-pulse", base + ["timestep=1e-4"]))
    ftraj, atraj, xtraj = fine.sim.run(0.15), auto.sim.run(0.15), fixed.sim.run(0.15)
    grid = ftraj.time[::8]
    want = _head_angles(fine.sim.m, ftraj.qpos[::8])
    got = _head_angles(auto.sim.m, atraj.resampled(auto.sim.m, grid).qpos)
    np.testing.assert_allclose(xtraj.time, grid, rtol=0, atol=1e-12)
    off_fixed = np.abs(_head_angles(fixed.sim.m, xtraj.qpos) - want).max()
    off_auto = np.abs(got - want).max()
    assert off_auto < 0.25 and off_auto < 0.1 * off_fixed


def test_car_yaw_about_its_centre():
    """The thesis's car yaw (peak rate 7.20 rad/s at 60 ms, stopping at 1.76 s) with its steps
    as 2 ms ramps, about a centre 1 ft behind and 1.25 ft right of the vehicle origin: that
    point of the vehicle stays still, and the origin's q, qdot, qacc are consistent."""
    from vom_mj.crash.scenario.vehicle import _yaw

    ft = 0.3048
    out = _yaw({"acceleration": "120 rad/s**2", "until": "0.06 s", "then": "-4.24 rad/s**2",
                "centre": ["-1 ft", "1.25 ft"]}, "yaw")
    yaw = out["vehicle_yaw"]
    from vom_mj.crash.scenario.responses import car_yaw

    _, rate, _, t_max = car_yaw(120.0, 0.06, -4.24)
    assert t_max == pytest.approx(1.76, abs=0.005)
    # the same yaw rate as the thesis's steps outside the ramps (7.20 rad/s peak, then down)
    for t in (0.03, 0.058, 0.0611, 0.5, 1.5, t_max + 0.0011, 2.0):
        assert yaw(t)[1] == pytest.approx(float(rate(t)), abs=1e-12)
    c = np.array([-1 * ft, 1.25 * ft])
    for t in (0.01, 0.06, 0.1, 0.5, 1.8):
        psi = yaw(t)[0]
        rot = np.array([[math.cos(psi), -math.sin(psi)], [math.sin(psi), math.cos(psi)]])
        origin = np.array([out["vehicle_x"](t)[0], out["vehicle_y"](t)[0]])
        assert np.allclose(origin + rot @ c, c, atol=1e-14)
        for key in ("vehicle_x", "vehicle_y"):
            h = 1e-6
            q = [out[key](t + s)[0] for s in (-h, h)]
            v = [out[key](t + s)[1] for s in (-h, h)]
            assert (q[1] - q[0]) / (2 * h) == pytest.approx(out[key](t)[1], rel=1e-6, abs=1e-9)
            assert (v[1] - v[0]) / (2 * h) == pytest.approx(out[key](t)[2], rel=1e-5, abs=1e-7)


def test_penetration_beyond_the_contact_model_stops_the_run():
    """A seat far too soft for the occupant's weight: the pelvis sinks past half its
    ellipsoid's thickness and the run stops naming the time, the pair and the depth."""
    doc = _base_doc()
    doc["surface"][0]["stiffness"] = ["2 lbf/in"]
    doc["belt"] = []   # the lap belt would hold the pelvis up
    v = vehicle_from_dict(doc, where="car.toml")
    from vom_mj.sim.simulate import SimulationDiverged

    for path in ("plugin", "reference"):
        sim = vs.VehicleSimulation(default_occupant(), v, forcing=vs.vehicle_forcing(),
                                   path=path, forcing_horizon=0.4)
        with pytest.raises(SimulationDiverged, match=r"at t = 0\.\d+ s: contact pan / pelvis is "
                           r"4\d\.\d mm deep, beyond the contact model's 41\.\d mm"):
            sim.run(0.4)


def test_vectorized_depths_equal_the_reference_law(nbdl):
    """sim.vehicle.contact_depths (numpy over rows, used for the depth check) against
    laws.contact.ContactLaws.depths row by row, over a crash with contacts loading and
    unloading."""
    occ, v = nbdl
    forcing = vs.vehicle_forcing({"vehicle_x": pulse.half_sine(-15 * MPH, 0.08)})
    sim = vs.VehicleSimulation(occ, v, forcing=forcing, forcing_horizon=0.1)
    traj = sim.run(0.1)
    depths, _ = vs.contact_depths(sim.m, sim.pairs, traj.qpos)
    laws = ContactLaws(sim.m, sim.pairs)
    d = mujoco.MjData(sim.m)
    ref = []
    for q in traj.qpos[::5]:
        d.qpos[:] = q
        mujoco.mj_kinematics(sim.m, d)
        ref.append(laws.depths(d))
    ref = np.array(ref)
    assert np.max(ref) > 1e-3 and np.count_nonzero(ref) > 10   # contacts were active
    assert np.max(np.abs(ref - depths[::5])) <= 1e-14


def test_drawing_model_has_the_interior_and_the_same_layout(nbdl):
    occ, v = nbdl
    sim = vs.VehicleSimulation(occ, v, forcing=vs.vehicle_forcing(), forcing_horizon=0.01)
    m = mujoco.MjModel.from_xml_string(sim.drawing_xml())   # no engine plugin needed
    assert (m.nq, m.nv) == (sim.m.nq, sim.m.nv)
    names = {mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) for g in range(m.ngeom)}
    assert {f"surface_{s.name}" for s in v.surfaces} <= names
    assert m.ntendon == 1 + len(v.belts)   # the neck and the belts
