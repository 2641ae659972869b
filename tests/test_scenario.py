"""Scenario library, `vom run`, the surrogate excitations and the comparison model."""

import math
from pathlib import Path

import mujoco
import numpy as np
import pytest
from click.testing import CliRunner
from scipy.integrate import quad, solve_ivp

from vom_mj.cli import main
from vom_mj.crash import scenario as S
from vom_mj.laws import kinematics as kin
from vom_mj.occupant.units import ureg
from vom_mj.sim import comparison as cmp
from vom_mj.sim import impact

MPH = ureg.Quantity(1, "mph").to("m/s").magnitude
FT_LB = ureg.Quantity(1, "ft*lbf").to("N*m").magnitude


# ---------------------------------------------------------------------------------------------
# The library

# the six surrogate-driven exercises (the pulse-driven versions, kind "vehicle", carry the same
# section marks: tests/test_vehicle.py)
CHAPTER_10 = [n for n in S.builtin_names() if S.load(n).section.startswith("10.")
              and S.load(n).doc["excitation"]["kind"] != "vehicle"]


def test_six_exercises_shipped():
    names = S.builtin_names()
    sections = {S.load(n).section: n for n in CHAPTER_10}
    assert set(sections) == {"10.1", "10.2", "10.3", "10.4", "10.5", "10.6"}
    assert "side" in names and sections["10.2"] == "side"


@pytest.mark.parametrize("name", CHAPTER_10)
def test_builtin_scenario_prepares(name):
    """Each Chapter 10 exercise says where its (surrogate) excitation comes from, starts inside
    every stop and on its forcing (Forcing.check_initial runs in install), and builds the
    comparison model. (The measured-motion scenarios nbdl-*: tests/test_measured.py.)"""
    scn = S.load(name)
    text = S.resolve(name).read_text()
    assert scn.name == name and scn.title and len(scn.source) > 80
    assert "urrogate" in scn.source and "urrogate" in text  # said in the source and comments
    prep = S.prepare(scn)
    assert prep.comparison is not None and prep.drive.description
    with prep.sim.installed():
        mujoco.mj_forward(prep.sim.m, prep.sim.d)
    with prep.comparison.installed():
        mujoco.mj_forward(prep.comparison.m, prep.comparison.d)


@pytest.mark.parametrize("name", S.builtin_names())
def test_surrogates_are_consistent(name):
    """Forced q, qdot, qacc are one function and its derivatives (central differences), so the
    exact forcing follows the prescription itself."""
    prep = S.prepare(S.load(name))
    t = np.linspace(0.002, prep.scenario.duration - 0.002, 37)
    h = 1e-6
    for coords in (prep.drive.vom, prep.drive.comparison):
        for key, p in coords.items():
            if not isinstance(p, S.Function):
                continue
            _, qd, qa = (np.array([p(x)[k] for x in t]) for k in range(3))
            dq = np.array([(p(x + h)[0] - p(x - h)[0]) / (2 * h) for x in t])
            dqd = np.array([(p(x + h)[1] - p(x - h)[1]) / (2 * h) for x in t])
            scale = 1 + np.abs(qd).max(), 1 + np.abs(qa).max()
            assert np.abs(dq - qd).max() / scale[0] < 1e-6, (name, key)
            assert np.abs(dqd - qa).max() / scale[1] < 1e-5, (name, key)


def test_forced_motion_is_followed_and_dofs_free():
    prep = S.prepare(S.load("side", ["duration=0.006"]))
    traj = prep.sim.run(prep.scenario.duration)
    dev = prep.forcing.deviation(prep.sim.m, traj)
    assert set(dev) == {"x", "y", "z", "yaw", "pitch", "roll"}
    assert max(max(v) for v in dev.values()) < 1e-9


# ---------------------------------------------------------------------------------------------
# Surrogates against the thesis's numbers and independent answers

def test_car_yaw_profile_matches_thesis():
    """10.5.9: +120 rad/s^2 to 60 ms, then -4.24 rad/s^2; yaw-rate peak 7.20 rad/s, stops at
    1.76 s."""
    psi, rate, acc, t_max = S.car_yaw(120.0, 0.06, -4.24)
    assert rate(0.06) == pytest.approx(7.20, abs=1e-12)
    assert t_max == pytest.approx(1.76, abs=0.005)
    assert rate(t_max + 0.1) == 0.0 and acc(1.0) == -4.24
    # psi is the integral of the rate (independent quadrature)
    for t in (0.03, 0.06, 0.2, 1.0, 1.9):
        assert psi(t) == pytest.approx(quad(lambda s: float(rate(s)), 0, t, points=[0.06, t_max],
                                            limit=200)[0], rel=1e-10)


def test_belt_lag_extreme_and_torso_yaw():
    prep = S.prepare(S.load("oblique-chest"))
    notes = prep.drive.notes
    assert notes["lag_extreme_deg"] == pytest.approx(-12.1, abs=0.1)  # the thesis's ~-12 deg
    yaw = prep.drive.vom["yaw"]
    # the belt lag ODE solved independently (LSODA, loose coupling to the scenario's code)
    psi_c, rate_c, _, _ = S.car_yaw(120.0, 0.06, -4.24)
    w, z = 12.0, 1.0
    sol = solve_ivp(lambda t, y: [y[1], w * w * (psi_c(t) - y[0]) + 2 * z * w * (rate_c(t) - y[1])],
                    (0, 0.2), [0, 0], method="LSODA", rtol=1e-10, atol=1e-12, dense_output=True,
                    max_step=1e-3)
    for t in (0.05, 0.1, 0.19):
        assert yaw(t)[0] == pytest.approx(sol.sol(t)[0], rel=1e-6)


def test_lateral_pulse_speed_change_and_roll_peak():
    prep = S.prepare(S.load("side"))
    y = prep.drive.vom["y"]
    dv = 19 * MPH
    assert y(0.0)[1] == pytest.approx(-dv, rel=1e-12)          # sliding left at 19 mph
    # the vehicle's acceleration integrates to the speed change (haversine, 80 ms)
    acc, _, _ = S._haversine(dv, 0.08)
    assert quad(lambda t: float(acc(t)), 0, 0.08)[0] == pytest.approx(dv, rel=1e-10)
    roll = prep.drive.vom["roll"]
    grid = np.linspace(0, 0.3, 3001)
    phi = np.array([roll(t)[0] for t in grid])
    assert phi.min() == pytest.approx(math.radians(-20), rel=1e-6)
    assert 0.12 < grid[np.argmin(phi)] < 0.135
    assert roll(0.0)[:2] == (0.0, 0.0)


@pytest.mark.parametrize("w, zeta, dv, T", [
    (14.0, 0.5, 19 * 0.44704, 0.08),       # the side scenario's surrogate
    (20.0, 0.05, 10.0, 0.07),              # lightly damped
    (14.0, 1.0, 8.0, 0.06),                # critically damped
    (14.0, 1.0 + 1e-9, 8.0, 0.06),         # just over: no loss of accuracy near zeta = 1
    (9.0, 2.5, 6.0, 0.1),                  # overdamped
])
def test_pulse_response_matches_the_integrated_equation(w, zeta, dv, T):
    """The closed-form response of u'' + 2 zeta w u' + w^2 u = -a(t) (haversine a, from rest)
    against DOP853 at rtol 1e-12 (S._segments) of the same equation, in every damping regime."""
    acc, _, _ = S._haversine(dv, T)
    horizon = T + 0.6
    ref = S._segments(lambda t, y, yd: -2 * zeta * w * yd - w * w * y - acc(t), [T], horizon)
    closed = S._pulse_response(w, zeta, dv, T)
    t = np.sort(np.concatenate([np.linspace(0.0, horizon, 4001), [T, T * (1 - 1e-12)]]))
    for k in range(3):
        want = ref[k](t)
        assert np.abs(closed[k](t) - want).max() <= 1e-10 * np.abs(want).max(), k
        assert closed[k](0.5 * T) == pytest.approx(float(ref[k](0.5 * T)), rel=1e-9)  # scalars
    assert closed[0](0.0) == 0.0 and closed[1](0.0) == 0.0       # from rest, exactly
    np.testing.assert_array_equal(closed[3](t), closed[0](t))    # u alone: the same numbers
    assert np.abs(closed[0](t)).max() > 1e-3 * dv                # a real response


def test_grid_extreme_is_the_whole_grid_search():
    """responses.grid_extreme finds the same sample of largest |f| as evaluating f on the whole
    grid: the pulse responses of every damping regime and horizon, and functions whose extreme
    is at an end of the grid; where lobes tie, the extreme of one of them."""
    from vom_mj.crash.scenario.responses import grid_extreme

    def whole(f, horizon, points=20001):
        grid = np.linspace(0.0, horizon, points)
        u = f(grid)
        k = int(np.argmax(np.abs(u)))
        return float(grid[k]), float(u[k])

    rng = np.random.default_rng(7)
    cases = []
    for _ in range(40):
        w, zeta = rng.uniform(5.0, 40.0), rng.choice([rng.uniform(0.02, 0.99), 1.0,
                                                      rng.uniform(1.01, 3.0)])
        dv, T = rng.uniform(2.0, 15.0), rng.uniform(0.02, 0.15)
        horizon = max(0.2, T + 12.0 / (zeta * w)) + 0.05
        cases.append((S._pulse_response(w, zeta, dv, T)[3], horizon))
    cases += [
        (lambda t: t, 1.0),                                   # at the last sample
        (lambda t: 1.0 - t, 1.0),                             # at the first
        (lambda t: np.cos(3 * np.pi * t) * np.exp(-t), 2.0),  # two lobes of each sign
    ]
    for f, horizon in cases:
        assert grid_extreme(f, horizon) == whole(f, horizon)
    # 25 lobes equal to 1e-9: any of them is the extreme, to the fine grid's sampling error
    tie = (lambda t: np.sin(40 * t) * (1 + 1e-9 * t))
    assert abs(grid_extreme(tie, 1.0)[1]) == pytest.approx(abs(whole(tie, 1.0)[1]), abs=1e-6)


def test_unit_texts_convert_as_pint_converts_them():
    """units.convert reads '<number> <unit>' as the number times pint's factor for the unit:
    the same double as pint's own conversion, which multiplies the magnitude by that factor."""
    from vom_mj.occupant.units import convert

    rng = np.random.default_rng(4)
    units = [("mph", "m/s"), ("ms", "s"), ("ft*lbf", "N*m"), ("deg", "rad"), ("in", "m"),
             ("slug", "kg"), ("ft*lbf/deg", "N*m/rad"), ("lbf*s/in", "N*s/m"),
             ("ft * lbf / deg**2", "N*m/rad**2"), ("%", "dimensionless")]
    for unit, si in units:
        for x in [*rng.uniform(-100.0, 100.0, 50).tolist(), 19, 0.0, 3.5e7, 1e-3]:
            for text in (f"{x!r} {unit}", f"{x:.4g} {unit}", f"  {x!r}   {unit} "):
                assert convert(text, si) == float(ureg.Quantity(text).to(si).magnitude)
    # Not a number and a unit: pint reads the whole text, errors included.
    assert convert("1/2 in", "m") == pytest.approx(0.0127, rel=1e-15)
    assert math.isnan(convert("nan mph", "m/s"))
    for text, si in (("20 degC", "K"), ("4 in*in", "m"), ("5 parsecz", "m")):
        with pytest.raises(Exception) as mine:
            convert(text, si)
        with pytest.raises(Exception) as pints:
            ureg.Quantity(text).to(si)
        assert type(mine.value) is type(pints.value)


def test_loaded_scenarios_are_independent_copies(tmp_path):
    """Files are parsed once per process and occupants built once per parameter set, but each
    load gets its own documents and occupant; a file edited in place is read again."""
    a, b = S.load("side"), S.load("side")
    a.occupant.nt.muscle_bending.level = 99.0
    a.occupant.elements[0].mass = 1.0
    a.doc["excitation"]["delta_v"] = "1 mph"
    c = S.load("side")
    for other in (b, c):
        assert other.occupant.nt.muscle_bending.level != 99.0
        assert other.occupant.elements[0].mass > 10.0
        assert other.doc["excitation"]["delta_v"] == "19 mph"
    path = tmp_path / "s.toml"
    path.write_text(S.resolve("side").read_text().replace('duration = "150 ms"',
                                                          'duration = "110 ms"'))
    assert S.load(path).duration == pytest.approx(0.11)
    path.write_text(path.read_text().replace('"110 ms"', '"120 ms"'))  # same size, same second
    assert S.load(path).duration == pytest.approx(0.12)


def test_prepare_without_simulation_gives_the_same_start():
    """prepare(simulation=False) (batch runs) checks the same and starts from the same posture
    as the Simulation; a posture outside a stop is refused every time (the check is
    remembered per posture)."""
    scn = S.load("side", ["duration=0.01", "comparison=false"])
    full, light = S.prepare(scn), S.prepare(scn, simulation=False)
    assert light.sim is None and light.comparison is None and full.posture is full.sim.posture
    for field in ("euler", "euler_rates", "position", "velocity", "neck", "neck_rates"):
        np.testing.assert_array_equal(getattr(light.posture, field),
                                      getattr(full.sim.posture, field))
    for simulation in (True, False, True):
        with pytest.raises(S.ScenarioError, match="outside a joint stop"):
            S.prepare(S.load("side", ["initial.neck.R=70.0"]), simulation=simulation)


def test_pitch_rebound_closed_form_and_frontal_initial_rates():
    prep = S.prepare(S.load("frontal"))
    notes = prep.drive.notes
    rate0, w, z = notes["rate0_rad_s"], notes["omega_rad_s"], notes["zeta"]
    sol = solve_ivp(lambda t, y: [y[1], -2 * z * w * y[1] - w * w * y[0]], (0, 0.25),
                    [0.0, rate0], rtol=1e-11, atol=1e-13, dense_output=True)
    pitch = prep.drive.vom["pitch"]
    for t in (0.03, 0.12, 0.2):
        assert pitch(t)[0] == pytest.approx(sol.sol(t)[0], rel=1e-7, abs=1e-10)
    assert pitch(0.12)[1] == pytest.approx(0.0, abs=1e-9)          # largest pitch at 120 ms
    # §10.1 initial conditions of VOM: pelvis still, head at v0 with no vertical speed, all
    # torso pitch rates equal, head not rotating
    m, d = prep.sim.m, prep.sim.d
    v = impact.point_velocity(m, d, "element3")
    h = impact.point_velocity(m, d, "head")
    assert abs(v[0]) < 1e-9 and h[0] == pytest.approx(15 * MPH, rel=1e-9) and abs(h[2]) < 1e-9
    rates = prep.sim.posture.euler_rates
    np.testing.assert_allclose(rates[:3, 1], rate0, rtol=1e-9)
    np.testing.assert_allclose(rates[3], 0.0, atol=1e-9)


def test_comparison_hip_impact_conserves_angular_momentum():
    """The thesis's 4-unknown impact (10.1.12-13), here with the comparison model's own mass
    matrix: the hip stops, angular momentum about it is conserved (10.1.14)."""
    from vom_mj.occupant import parameters as params

    p = cmp.from_occupant(params.default_occupant())
    arm, v0 = 0.36, 15 * MPH
    sim = cmp.ComparisonSimulation(p)
    lay = sim.laws.layout
    sim.d.qvel[lay.root_dof["x"]] = v0
    mujoco.mj_kinematics(sim.m, sim.d)
    hip = kin.C @ sim.d.xpos[lay.torso] + np.array([0.0, 0.0, arm])
    before = impact.angular_momentum_about(sim.m, sim.d, hip)
    impact.stop_point(sim.m, sim.d, ("element1", (0.0, 0.0, arm)), "xyz")
    after = impact.angular_momentum_about(sim.m, sim.d, hip)
    np.testing.assert_allclose(after, before, rtol=1e-12, atol=1e-12)
    assert np.allclose(impact.point_velocity(sim.m, sim.d, ("element1", (0, 0, arm))), 0, atol=1e-12)
    rate, neck, _ = S.comparison_hip_impact(p, v0, arm)
    assert rate == pytest.approx(sim.d.qvel[lay.root_dof["pitch"]]) and rate < 0 < neck[1]


# ---------------------------------------------------------------------------------------------
# The comparison model

@pytest.fixture(scope="module")
def cparams():
    from vom_mj.occupant import parameters as params

    return cmp.from_occupant(params.default_occupant())


def test_comparison_matches_thesis_composites(cparams):
    deg = math.degrees
    assert (deg(cparams.stop_flexion), deg(cparams.stop_extension), deg(cparams.stop_roll),
            deg(cparams.stop_yaw)) == pytest.approx((70, 45, 50, 60))
    assert cparams.torso_mass == pytest.approx(ureg.Quantity(90.4, "lbf").to("N").magnitude
                                               / 9.80665, rel=1e-3)
    assert cparams.stop_bending_k[0] == pytest.approx(189 * FT_LB * 180 / math.pi, rel=1e-9)


def test_comparison_neck_coordinates_are_relative_euler_angles(cparams):
    sim = cmp.ComparisonSimulation(cparams, cmp.ComparisonPosture(
        torso=np.array([0.1, -0.2, 0.3, 0.4, -0.3, 0.2]), neck=np.array([0.5, -0.6, 0.3])))
    lay = sim.laws.layout
    a_t = kin.bowman_matrix(sim.d.xmat[lay.torso])
    a_h = kin.bowman_matrix(sim.d.xmat[lay.head])
    np.testing.assert_allclose(kin.euler_from_matrix(a_t), [0.4, -0.3, 0.2], atol=1e-12)
    np.testing.assert_allclose(kin.relative_euler(a_t, a_h), [0.5, -0.6, 0.3], atol=1e-12)
    np.testing.assert_allclose(kin.C @ sim.d.xpos[lay.torso], [0.1, -0.2, 0.3], atol=1e-12)


def test_comparison_stop_law_by_hand(cparams):
    p = cparams
    sim = cmp.ComparisonSimulation(p)
    lay = sim.laws.layout
    q = np.array([math.radians(65), math.radians(-80), math.radians(-52)])
    qd = np.array([1.0, -2.0, 3.0])
    for k in range(3):
        sim.d.qpos[lay.neck_qpos[k]], sim.d.qvel[lay.neck_dof[k]] = q[k], qd[k]
    ev = sim.laws.evaluate(sim.d)
    k_b, k_t, c_b, c_t = p.stop_bending_k[0], p.stop_twist_k[0], p.stop_bending_c[0], p.stop_twist_c[0]
    ramp = lambda dlt: min(1.0, dlt / p.ramp)
    d_yaw, d_pitch, d_roll = q[0] - p.stop_yaw, -q[1] - p.stop_flexion, -q[2] - p.stop_roll
    expect = [-k_t * d_yaw - c_t * qd[0] * ramp(d_yaw),
              k_b * d_pitch - c_b * qd[1] * ramp(d_pitch),
              k_b * d_roll - c_b * qd[2] * ramp(d_roll)]
    np.testing.assert_allclose(ev.moments["stop"], expect, rtol=1e-12)
    assert ev.moments["elastic"][1] == pytest.approx(-p.elastic_bending_k[0] * q[1])


def test_comparison_conserves_energy_through_stops(cparams):
    """No damping, g = 0: kinetic + stop + elastic potential is constant while the head
    swings into its stops (the moments are the potentials' gradients)."""
    import copy

    p = copy.deepcopy(cparams)
    p.stop_bending_c = [0.0] * 3
    p.stop_twist_c = [0.0] * 3
    p.gravity_on = False
    sim = cmp.ComparisonSimulation(p, cmp.ComparisonPosture(neck_rates=np.array([8.0, -20.0, 12.0])),
                                   timestep=2e-5)
    traj = sim.run(0.08)
    h = cmp.histories(sim, traj, every=50)
    kinetic = []
    d = mujoco.MjData(sim.m)
    for k in range(0, len(traj.time), 50):
        d.qpos[:], d.qvel[:] = traj.qpos[k], traj.qvel[k]
        mujoco.mj_forward(sim.m, d)
        mv = np.zeros(sim.m.nv)
        mujoco.mj_mulM(sim.m, d, mv, d.qvel)
        kinetic.append(0.5 * d.qvel @ mv)
    total = np.array(kinetic) + h["E_stop"] + h["E_elastic"]
    assert np.abs(h["neck.M_stop_pitch"]).max() > 100       # the stops were hit
    assert np.abs(total - total[0]).max() / total[0] < 1e-6


# ---------------------------------------------------------------------------------------------
# --set

def test_set_scenario_keys_and_parameters():
    scn = S.load("side", ["duration=0.1", 'neck.nt.muscle_bending.level=16 ft*lbf',
                          'excitation.delta_v="20 mph"', "parameters.t0=5 in",
                          "initial.neck.R=25.0"])
    assert scn.duration == 0.1
    assert scn.occupant.nt.muscle_bending.level == pytest.approx(16 * FT_LB)
    assert scn.occupant.t0 == pytest.approx(5 * 0.0254)
    assert scn.occupant.elements[0].length == pytest.approx(23 * 0.0254)  # the file's change
    assert scn.doc["excitation"]["delta_v"] == "20 mph"
    prep = S.prepare(scn)
    assert prep.drive.vom["y"](0.0)[1] == pytest.approx(-20 * MPH)
    assert prep.sim.posture.neck[1] == pytest.approx(math.radians(25))


# ---------------------------------------------------------------------------------------------
# Bad input: the file, the key and what is allowed

def _write(tmp_path, text, name="bad.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


BASE = """
name = "t"
duration = "10 ms"
[excitation]
kind = "table"
element = 1
[excitation.coordinates]
x = 0.0
"""


def _error(path, sets=()):
    with pytest.raises(S.ScenarioError) as err:
        S.prepare(S.load(path, sets))
    return str(err.value)


@pytest.mark.parametrize("extra, key, allowed", [
    ("colour = 3\n", "colour", "allowed keys are"),
    ("duration = 0\n", "duration", "> 0"),
    ("duration = \"-5 ms\"\n", "duration", "> 0"),
    ("camera = \"inside\"\n", "camera", "side, front, oblique, top"),
    ("timestep = \"1 s\"\n", "timestep", "<= duration"),
])
def test_bad_top_level(tmp_path, extra, key, allowed):
    text = BASE.replace('duration = "10 ms"\n', "") if key == "duration" else BASE
    path = _write(tmp_path, extra + text)
    msg = _error(path)
    assert str(path) in msg and key in msg and allowed in msg


def test_bad_parameter_key(tmp_path):
    path = _write(tmp_path, BASE + '[parameters]\n"neck.nt.stiffness" = 3\n')
    msg = _error(path)
    assert str(path) in msg and "stiffness" in msg and "allowed keys are" in msg
    msg = _error(_write(tmp_path, BASE, "b2.toml"), ["element[9].mass=1 kg"])
    assert "element[9].mass" in msg and "out of range" in msg


def test_bad_forced_coordinate(tmp_path):
    path = _write(tmp_path, BASE.replace("x = 0.0", "pitchh = 0.0"))
    msg = _error(path)
    assert str(path) in msg and "pitchh" in msg and "allowed: x, y, z, yaw, pitch, roll" in msg


@pytest.mark.parametrize("table, words", [
    ("t = [0.0, 0.01, 0.01, 0.02]\nq = [0, 1, 2, 3]\nqdot = [0, 0, 0, 0]\nqacc = [0, 0, 0, 0]",
     "strictly increasing"),
    ("t = [0.0, 0.01, 0.02, 0.03, 0.04]\nq = [0, 1, nan, 3, 4]", "NaN"),
    ("t = [0.0, 0.005]\nq = [0.0, 0.0]\nqdot = [0.0, 0.0]\nqacc = [0.0, 0.0]", "must cover the run"),
])
def test_bad_tables(tmp_path, table, words):
    path = _write(tmp_path, BASE + "[excitation.coordinates.pitch]\n" + table + "\n")
    msg = _error(path)
    assert str(path) in msg and "pitch" in msg and words in msg


def test_bad_excitation_and_initial(tmp_path):
    msg = _error(_write(tmp_path, BASE.replace('kind = "table"', 'kind = "shake"')))
    assert "excitation.kind" in msg and "pitch_rebound, lateral_pulse, car_yaw, table" in msg
    msg = _error(_write(tmp_path, BASE.replace("element = 1", "element = 7"), "e.toml"))
    assert "excitation.element" in msg and "1..3" in msg
    msg = _error(S.resolve("side"), ['excitation.pulse="0 ms"'])
    assert "excitation.pulse" in msg and "> 0" in msg
    msg = _error(S.resolve("side"), ["initial.neck.R=70.0"])     # outside the N-T cone
    assert "N-T" in msg and "outside a joint stop" in msg
    msg = _error(S.resolve("side"), ["initial.colour=1"])
    assert "colour" in msg and "allowed" in msg


# ---------------------------------------------------------------------------------------------
# vom run: all or nothing

def _leftovers(parent: Path, name: str):
    return [p for p in parent.iterdir() if p.name.startswith(f".{name}.")]


def test_failed_run_leaves_no_directory(tmp_path, monkeypatch):
    from vom_mj.report import reports

    out = tmp_path / "side"

    def broken(*args, **kwargs):
        raise RuntimeError("disk full (simulated)")

    monkeypatch.setattr(reports, "write_all", broken)
    with pytest.raises(RuntimeError, match="disk full"):
        S.run(S.load("side", ["duration=0.002"]), out, video=False, progress=False)
    assert not out.exists() and not _leftovers(tmp_path, "side")
    # an older run in the directory survives a failed new one
    from vom_mj.report import outputs

    out.mkdir()
    (out / outputs.MARKER).write_text(outputs.marker_text("run"))
    (out / "old.txt").write_text("kept")
    with pytest.raises(RuntimeError):
        S.run(S.load("side", ["duration=0.002"]), out, video=False, progress=False)
    assert (out / "old.txt").read_text() == "kept" and not _leftovers(tmp_path, "side")


def test_cli_run_and_errors(tmp_path):
    runner = CliRunner()
    out = tmp_path / "run"
    res = runner.invoke(main, ["run", "side", "--set", "duration=0.003", "--set",
                               "output_interval=0.001", "--out", str(out), "--no-video"])
    assert res.exit_code == 0, res.output
    for name in ("timeseries.csv", "timeseries.npz", "summary.json", "head_angles.png",
                 "joint_paths.png", "stick_figure.png"):
        assert (out / name).is_file(), name
    assert not _leftovers(tmp_path, "run")
    bad = runner.invoke(main, ["run", "side", "--set", "duration=-1", "--out", str(tmp_path / "x")])
    assert bad.exit_code == 2 and "duration" in bad.output and "> 0" in bad.output
    assert not (tmp_path / "x").exists()
    missing = runner.invoke(main, ["run", "nosuch"])
    assert missing.exit_code == 2 and "side" in missing.output   # lists the built-ins
    listing = runner.invoke(main, ["run", "--list"])
    assert listing.exit_code == 0 and "oblique-chest" in listing.output
