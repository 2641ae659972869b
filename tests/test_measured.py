"""The measured-motion excitation (vom_mj.sim.measured, kind = "measured"), the start at rest
under gravity (vom_mj.sim.equilibrium, [initial] rest = true), the NBDL scenarios, and the
refusal of bad measured files."""

from __future__ import annotations

import copy
import math

import mujoco
import numpy as np
import pytest

from vom_mj.crash import scenario as sc
from vom_mj.laws import kinematics as kin
from vom_mj.occupant.geometry import muscle_elements
from vom_mj.occupant.kept import Kept
from vom_mj.sim import equilibrium, initial, measured
from vom_mj.sim import forcing as forcing_stage
from vom_mj.sim.simulate import check_prescription

G = 9.80665
ONE_ELEMENT = {"joint": [], "element": [{
    "name": "chest", "mass": "1.383 slug",
    "inertia": ["2.45 lbf*in*s**2", "1.81 lbf*in*s**2", "1.80 lbf*in*s**2"],
    "length": "11.33 in", "offset": "4.6 in"}]}
COLUMNS = {"t": {"column": "t_ms", "unit": "ms"}, "ax": {"column": "t1_ax_g", "unit": "g"},
           "az": {"column": "t1_az_g", "unit": "g"}, "pitch": {"column": "t1_roty", "unit": "rad"}}


def _write(path, t_ms, columns: dict) -> None:
    names = ["t_ms", *columns]
    rows = [",".join(names)]
    for k, t in enumerate(t_ms):
        rows.append(",".join([repr(float(t))] + [repr(float(columns[n][k])) for n in columns]))
    path.write_text("\n".join(rows) + "\n")


def _scenario(tmp_path, csv="m.csv", duration="60 ms", rest=True, columns=None, **excitation):
    doc = {"name": "m", "duration": duration, "timestep": "0.1 ms", "comparison": False,
           "video": False, "parameters": ONE_ELEMENT,
           "excitation": {"kind": "measured", "element": 1, "file": csv, "axes": "nbdl-lab",
                          "point": "nt", "columns": columns or COLUMNS, **excitation}}
    if rest:
        doc["initial"] = {"rest": True}
    return sc.from_dict(doc, tmp_path / "m.toml")


def _run(scn):
    """prepare + simulate as `vom run` does, with the drive's elastic references (the
    Simulation's equilibrium) whether or not running.prepare passes them yet."""
    table = scn.doc["excitation"]
    posture = initial.posture_from_spec(scn.occupant, scn.doc.get("initial", {}))
    drive = sc.EXCITATIONS[table["kind"]](scn, table, posture)
    forcing = forcing_stage.Forcing(drive.vom, element=drive.element, where="test")
    sim = forcing.simulation(scn.occupant, drive.posture, timestep=scn.timestep,
                             forcing_horizon=scn.duration, equilibrium=drive.references)
    traj = sim.run(scn.duration)
    check_prescription(forcing, sim.m, traj)
    return drive, forcing, sim, traj


def _body_history(sim, traj, name: str):
    """Bowman positions (k, 3) and matrices A (k, 3, 3) of a body over a trajectory."""
    m, d = sim.m, mujoco.MjData(sim.m)
    b = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name)
    pos, mats = [], []
    for q in traj.qpos:
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        pos.append(kin.C @ d.xipos[b])
        mats.append(kin.bowman_matrix(d.xmat[b]))
    return np.array(pos), np.array(mats)


def _head_acceleration_g(sim, traj) -> np.ndarray:
    pos, _ = _body_history(sim, traj, "head")
    h = traj.time[1] - traj.time[0]
    return np.linalg.norm(np.diff(pos, 2, axis=0), axis=1) / h ** 2 / G


# ---------------------------------------------------------------------------------------------

def test_rotated_offset_and_derivatives_match_bowman_euler():
    """measured._rotated: R d, (R d)', (R d)'' for R the element's Bowman rotation (the
    transpose of kinematics.matrix_from_euler) with yaw, pitch, roll moving at constant
    acceleration, against R d itself and its central differences, for several states."""
    rng = np.random.default_rng(1)
    for _ in range(5):
        e, r, a = rng.normal(size=(3, 3)) * [[1.5], [8.0], [200.0]]
        d = rng.normal(size=3) * 0.1

        def moved(t, e=e, r=r, a=a, d=d):
            return kin.matrix_from_euler(*(e + r * t + 0.5 * a * t * t)).T @ d

        p, v, acc = measured._rotated(*([np.array([x[2 - k]]) for k in range(3)]
                                        for x in (e, r, a)), d)
        np.testing.assert_allclose(p[:, 0], moved(0.0), rtol=0, atol=1e-15)
        h = 1e-6   # central differences: truncation and round-off ~1e-10 of |v| here
        fd = (moved(h) - moved(-h)) / (2 * h)
        assert np.abs(v[:, 0] - fd).max() <= 1e-8 * np.abs(v).max()
        h = 3e-5   # second differences: truncation ~1e-7 of |a| here (falls as h^2)
        fd = (moved(h) - 2 * moved(0.0) + moved(-h)) / h ** 2
        assert np.abs(acc[:, 0] - fd).max() <= 1e-6 * np.abs(acc).max()


def test_axis_conventions():
    v = {0: np.array([1.0]), 1: np.array([2.0]), 2: np.array([3.0])}
    moves, turns = measured._convert("nbdl-lab", v, v, "x")
    assert [float(moves[i][0]) for i in range(3)] == [1.0, -2.0, -3.0]
    assert [float(turns[i][0]) for i in range(3)] == [1.0, -2.0, -3.0]  # roll, pitch, yaw
    for same in ("bowman", "sae-j211"):
        moves, turns = measured._convert(same, v, v, "x")
        assert [float(moves[i][0]) for i in range(3)] == [1.0, 2.0, 3.0]
    # the Euler map of the 180 deg turn about x is exact: C Rz Ry Rx C = Rz(-) Ry(-) Rx(+)
    c = np.diag([1.0, -1.0, -1.0])
    lab = kin.matrix_from_euler(0.3, 0.5, -0.7).T
    assert np.allclose(c @ lab @ c, kin.matrix_from_euler(-0.3, -0.5, -0.7).T, atol=1e-14)


@pytest.mark.parametrize("given", ["angle", "rate"])
def test_measured_rotation_and_translation_reproduced(tmp_path, given):
    """A synthetic smooth T1 motion (lab axes) is reproduced: the chest's Bowman pitch to
    1e-4 rad (from the angle, or from its rate in deg/s), its mass centre x, z to the exact
    transport of the integrated T1 motion."""
    t = np.arange(0.0, 200.01, 0.5)  # ms
    s = t / 1e3
    w = 2 * math.pi / 0.15
    roty = 0.25 * np.sin(0.5 * w * s) ** 2                       # flexion (lab +y), rad
    if given == "rate":
        roty = np.degrees(0.125 * w * np.sin(w * s))              # deg/s
    ax = -8.0 * np.sin(w * s) * (s < 0.15)                       # g
    az = 1.5 * np.sin(2 * w * s) * (s < 0.15)
    _write(tmp_path / "m.csv", t, {"t1_ax_g": ax, "t1_az_g": az, "t1_roty": roty})
    columns = dict(COLUMNS)
    if given == "rate":
        columns["pitch"] = {"column": "t1_roty", "unit": "deg/s"}
    scn = _scenario(tmp_path, duration="150 ms", rest=False, columns=columns)
    drive, _forcing, sim, traj = _run(scn)
    pos, mats = _body_history(sim, traj, "element1")
    pitch = np.array([kin.euler_from_matrix(a)[1] for a in mats])
    expect = -0.25 * np.sin(0.5 * w * traj.time) ** 2
    err = float(np.max(np.abs(pitch - expect)))
    assert err < 1e-4, err
    # T1 displacement: the double integral of the cubic interpolant of the acceleration
    # (here by the trapezoid rule on a fine grid: independent of the exact antiderivative)
    from scipy.integrate import cumulative_trapezoid
    from scipy.interpolate import make_interp_spline

    fine = np.linspace(0, 0.15, 30001)
    a_fine = make_interp_spline(s, ax * G, k=3)(fine)
    x_t1 = cumulative_trapezoid(cumulative_trapezoid(a_fine, fine, initial=0), fine, initial=0)
    nt = np.asarray(drive.notes["point_m"])
    x_nt = pos[:, 0] + np.einsum("kji,j->ki", mats, nt)[:, 0]   # A^T r: body -> inertial
    assert np.max(np.abs(x_nt - x_nt[0] - np.interp(traj.time, fine, x_t1))) < 1e-6


def test_rest_start_holds_the_head_still(tmp_path):
    t = np.arange(0.0, 100.01, 0.5)
    zero = np.zeros_like(t)
    _write(tmp_path / "m.csv", t, {"t1_ax_g": zero, "t1_az_g": zero, "t1_roty": zero})
    scn = _scenario(tmp_path, duration="50 ms")
    drive, _, sim, traj = _run(scn)
    acc = _head_acceleration_g(sim, traj)
    assert acc.max() < 0.01, acc.max()
    notes = drive.notes["rest"]
    assert 0.2 < notes["neck_compression_mm"] < 0.4   # 70 N on 254 kN/m: 0.276 mm
    weight_moment = scn.occupant.head.mass * scn.occupant.gravity * scn.occupant.head.d
    assert abs(abs(notes["nh_elastic_preload_N_m"]) - weight_moment) < 1e-6 * weight_moment
    # without the rest start the head falls at once
    scn = _scenario(tmp_path, duration="50 ms", rest=False)
    _, _, sim, traj = _run(scn)
    assert _head_acceleration_g(sim, traj).max() > 0.05


def test_rest_refused_where_it_cannot_hold(tmp_path):
    occ = sc.load("side").occupant   # n = 3: torso joints without elastic stiffness
    from vom_mj.sim import state

    with pytest.raises(equilibrium.RestError, match="joint1"):
        equilibrium.rest(occ, state.Posture.upright(occ))
    scn = sc.load("frontal", [("initial.rest=true")])
    with pytest.raises(sc.ScenarioError, match="all\\s+six coordinates"):
        sc.prepare(scn, simulation=False)
    with pytest.raises(sc.ScenarioError, match="rest = 1"):
        sc.prepare(sc.load("side", ["initial.rest=1"]), simulation=False)


def _same_rest(a, b) -> bool:
    import pickle

    return pickle.dumps((a.posture, a.references, a.notes)) == \
        pickle.dumps((b.posture, b.references, b.notes))


def test_rest_solutions_are_kept_by_their_inputs(monkeypatch):
    """rest keeps its solutions by their inputs without the Maxwell muscles: solved afresh,
    other muscle levels (active or not) give the same solution to the bit, so a kept one
    serves them; a changed elastic law or posture is solved again; a kept solution is handed
    out as a copy."""
    import dataclasses

    from vom_mj.sim import state

    occ = sc.load("nbdl-12g").occupant
    posture = state.Posture.upright(occ)
    posture.euler[0, 1] = -0.2
    variants = []
    for level in (0.0, 3.0, 30.0):
        o = copy.deepcopy(occ)
        o.nt.muscle_bending = dataclasses.replace(o.nt.muscle_bending, level=level)
        o.nh.muscle_bending = dataclasses.replace(o.nh.muscle_bending, level=level / 2)
        o.neck.muscle = dataclasses.replace(o.neck.muscle, level=level * 10)
        variants.append(o)
    assert len(muscle_elements(variants[2])) > len(muscle_elements(variants[0])) == 0
    solved = []
    for o in variants:                      # each solved afresh
        monkeypatch.setattr(equilibrium, "SOLVED", Kept(16, copy=copy.deepcopy))
        solved.append(equilibrium.rest(o, posture))
    assert all(_same_rest(solved[0], r) for r in solved[1:])
    calls = []
    real = equilibrium._solve
    monkeypatch.setattr(equilibrium, "_solve", lambda *a: calls.append(a) or real(*a))
    monkeypatch.setattr(equilibrium, "SOLVED", Kept(16, copy=copy.deepcopy))
    first = equilibrium.rest(variants[0], posture)
    first.references.euler[:] = 99.0        # the caller's copy
    again = equilibrium.rest(variants[2], posture)
    assert len(calls) == 1 and _same_rest(again, solved[0])
    stiffer = copy.deepcopy(occ)
    stiffer.nt.elastic_bending_k = [2 * k for k in stiffer.nt.elastic_bending_k]
    other = equilibrium.rest(stiffer, posture)
    moved = copy.deepcopy(posture)
    moved.euler[0, 1] = -0.25
    equilibrium.rest(occ, moved)
    assert len(calls) == 3 and not _same_rest(other, solved[0])


def test_measured_motions_are_kept_by_their_inputs(tmp_path, monkeypatch):
    """measured_motion hands out the motion it built for the same inputs (a copy of its
    notes), and builds anew when the file's bytes or an input change; a motion's remembered
    samplings (the last three) give the numbers a fresh motion computes."""
    monkeypatch.setattr(measured, "MOTIONS", Kept(4))
    t = np.arange(0.0, 100.01, 0.5)
    path = tmp_path / "m.csv"
    _write(path, t, {"t1_ax_g": np.sin(t / 9), "t1_az_g": 0.2 * t / 100,
                     "t1_roty": np.cos(t / 20)})
    args = {"axes": "nbdl-lab", "time_offset": 0.0, "position0": [0.1, 0.0, -0.5],
            "euler0": [0.0, -0.1, 0.0], "offset": [0.02, 0.0, -0.05], "duration": 0.06,
            "timestep": 1e-4, "where": "test"}
    first, notes = measured.measured_motion(path, COLUMNS, **args)
    notes["samples"] = -1
    again, notes2 = measured.measured_motion(path, COLUMNS, **args)
    assert again is first and notes2["samples"] == t.size
    fresh, _ = measured._measured_motion(path, COLUMNS, **args)
    grid = np.linspace(0.0, 0.06, 6001)
    steps = np.sort(np.random.default_rng(3).uniform(0.0, 0.06, 700))
    for times in (grid, steps, np.array([0.0]), grid, np.array([0.01]), steps, grid):
        got, want = first.evaluate(times), fresh.evaluate(times)
        fresh._sampled.clear()                  # the reference computes every time
        for name in want:
            for a, b in zip(got[name], want[name]):
                assert np.array_equal(a, b), name
    other, _ = measured.measured_motion(path, COLUMNS, **{**args, "time_offset": 0.001})
    assert other is not first
    _write(path, t, {"t1_ax_g": np.sin(t / 8), "t1_az_g": 0.2 * t / 100,
                     "t1_roty": np.cos(t / 20)})
    changed, _ = measured.measured_motion(path, COLUMNS, **args)
    assert changed is not first
    assert not np.array_equal(changed.evaluate(grid)["x"][2], first.evaluate(grid)["x"][2])


def test_nbdl_scenarios_load_and_prepare():
    for name in ("nbdl-8g", "nbdl-12g"):
        scn = sc.load(name)
        prep = sc.prepare(scn, simulation=False)
        assert prep.drive.references is not None
        assert prep.drive.notes["rest"]["residual_N"] < 1e-9
        assert "NBDL" in scn.source


def test_batch_set_up_reads_the_measured_file_again_when_it_changes(tmp_path, monkeypatch):
    """The batch path keeps a measured scenario's drive by its inputs, the file's bytes among
    them: the same file is kept, a rewritten one is read again."""
    from vom_mj.crash.scenario import running

    monkeypatch.setattr(running, "BATCH", Kept(16, copy=running._handed))
    t = np.arange(0.0, 100.01, 0.5)
    _write(tmp_path / "m.csv", t, {"t1_ax_g": np.zeros_like(t), "t1_az_g": np.zeros_like(t),
                                   "t1_roty": np.zeros_like(t)})
    scn = _scenario(tmp_path, duration="20 ms", rest=False)
    first = sc.prepare(scn, simulation=False)
    assert len(running.BATCH) == 1
    assert sc.prepare(scn, simulation=False).forcing is first.forcing   # kept
    _write(tmp_path / "m.csv", t, {"t1_ax_g": np.full_like(t, 2.0), "t1_az_g": np.zeros_like(t),
                                   "t1_roty": np.zeros_like(t)})
    again = sc.prepare(scn, simulation=False)
    assert again.forcing is not first.forcing and len(running.BATCH) == 2
    x = again.forcing.prescriptions["x"]
    assert abs(x(0.01)[2] - first.forcing.prescriptions["x"](0.01)[2]) > 1.0   # 2 g now


def test_vom_run_uses_the_rest_references(tmp_path):
    t = np.arange(0.0, 100.01, 0.5)
    zero = np.zeros_like(t)
    _write(tmp_path / "m.csv", t, {"t1_ax_g": zero, "t1_az_g": zero, "t1_roty": zero})
    prep = sc.prepare(_scenario(tmp_path, duration="50 ms"))
    traj, _ = sc.simulate(prep, progress=False)
    assert _head_acceleration_g(prep.sim, traj).max() < 0.01


# ---------------------------------------------------------------------------------------------
# Bad input: refused naming the file, the column and what is allowed; nothing written

def _good(tmp_path, n=400):
    t = np.arange(n) * 0.5
    zero = np.zeros(n)
    return t, {"t1_ax_g": zero, "t1_az_g": zero.copy(), "t1_roty": zero.copy()}


@pytest.mark.parametrize("case, pattern", [
    ("missing column", r"m\.csv: no column 't1_az_g'.*header has: t_ms, t1_ax_g, t1_roty"),
    ("bad unit", r"columns\.ax\.unit = 'furlong'.*m/s\*\*2"),
    ("angle unit", r"columns\.pitch\.unit = 'mm'.*angle \(rad, deg\)"),
    ("non-monotonic", r"m\.csv: column 't_ms': times must be strictly increasing; row 12"),
    ("duplicate", r"m\.csv: column 't_ms': times must be strictly increasing; row 12"),
    ("nan", r"m\.csv: row 7, column 't1_ax_g' = 'nan': a finite number"),
    ("short", r"m\.csv: column 't_ms' covers run time .* the run needs 0 \.\. 0\.0601 s"),
    ("offset", r"covers run time 0\.02 .*allowed time_offset is 0 \.\. 0\.1394"),
    ("axes", r"axes = 'nasa': unknown axis convention; allowed: bowman, sae-j211, nbdl-lab"),
    ("both", r"x and ax both given"),
    ("no file", r"file = 'nope\.csv': no such file .*built-in data: nbdl-12g-frontal-mean"),
])
def test_bad_measured_input_is_refused(tmp_path, case, pattern):
    t, cols = _good(tmp_path)
    kwargs, columns = {}, dict(COLUMNS)
    if case == "missing column":
        del cols["t1_az_g"]
    elif case == "bad unit":
        columns["ax"] = {"column": "t1_ax_g", "unit": "furlong"}
    elif case == "angle unit":
        columns["pitch"] = {"column": "t1_roty", "unit": "mm"}
    elif case == "non-monotonic":
        t[10] = t[9] - 0.1
    elif case == "duplicate":
        t[10] = t[9]
    elif case == "nan":
        cols["t1_ax_g"][5] = math.nan
    elif case == "short":
        t, cols = t[:100], {k: v[:100] for k, v in cols.items()}
    elif case == "offset":
        kwargs["time_offset"] = "-20 ms"
    elif case == "axes":
        kwargs["axes"] = "nasa"
    elif case == "both":
        columns["x"] = {"column": "t1_ax_g", "unit": "mm"}
    elif case == "no file":
        kwargs["file"] = "nope.csv"
    _write(tmp_path / "m.csv", t, cols)
    scn = _scenario(tmp_path, columns=columns, **kwargs)
    out = tmp_path / "out"
    with pytest.raises(sc.ScenarioError, match=pattern):
        sc.run(scn, out, video=False, progress=False)
    assert not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.csv"]
