"""Error-controlled steps (plugins/stepper/stepper.c through vom_mj.sim.adaptive): the embedded
pair's weights and order, a closed-form problem solved to tolerance, repeat runs bit for bit,
rejected steps leaving no trace, forced motion followed, the resampling, bad tolerances
refused. Fast (a few seconds): small models, short runs."""

from __future__ import annotations

import ctypes
from fractions import Fraction as F

import mujoco
import numpy as np
import pytest

from vom_mj.crash import scenario as scenario_lib
from vom_mj.sim import adaptive
from vom_mj.sim.simulate import SimulationDiverged, check_prescription, integrate_auto

# A rigid body on a free joint, no gravity: torque-free rotation (an axisymmetric top when
# I1 == I2; a tumbling one otherwise).
TOP = """
<mujoco>
  <option gravity="0 0 0" timestep="1e-3" integrator="RK4"/>
  <worldbody>
    <body name="top">
      <freejoint/>
      <inertial pos="0 0 0" mass="1" diaginertia="{i1} {i2} {i3}"/>
    </body>
  </worldbody>
</mujoco>
"""


def top(inertia=(1.0, 2.0, 3.0), omega=(1.0, 5.0, 0.3)):
    m = mujoco.MjModel.from_xml_string(TOP.format(i1=inertia[0], i2=inertia[1], i3=inertia[2]))
    d = mujoco.MjData(m)
    d.qvel[:3] = (0.1, -0.2, 0.05)
    d.qvel[3:] = omega
    return m, d


def test_embedded_weights_meet_the_third_order_conditions_and_miss_the_fourth():
    # The tableau of stepper.c: RK4 plus the FSAL stage (c5 = 1, a5j = b_j).
    c = [F(0), F(1, 2), F(1, 2), F(1), F(1)]
    b = [F(1, 6), F(1, 3), F(1, 3), F(1, 6)]
    a = [[], [F(1, 2)], [F(0), F(1, 2)], [F(0), F(0), F(1)], b]
    bh = [F(1, 6), F(1, 3), F(1, 3), F(0), F(1, 6)]
    ac = [sum(aij * c[j] for j, aij in enumerate(row)) for row in a]
    ac2 = [sum(aij * c[j] ** 2 for j, aij in enumerate(row)) for row in a]
    assert sum(bh) == 1
    assert sum(x * y for x, y in zip(bh, c)) == F(1, 2)
    assert sum(x * y ** 2 for x, y in zip(bh, c)) == F(1, 3)
    assert sum(x * y for x, y in zip(bh, ac)) == F(1, 6)
    assert sum(x * y for x, y in zip(bh, ac2)) == F(7, 72) != F(1, 12)  # order 3, not 4
    # and b itself is RK4 (order 4): its estimate is e = h (b - bh) k = h/6 (k4 - k5)
    assert [x - y for x, y in zip(b + [F(0)], bh)] == [0, 0, 0, F(1, 6), F(-1, 6)]


def c_tableau(method: str):
    """(c, A, e) of a pair as the C stepper holds it (vom_stepper_tableau)."""
    lib = ctypes.CDLL(str(adaptive.library_path()))
    c, a, e = np.zeros(7), np.zeros(49), np.zeros(7)
    p = ctypes.POINTER(ctypes.c_double)
    n = lib.vom_stepper_tableau(adaptive.METHODS.index(method), c.ctypes.data_as(p),
                                a.ctypes.data_as(p), e.ctypes.data_as(p))
    return c[:n], a[:n * n].reshape(n, n), e[:n]


@pytest.mark.parametrize(("method", "order"), [("rk43", 4), ("dp54", 5)])
def test_c_tableaus_meet_their_order_conditions(method, order):
    c, a, e = c_tableau(method)
    b = a[-1]                       # FSAL: the last stage's row is the propagated solution
    bh = b - e                      # the embedded solution
    assert np.allclose(a.sum(axis=1), c, atol=1e-15) and c[-1] == 1.0

    def conditions(w):              # the order conditions up to order 5 (Butcher)
        ac, ac2, ac3 = a @ c, a @ c**2, a @ c**3
        return [(w.sum(), 1), (w @ c, 1 / 2), (w @ c**2, 1 / 3), (w @ ac, 1 / 6),
                (w @ c**3, 1 / 4), (w @ (c * ac), 1 / 8), (w @ ac2, 1 / 12), (w @ (a @ ac), 1 / 24),
                (w @ c**4, 1 / 5), (w @ (c**2 * ac), 1 / 10), (w @ (c * ac2), 1 / 15),
                (w @ ac3, 1 / 20), (w @ (ac * ac), 1 / 20), (w @ (c * (a @ ac)), 1 / 30),
                (w @ (a @ ac2), 1 / 60), (w @ (a @ (c * ac)), 1 / 40),
                (w @ (a @ (a @ ac)), 1 / 120)]

    counts = {1: 1, 2: 2, 3: 4, 4: 8, 5: 17}   # conditions for orders 1..p
    for w, p in ((b, order), (bh, order - 1)):
        got = conditions(w)
        assert all(abs(x - y) < 1e-13 for x, y in got[:counts[p]]), (method, p)
        if p + 1 in counts:  # and no higher (the order-6 conditions are not listed here)
            assert any(abs(x - y) > 1e-6 for x, y in got[counts[p]:counts[p + 1]]), (method, p)


def one_step_error(h: float, method: str = "rk43") -> float:
    """The stepper's error ratio (tol 1: max |e_i| / (1 + s_i)) of one step h of the top."""
    m, d = top()
    s = adaptive._Stepper(t_end=h, tol=1.0, h_min=h / 2, h_max=h, safety=0.9, grow=5.0,
                          shrink=0.2, vmax=1e5, capacity=1, fixed=0, force_reject=-1,
                          norm=0, method=adaptive.METHODS.index(method), h=h)
    rows = [np.empty(1), np.empty((1, m.nq)), np.empty((1, m.nv)), np.empty((1, m.na)),
            np.empty((1, m.nv)), np.empty((1, m.na))]
    hist = np.empty(1), np.empty(1, dtype=np.intc)
    status = adaptive._library()(m._address, d._address, ctypes.byref(s),
                                 *(r.ctypes.data_as(adaptive._P) for r in rows),
                                 hist[0].ctypes.data_as(adaptive._P),
                                 hist[1].ctypes.data_as(ctypes.POINTER(ctypes.c_int)), None)
    assert status == adaptive.DONE and s.rows == 1
    return s.err_last


@pytest.mark.parametrize(("method", "ratio"), [("rk43", 16.0), ("dp54", 32.0)])
def test_local_error_estimates_scale_as_h_to_the_order_plus_one(method, ratio):
    # rk43: O(h^4), halving h divides it by 16 (a third-order estimate would give 8);
    # dp54: O(h^5), 32
    e = [one_step_error(h, method) for h in (8e-3, 4e-3, 2e-3)]
    ratios = [e[0] / e[1], e[1] / e[2]]
    assert all(0.85 * ratio < r < 1.15 * ratio for r in ratios), ratios


def test_fixed_steps_converge_at_order_four():
    # the C stages in fixed mode: the global error of the tumbling top at t = 1 s against
    # steps 8x finer; halving h divides it by ~16 (16.06 with the reference's own error)
    end = {}
    for h in (4e-3, 2e-3, 5e-4):
        m, d = top()
        end[h] = adaptive.run_adaptive(m, d, 1.0, h0=h, fixed=True, method="rk43").qvel[-1]
    e1 = np.abs(end[4e-3] - end[5e-4]).max()
    e2 = np.abs(end[2e-3] - end[5e-4]).max()
    assert 14.0 < e1 / e2 < 18.0, (e1, e2)


def test_fixed_steps_equal_mujoco_rk4_to_round_off():
    m, d = top()
    ours = adaptive.run_adaptive(m, d, 0.1, h0=1e-3, fixed=True, method="rk43")
    m, d = top()
    mujoco.mj_forward(m, d)
    for _ in range(100):
        mujoco.mj_step(m, d)
    assert np.abs(ours.qpos[-1] - d.qpos).max() < 1e-14
    assert np.abs(ours.qvel[-1] - d.qvel).max() < 1e-13
    assert ours.time[-1] == pytest.approx(0.1, abs=1e-15)


def symmetric_top_omega(t, i1, i3, w0):
    """Torque-free axisymmetric top (I1 = I2): body rates (w1, w2) turn at (I3 - I1) / I1 w3."""
    rate = (i3 - i1) / i1 * w0[2]
    c, s = np.cos(rate * t), np.sin(rate * t)
    return np.column_stack([w0[0] * c - w0[1] * s, w0[0] * s + w0[1] * c,
                            np.full_like(t, w0[2])])


@pytest.mark.parametrize("method", adaptive.METHODS)
@pytest.mark.parametrize("tol", [1e-6, 1e-9])
def test_closed_form_top_solved_to_tolerance(tol, method):
    w0 = (2.0, -1.0, 7.0)
    m, d = top((2.0, 2.0, 3.0), w0)
    run = adaptive.run_adaptive(m, d, 2.0, tol, method=method)
    exact = symmetric_top_omega(run.time, 2.0, 3.0, w0)
    err = np.abs(run.qvel[:, 3:] - exact).max()
    # 2 s, ~28 turns of the body rates: the global error stays within a few tolerances of
    # the largest rate (a first-order method or a wrong rotation would be off by O(1))
    assert err < 20 * tol * (1 + np.abs(w0).max()), err
    # and the step is chosen: tighter tolerance, more steps, as tol^(-1/4)
    assert run.history.accepted > 5


@pytest.mark.parametrize(("method", "low", "high"), [("rk43", 3.5, 4.6), ("dp54", 2.6, 3.5)])
def test_steps_follow_the_tolerance_to_one_over_order_plus_one(method, low, high):
    # 256x tighter: rk43 256^(1/4) = 4 times the steps (1/3 would give 6.3, 1/5 3.0);
    # dp54 256^(1/5) = 3.03 (1/4 would give 4)
    m, d = top()
    n1 = adaptive.run_adaptive(m, d, 2.0, 1e-6, h_max=1.0, method=method).history.accepted
    m, d = top()
    n2 = adaptive.run_adaptive(m, d, 2.0, 1e-6 / 256, h_max=1.0,
                               method=method).history.accepted
    assert low < n2 / n1 < high, (n1, n2)


def test_resample_is_exact_at_the_steps_and_fourth_order_between():
    m, d = top()
    run = adaptive.run_adaptive(m, d, 1.0, 1e-8)
    qpos, qvel, _ = adaptive.resample(m, run, run.time)
    assert np.abs(qpos - run.qpos).max() < 1e-15 and np.abs(qvel - run.qvel).max() < 1e-15
    mid = 0.5 * (run.time[1:] + run.time[:-1])
    qpos, qvel, _ = adaptive.resample(m, run, mid)
    m2, d2 = top()
    fine = adaptive.run_adaptive(m2, d2, 1.0, 1e-12)
    fq, fv, _ = adaptive.resample(m2, fine, mid)
    h = np.diff(run.time).max()
    quat = np.abs(np.abs(np.sum(qpos[:, 3:] * fq[:, 3:], axis=1)) - 1).max()
    # cubic Hermite: O(h^4) in between (h ~ 10 ms here: linear would leave ~1e-4)
    assert np.abs(qvel - fv).max() < 50 * h**4 * 625, np.abs(qvel - fv).max()
    assert np.abs(qpos[:, :3] - fq[:, :3]).max() < 1e-7
    assert quat < 1e-12
    assert np.abs(np.linalg.norm(qpos[:, 3:], axis=1) - 1).max() < 1e-12


@pytest.fixture(scope="module")
def side_auto():
    scn = scenario_lib.load("side", ["duration=0.06", "comparison=false", "video=false",
                                     'timestep="auto"'])
    return scn, scenario_lib.prepare(scn)


def fresh_run(prep, duration, **options):
    sim = prep.sim
    start = getattr(prep, "_start", None)
    if start is None:
        start = prep._start = (sim.d.qpos.copy(), sim.d.qvel.copy(), sim.d.act.copy())
    sim.set_state(*start, time=0.0)
    return sim.run(duration, **options)


def test_repeat_runs_are_bit_identical(side_auto):
    scn, prep = side_auto
    a = fresh_run(prep, scn.duration)
    b = fresh_run(prep, scn.duration)
    for key in ("time", "qpos", "qvel", "act", "qacc", "act_dot"):
        assert np.array_equal(getattr(a, key), getattr(b, key)), key
    assert np.array_equal(a.history.h, b.history.h)
    assert a.history.rejections > 0  # the run met stop entries and retried steps


def test_rejected_steps_leave_no_trace(side_auto):
    scn, prep = side_auto
    plain = fresh_run(prep, scn.duration)
    forced = fresh_run(prep, scn.duration, force_reject=7)
    assert forced.history.rejections == plain.history.rejections + 1
    assert forced.history.rejected[7] == plain.history.rejected[7] + 1
    for key in ("time", "qpos", "qvel", "act", "qacc", "act_dot"):
        assert np.array_equal(getattr(plain, key), getattr(forced, key)), key


def test_forced_motion_followed_within_the_prescription_tolerance(side_auto):
    scn, prep = side_auto
    traj = fresh_run(prep, scn.duration)
    assert not traj.uniform and np.ptp(np.diff(traj.time)) > 1e-5  # steps vary
    worst = check_prescription(prep.forcing, prep.sim.m, traj)
    # knots at adaptive.FORCING_SPACING: well inside check_prescription's 1e-6
    assert max(worst.values()) < 1e-7, worst


def test_uniform_rows_for_the_reports(side_auto):
    from vom_mj.report.record import uniform_grid

    scn, prep = side_auto
    traj = fresh_run(prep, scn.duration)
    grid = uniform_grid(0.0, scn.duration, scn.timestep)
    assert grid.size == 601 and grid[-1] == scn.duration
    rows = traj.resampled(prep.sim.m, grid)
    assert rows.uniform and rows.history is traj.history
    assert np.allclose(np.diff(rows.time), scn.timestep, rtol=0, atol=1e-15)


def test_step_below_the_minimum_stops_naming_the_time(side_auto):
    scn, prep = side_auto
    with pytest.raises(SimulationDiverged, match=r"at t = 0\.0[0-9]* s: the error-controlled step "
                                                 r"fell below 0\.0001 s"):
        fresh_run(prep, scn.duration, h_min=1e-4)


@pytest.mark.parametrize(("value", "text"), [(0, "0"), (-1e-6, "-1e-6"), (1.0, "1.0"),
                                           (1e-13, "1e-13"), ("1e-6", '"1e-6"'),
                                           (True, "true"), (float("nan"), "nan")])
def test_bad_tolerances_refused_naming_the_key_and_range(value, text):
    with pytest.raises(scenario_lib.ScenarioError, match=r"--set tolerance=.*: tolerance = .*"
                                                         r"allowed range is \[1e-12, 0\.01\]"):
        scenario_lib.load("side", ['timestep="auto"', f"tolerance={text}"])
    with pytest.raises(ValueError, match=r"tolerance = .*allowed range is \[1e-12, 0\.01\]"):
        m, d = top()
        integrate_auto(m, d, 0.01, value)


def test_tolerance_needs_auto_and_batch_runs_keep_it():
    with pytest.raises(scenario_lib.ScenarioError, match='tolerance = 1e-06: applies only with '
                                                         'timestep = "auto"'):
        scenario_lib.load("side", ["tolerance=1e-6"])
    scn = scenario_lib.load("side", ['timestep="auto"', "duration=0.01"])
    assert scn.tolerance == 1e-6 and scn.timestep == 1e-4   # side's own auto_tolerance
    # a batch run (a sweep case) takes the error-controlled steps itself (tests/test_sweep_auto)
    prep = scenario_lib.prepare(scn, simulation=False)
    assert prep.sim is None and prep.scenario.tolerance == 1e-6


def test_a_scenario_s_own_auto_tolerance_is_the_default_a_tolerance_overrides():
    auto = 'timestep="auto"'
    assert scenario_lib.load("frontal", [auto]).tolerance == adaptive.DEFAULT_TOLERANCE
    assert scenario_lib.load("frontal", [auto, "auto_tolerance=1e-5"]).tolerance == 1e-5
    assert scenario_lib.load("side", [auto, "tolerance=3e-7"]).tolerance == 3e-7
    # the file's choice for its own crash: allowed with a fixed step, where it does nothing
    assert scenario_lib.load("side").tolerance is None
    assert scenario_lib.load("frontal", ["auto_tolerance=1e-5"]).tolerance is None
    # and checked whatever the step, naming the key and the range
    for sets in (["auto_tolerance=0.5"], [auto, "auto_tolerance=0"], [auto, 'auto_tolerance="x"']):
        with pytest.raises(scenario_lib.ScenarioError,
                           match=r"--set auto_tolerance=.*: auto_tolerance = .*allowed range is "
                                 r"\[1e-12, 0\.01\]"):
            scenario_lib.load("side", sets)


def test_vom_run_takes_auto_end_to_end(tmp_path):
    # the reports' uniform rows: the accepted steps resampled onto the 0.1 ms grid
    scn = scenario_lib.load("side", ["duration=0.02", 'timestep="auto"', "comparison=false"])
    result = scenario_lib.run(scn, tmp_path / "out", video=False, progress=False)
    steps = result.summary["scenario"]["step_control"]
    assert steps["timestep"] == "auto" and steps["tolerance"] == scn.tolerance == 1e-6
    assert 0 < steps["accepted_steps"] < 200 and steps["h_max_s"] > 1e-4  # steps grew
    rows = np.loadtxt(tmp_path / "out" / "timeseries.csv", delimiter=",", skiprows=1)
    assert np.allclose(np.diff(rows[:, 0]), scn.output_interval, rtol=0, atol=1e-12)
    assert rows[-1, 0] == pytest.approx(0.02, abs=1e-15)


@pytest.mark.parametrize("tol", [1e-6, 1e-8])
def test_thesis_d2_twist_closed_form_solved_to_tolerance(tol):
    # SPEC §8 / thesis D.2 (vom_mj.verify.appendix_d): three elements twisting on linear stops
    # from +psi0, 0, -psi0, on the plugin path with error-controlled steps (no step cap, so the
    # tolerance alone sets the steps). The error follows the tolerance: ~4.5 tol psi0 here.
    from vom_mj.report.results import histories
    from vom_mj.sim.state import Posture
    from vom_mj.verify import appendix_d
    from vom_mj.verify.setups import bare_occupant, rest_head, simulation

    d2 = appendix_d.D2
    occ = bare_occupant(inertia=(0.1, 0.1, d2["I"]))
    for j in occ.joints:
        j.stop_twist, j.ramp = 0.0, 0.0
        j.stop_twist_k, j.stop_twist_c = [d2["k"], 0.0, 0.0], [d2["c"], 0.0, 0.0]
    posture = Posture.upright(occ)
    posture.euler[:3, 0] = [d2["psi0"], 0.0, -d2["psi0"]]
    sim = simulation(occ, posture, "plugin", timestep=d2["h"], tolerance=tol)
    rest_head(sim)
    res = histories(sim, sim.run(d2["duration"], h_max=1.0))
    psi1, dissipated = appendix_d.d2_closed_form(res["time"])
    err = np.abs(res["euler"][:, 0, 0] - psi1).max() / d2["psi0"]
    assert 0.5 * tol < err < 10 * tol, err
    assert np.abs(res["euler"][:, 2, 0] + res["euler"][:, 0, 0]).max() < 1e-12
    e_diss = np.abs(res["E_dissipated"] - dissipated).max() / (d2["k"] * d2["psi0"] ** 2)
    assert e_diss < 10 * tol, e_diss


def test_auto_peaks_come_from_every_accepted_step():
    """Under timestep = "auto" the summary's peaks are taken over the accepted steps as well as
    the resampled uniform rows: each equals the extreme of the union, and somewhere the
    accepted steps hold a peak the grid alone would have missed."""
    from vom_mj.crash import scenario as S
    from vom_mj.report import record, tables

    scn = S.load("frontal", ["timestep=auto", "duration=0.06", "comparison=false"])
    prep = S.prepare(scn)
    traj, _ = S.simulate(prep, progress=False)
    rec = record.Record.of(prep, traj)
    assert rec.steps is not None
    cols = tables.vom_columns(rec)
    peaks = tables.vom_summary(rec, cols)["peaks"]
    scols = tables._step_columns(rec)
    beyond = 0
    for key, p in peaks.items():
        if key not in scols:
            continue
        assert p["max"] == max(float(np.max(cols[key])), float(np.max(scols[key])))
        assert p["min"] == min(float(np.min(cols[key])), float(np.min(scols[key])))
        beyond += p["max"] > float(np.max(cols[key])) or p["min"] < float(np.min(cols[key]))
    assert beyond > 0


def test_knots_by_kind_of_prescription():
    # functions marked smooth take ANALYTIC_SPACING; measured motion, the vehicle pulses and any
    # unmarked function the finer FORCING_SPACING (their qacc has corners at the steps' scale)
    from vom_mj.sim.forcing import Forcing
    from vom_mj.sim.prescription import Constant, Function
    from vom_mj.sim.pulse import acceleration_table, half_sine

    def sine(**kw):
        return Function(np.sin, np.cos, lambda t: -np.sin(t), **kw)

    assert adaptive.FORCING_SPACING < adaptive.ANALYTIC_SPACING
    assert adaptive.knot_spacing(sine(smooth=True)) == adaptive.ANALYTIC_SPACING
    for rough in (sine(), half_sine(10.0, 0.08),
                  acceleration_table([0, 0.05, 0.1], [0, -200, 0])):
        assert adaptive.knot_spacing(rough) == adaptive.FORCING_SPACING
    lib = {name: scenario_lib.prepare(scenario_lib.load(name, ["comparison=false",
                                                               "video=false"]), simulation=False)
           for name in ("nbdl-12g", "side", "frontal", "oblique-chest")}
    kinds = {name: {adaptive.knot_spacing(p) for p in prep.forcing.prescriptions.values()
                    if isinstance(p, Function)} for name, prep in lib.items()}
    assert kinds == {"nbdl-12g": {adaptive.FORCING_SPACING}, "side": {adaptive.ANALYTIC_SPACING},
                     "frontal": {adaptive.ANALYTIC_SPACING},
                     "oblique-chest": {adaptive.ANALYTIC_SPACING}}
    f = Forcing({"pitch": sine(smooth=True), "z": sine(), "yaw": Constant(0.1)}, element=1)
    tables = dict(zip(f.names, f.native_tables(0.01, 1e-4, adaptive.knot_spacing)))
    (tp, qp, *_), (tz, *_), (ty, qy, *_) = (tables[k] for k in ("pitch", "z", "yaw"))
    np.testing.assert_allclose(np.diff(tp), adaptive.ANALYTIC_SPACING, rtol=1e-9)
    np.testing.assert_allclose(np.diff(tz), adaptive.FORCING_SPACING, rtol=1e-9)
    assert tp[-1] >= 0.01 and tz[-1] >= 0.01 and ty.size == 1 and qy[0] == 0.1
    np.testing.assert_array_equal(qp, np.sin(tp))
