"""The restrained torso against the NBDL volunteers (issue 12, item 7): the measured sled pulse
recovered from the T1 channels, the sled scenarios, the T1 channels' frames, the comparison on
cases with known answers, the fitted vehicle file and `vom validate nbdl-sled`."""

from __future__ import annotations

import tomllib
from pathlib import Path
from types import SimpleNamespace

import mujoco
import numpy as np
import pytest
from scipy.integrate import cumulative_trapezoid

from vom_mj.crash import scenario as S
from vom_mj.crash.scenario.vehicle import measured_pulse, sled_acceleration
from vom_mj.occupant.vehicle import load_vehicle, vehicle_from_dict
from vom_mj.validate import nbdl, nbdl_sled, sled_command, sled_fit

G = 9.80665
IN = 0.0254


def _pulse(case: str, duration: float = 0.29, **keys):
    table = {"shape": "measured", "file": f"nbdl-{case}-frontal-mean", **keys}
    return measured_pulse(table, "test.pulse", duration, 1e-4)


# -- the measured sled pulse ----------------------------------------------------------------------

@pytest.mark.parametrize("case", ["8g", "12g"])
def test_sled_pulse_integrated_twice_plus_t1_x_is_the_double_integral_of_t1_ax(case):
    """x_T1,inertial = x_sled + x_T1,relative: the vehicle's prescribed x (the recovered pulse
    integrated twice from rest) plus t1_x reproduces the double integral of t1_ax (trapezoids
    of the raw samples, an independent integration) over the whole 0-290 ms."""
    data = nbdl.load(case)
    t = data["t_ms"] * 1e-3
    pulse = _pulse(case)
    inertial = cumulative_trapezoid(cumulative_trapezoid(data["t1_ax_g"] * G, t, initial=0.0),
                                    t, initial=0.0)
    m = t <= 0.29
    err = pulse.q(t[m]) + data["t1_x_mm"][m] * 1e-3 - inertial[m]
    print(f"{case}: largest |x_sled + t1_x - double integral of t1_ax| "
          f"{np.max(np.abs(err)) * 1e3:.3f} mm; sled travel at 150 ms {pulse.q(0.15):.4f} m")
    # Leaving out t1_x'' would be 76-88 mm off, adding it instead of subtracting 150-180 mm.
    assert np.max(np.abs(err)) <= 0.5e-3
    # q, qdot, qacc are one function: the velocity is the integral of the acceleration.
    tt = np.linspace(0.0, 0.29, 2901)
    v = cumulative_trapezoid(pulse.qacc(tt), tt, initial=0.0)
    assert np.max(np.abs(v - pulse.qdot(tt))) <= 1e-6 * np.max(np.abs(v))


def test_sled_travel_at_150_ms_is_the_readme_s():
    """The data README: the sled's own travel is about 0.33 m at 150 ms and 1.8 m at 290 ms in
    the 8 g run (toward -x: the sled decelerates)."""
    pulse = _pulse("8g")
    assert pulse.q(0.150) == pytest.approx(-0.33, abs=0.005)
    assert pulse.q(0.290) == pytest.approx(-1.8, abs=0.02)


@pytest.mark.parametrize("case, low, high", [("8g", 7.5, 9.0), ("12g", 11.5, 13.5)])
def test_recovered_pulses_are_the_8_and_12_g_sled_pulses(case, low, high):
    """The smoothed second derivative leaves a sled pulse of its series' level (the unsmoothed
    quintic spline gives +-20 g spikes: checked as the contrast)."""
    data = nbdl.load(case)
    t = data["t_ms"] * 1e-3
    a = sled_acceleration(t, data["t1_ax_g"] * G, data["t1_x_mm"] * 1e-3) / G
    raw = sled_acceleration(t, data["t1_ax_g"] * G, data["t1_x_mm"] * 1e-3, None) / G
    assert low <= -a.min() <= high
    assert -raw.min() > high + 5
    # the sled is at rest before its pulse (data time < 30 ms; the T1 pulse starts near 51 ms,
    # the sled's ramps in from ~35 ms): within 4 % of an 8 g peak
    assert np.max(np.abs(a[t < 0.030])) <= 0.3


def test_sled_acceleration_recovers_a_known_sled():
    """A synthetic run: sled a_s(t) = -8 g sin^2, the point moving relative to it by
    x = 0.06 (1 - cos(w t)); ax = a_s + x''. The recovered sled acceleration is a_s."""
    t = np.arange(0.0, 0.3, 5e-4)
    a_s = -8 * G * np.sin(np.pi * t / 0.3) ** 2
    w = 2 * np.pi / 0.2
    x = 0.06 * (1 - np.cos(w * t))
    ax = a_s + 0.06 * w**2 * np.cos(w * t)
    got = sled_acceleration(t, ax, x)
    inner = (t > 0.02) & (t < 0.28)    # the natural spline's end conditions aside
    assert np.max(np.abs(got[inner] - a_s[inner])) <= 0.02 * 8 * G


def test_measured_pulse_refuses_bad_input():
    with pytest.raises(S.ScenarioError, match=r"time_offset.*allowed time_offset is 0 \.\. "):
        _pulse("8g", duration=0.25, time_offset="100 ms")
    with pytest.raises(S.ScenarioError, match="smoothing"):
        _pulse("8g", smoothing="gcv")
    with pytest.raises(S.ScenarioError, match="unknown key"):
        _pulse("8g", delta_v="1 m/s")
    with pytest.raises(S.ScenarioError, match="no such file.*built-in data"):
        measured_pulse({"shape": "measured", "file": "no-such-data"}, "w", 0.1)
    with pytest.raises(S.ScenarioError, match="no column 'x_mm'"):
        _pulse("8g", columns={"t": {"column": "t_ms", "unit": "ms"},
                              "ax": {"column": "t1_ax_g", "unit": "g"},
                              "x": {"column": "x_mm", "unit": "mm"}})


# -- the scenarios ---------------------------------------------------------------------------------

@pytest.mark.parametrize("case", ["8g", "12g"])
def test_sled_scenarios_load_and_run_a_short_span(case):
    scn = S.load(nbdl_sled.CASES[case], ["duration=0.02"])
    assert scn.occupant.n == 3
    assert "fitted on the 8 g case only" in scn.source
    assert nbdl_sled.time_offset(scn) == pytest.approx(0.045)
    prep = S.prepare(scn)
    traj, _ = S.simulate(prep, progress=False)
    m = prep.sim.m
    j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "vehicle_x")
    pulse = _pulse(case, duration=0.02, time_offset="45 ms")
    # the vehicle follows the measured pulse exactly; the occupant is free (only the vehicle
    # is forced)
    assert np.max(np.abs(traj.qpos[:, m.jnt_qposadr[j]] - pulse.q(traj.time))) <= 1e-9
    assert set(prep.drive.vom) == {f"vehicle_{k}" for k in ("x", "y", "z", "yaw", "pitch",
                                                            "roll")}


def test_t1_channels_are_in_the_vehicle_frame():
    """The N-T point relative to the vehicle: at the seated start it is the geometry's
    (4.6 in behind and 19.75 in above the pelvis mass centre); moving the occupant and the
    vehicle together changes nothing, moving the vehicle alone by 0.3 m moves it by -0.3 m."""
    from vom_mj.sim import vehicle as vs

    scn = S.load("nbdl-8g-sled", ["duration=0.02"])
    sim = vs.VehicleSimulation(scn.occupant, load_vehicle("nbdl-sled"))
    m, d = sim.m, sim.d
    vx = m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "vehicle_x")]
    root = m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "root")]
    rows = np.tile(d.qpos, (3, 1))
    rows[1, vx] += 0.3
    rows[1, root] += 0.3
    rows[2, vx] += 0.3
    rel = nbdl_sled.t1_relative(sim, SimpleNamespace(time=np.zeros(3), qpos=rows))
    assert rel[0] == pytest.approx([-4.6 * IN, 0.0, -19.75 * IN], abs=2e-3)
    assert np.max(np.abs(rel[1] - rel[0])) <= 1e-12
    assert rel[2] - rel[0] == pytest.approx([-0.3, 0.0, 0.0], abs=1e-12)


# -- the comparison ---------------------------------------------------------------------------------

def _model_from_data(data: dict, scale: float = 1.0, shift: float = 0.0) -> dict:
    """Model channels (Bowman, SI) that are the volunteers' means (times scale, delayed)."""
    t = data["t_ms"] * 1e-3
    out = {"time": t}
    for ch in nbdl_sled.CHANNELS:
        y = np.interp(t - shift, t, data[ch.data])
        out[ch.model] = scale * y / (ch.sign * ch.scale)
    return out


@pytest.mark.parametrize("case", ["8g", "12g"])
def test_the_data_compared_with_itself_rates_one(case):
    data = nbdl_sled.load(case)
    t = data["t_ms"] * 1e-3
    res = nbdl_sled.compare(case, data, t, _model_from_data(data))
    assert [r.channel.name for r in res] == [c.name for c in nbdl_sled.CHANNELS]
    for r in res:
        assert r.rating.overall == pytest.approx(1.0, abs=1e-9), r.channel.name
        assert r.peak_error == pytest.approx(0.0, abs=1e-12)
    checks = nbdl_sled.check_targets(res)
    assert all(c["met"] for c in checks)


def test_a_wrong_model_rates_below_one_and_misses_the_goal():
    """The T1 rotation in degrees where the data are radians would rate ~0; half the motion
    and 20 ms late rate well below 0.7."""
    data = nbdl_sled.load("8g")
    t = data["t_ms"] * 1e-3
    res = {r.channel.name: r for r in nbdl_sled.compare(
        "8g", data, t, _model_from_data(data, scale=0.5, shift=0.02))}
    for name in nbdl_sled.T1_NAMES:
        assert res[name].rating.overall < 0.7
        assert res[name].peak_error == pytest.approx(-0.5, abs=0.05)
    checks = nbdl_sled.check_targets(list(res.values()))
    assert not checks[0]["met"]
    # the channels are converted once: T1 rotation lab = -(Bowman pitch) in deg
    ch = next(c for c in nbdl_sled.CHANNELS if c.name == "t1_rotation")
    assert nbdl.in_data_axes({"t1_pitch_rad": np.array([-0.1])}, ch)[0] == pytest.approx(
        0.1 * 180 / np.pi)


# -- the fitted vehicle file and the command --------------------------------------------------------

def test_vehicle_text_round_trips_and_the_fitted_file_says_how_it_was_fitted():
    base = tomllib.loads(sled_fit.BASE.read_text(encoding="utf-8"))
    start = sled_fit.start_values(base)
    values = [1000.0, 1.5, -18.0, 30000.0, 0.5, 200.0, 0.4]
    doc = tomllib.loads(sled_fit.toml_text(sled_fit.vehicle_doc(base, values), "a header"))
    v = vehicle_from_dict(doc)
    assert sled_fit.start_values(doc) == pytest.approx(values)
    shoulder = v.belts[0]
    assert shoulder.ea == pytest.approx(1000.0 * 4.4482216152605)
    assert shoulder.slack == pytest.approx(1.5 * IN)
    assert shoulder.path[0].position[2] == pytest.approx(-18.0 * IN)
    assert v.surfaces[0].friction == pytest.approx(0.4)
    assert v.surfaces[1].k[0] == pytest.approx(200.0 * 4.4482216152605 / IN)
    assert sled_fit.start_values(base) == start     # the base is not changed
    text = sled_fit.FITTED.read_text(encoding="utf-8")
    assert text.startswith("# vom-mj: the NBDL sled's restraint fitted to the 8 g volunteers")
    assert "12 g case was never used in the fit" in text
    fitted = load_vehicle("nbdl-sled-fitted")
    assert [b.name for b in fitted.belts] == [b.name for b in load_vehicle("nbdl-sled").belts]


def test_validate_nbdl_sled_writes_its_outputs(tmp_path):
    out = tmp_path / "out"
    summary = sled_command.validate_sled(out, ("8g",), ["duration=0.04"], plots=False)
    case = summary["cases"]["8g"]
    assert set(case["channels"]) == {c.name for c in nbdl_sled.CHANNELS}
    assert case["time_offset_ms"] == pytest.approx(45.0)
    assert all(0.0 <= row["overall"] <= 1.0 for row in case["channels"].values())
    assert set(case["belt_peak_tension_N"]) == {"left shoulder strap", "right shoulder strap",
                                                "lap", "pelvic strap"}
    for name in ("ratings.csv", "ratings.md", "summary.json", "8g-channels.csv"):
        assert (out / name).is_file()


# -- the braced torso ------------------------------------------------------------------------------

def test_the_scenarios_occupant_is_the_braced_nbdl_occupant_and_nothing_else_differs():
    """The braced occupant file is the nbdl occupant merged into one file with elastic bending
    laws added at both torso joints (sled_brace: a derived file cannot change its base's
    joints); every other value is the nbdl occupant's, and the scenarios name it."""
    import dataclasses

    from vom_mj.occupant.parameters import load_occupant
    from vom_mj.validate import sled_brace

    braced, nbdl_occ = load_occupant(sled_brace.OCCUPANT), load_occupant(sled_brace.NBDL)
    a, b = dataclasses.asdict(braced), dataclasses.asdict(nbdl_occ)
    joints_a, joints_b = a.pop("joints"), b.pop("joints")
    a.pop("source", None), b.pop("source", None)
    assert a == b
    assert len(joints_a) == len(joints_b) == 2
    for ja, jb in zip(joints_a, joints_b):
        assert ja["elastic_bending_k"][0] > 0.0 and ja["elastic_bending_c"][0] > 0.0
        assert jb["elastic_bending_k"] == [0.0] * 3 and jb["elastic_bending_c"] == [0.0] * 3
        assert ja["elastic_bending_k"][1:] == [0.0, 0.0]
        for key in ("elastic_bending_k", "elastic_bending_c"):
            ja.pop(key), jb.pop(key)
        assert ja == jb
    text = sled_brace.OCCUPANT.read_text(encoding="utf-8")
    assert "12 g case was never used in the fit" in text
    for case in nbdl_sled.CASES:
        scn = S.load(nbdl_sled.CASES[case], ["duration=0.02"])
        assert scn.occupant.joints[0].elastic_bending_k == braced.joints[0].elastic_bending_k
        assert Path(S.load(nbdl_sled.CASES[case], ["duration=0.02"]).doc["excitation"][
            "vehicle"]).name == "nbdl-sled-braced"
    # the unbraced variant stays available
    old = S.load("nbdl-8g-sled", ['occupant="nbdl"', 'excitation.vehicle="nbdl-sled-fitted"'])
    assert old.occupant.joints[0].elastic_bending_k == [0.0] * 3


def test_occupant_parameters_go_to_the_scenario_and_vehicle_values_to_the_file():
    """sled_fit with occupant parameters: an occupant Parameter (key) becomes a --set item with
    its unit, a vehicle one replaces its entry of the full vector by name."""
    from vom_mj.validate import sled_brace

    base = tomllib.loads(sled_fit.BASE.read_text(encoding="utf-8"))
    own = sled_fit.start_values(base)
    values = [2.0, 3.0, 0.01, 0.02, 5000.0, 0.5, -16.0, 0.3]
    sets = sled_fit.occupant_sets(sled_brace.PARAMETERS, values)
    assert sets == ['joint[1].elastic_bending_k=["2 ft*lbf/deg"]',
                    'joint[2].elastic_bending_k=["3 ft*lbf/deg"]',
                    'joint[1].elastic_bending_c=["0.01 ft*lbf*s/deg"]',
                    'joint[2].elastic_bending_c=["0.02 ft*lbf*s/deg"]']
    full = sled_fit.vehicle_values(sled_brace.PARAMETERS, values, own)
    assert full == [5000.0, 0.5, -16.0, own[3], 0.3, own[5], own[6]]
    scn = S.load("nbdl-8g-sled", [*sled_fit.UNBRACED, *sets])
    assert scn.occupant.joints[1].elastic_bending_k[0] == pytest.approx(3.0 * 1.3558179 *
                                                                        180 / np.pi, rel=1e-6)
    for p in sled_brace.PARAMETERS:
        if p.name.endswith("slack"):
            assert (p.low, p.high) == (0.0, 1.0)     # a tight harness
