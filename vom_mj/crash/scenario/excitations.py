"""The excitation kinds: what drives the occupant in a scenario's [excitation] table.

EXCITATIONS maps each `kind` to its function (scenario, table, initial posture) -> Drive: the
forced coordinates of VOM's element and of the comparison torso, both initial postures and a
description. pitch_rebound (§10.1 frontal; the comparison model's hip-stop impact,
`comparison_hip_impact`), lateral_pulse (§10.2-4 side), car_yaw (§10.5-6 oblique), table
(tabulated coordinates, vom_mj.sim.prescription), measured (recorded channels of a CSV file,
vom_mj.sim.measured). The time histories they are made of: vom_mj.crash.scenario.responses.
Every kind may start at rest under gravity (`[initial] rest = true`, `_at_rest`: the posture
held by a solved neck compression and elastic references, vom_mj.sim.equilibrium; the Drive
carries the reference posture in `references`).
"""

from __future__ import annotations

import copy
import math
from pathlib import Path

import numpy as np

from ...laws import kinematics as kin
from ...model import mjcf as model_stage
from ...occupant.geometry import structure
from ...occupant.kept import Kept, inputs_key
from ...sim import comparison as cmp
from ...sim import equilibrium as equilibrium_stage
from ...sim import initial as initial_stage
from ...sim import measured as measured_stage
from ...sim import prescription
from ...sim import state as state_stage
from ...sim.prescription import Function
from .drive import Drive
from .responses import _haversine, _pulse_response, _remember_last, belt_lag, grid_extreme
from .values import (
    MIN_FEATURE_STEPS,
    ScenarioError,
    _check_frequency,
    _fraction,
    _number,
    _positive,
    _reject_unknown,
    _show_s,
    check_resolvable,
)
from .vehicle import excite_vehicle


def _comparison_posture(coords: dict, neck=None, neck_rates=None):
    """Comparison torso on its forcing at t = 0; head relative angles given."""
    torso = np.zeros(6)
    rates = np.zeros(6)
    for k, name in enumerate(cmp.ROOT_COORDS):
        if name in coords:
            q, qd, _ = prescription.as_prescription(coords[name], name, "comparison")(0.0)
            torso[k], rates[k] = q, qd
    neck = np.zeros(3) if neck is None else np.asarray(neck, float)
    neck_rates = np.zeros(3) if neck_rates is None else np.asarray(neck_rates, float)
    return cmp.ComparisonPosture(torso, rates, neck, neck_rates)


CENTRES = Kept(64, copy=np.copy)          # _centre's positions by structure and posture
HIP_IMPACTS = Kept(16, copy=copy.deepcopy)  # comparison_hip_impact's results by their inputs
FRONTAL_POSTURES = Kept(16, copy=copy.deepcopy)  # pitch_rebound's frontal_rates postures


def _centre(occ, posture, element: int) -> np.ndarray:
    """Bowman inertial position (m) of an element's mass centre in a posture (kept by the
    occupant's structure and the posture: kinematics alone)."""
    import mujoco

    def place() -> np.ndarray:
        m = model_stage.kinematic_model(occ)
        d = mujoco.MjData(m)
        state_stage.apply(m, d, occ, posture)
        body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"element{element}")
        return kin.C @ d.xpos[body]

    return CENTRES.get(inputs_key(structure(occ, actuators=False), posture, int(element)),
                       place)


def _relative_head(posture) -> np.ndarray:
    """Head yaw, pitch, roll relative to element 1 of a VOM posture (rad)."""
    ends = np.array([posture.euler[0], posture.euler[-1]], dtype=float)
    key = ends.tobytes()
    hit = _RELATIVE_HEAD.get(key)
    if hit is None:
        hit = kin.relative_euler(kin.matrix_from_euler(*ends[0]), kin.matrix_from_euler(*ends[1]))
        if len(_RELATIVE_HEAD) > 256:
            _RELATIVE_HEAD.clear()
        _RELATIVE_HEAD[key] = hit
    return np.array(hit)


_RELATIVE_HEAD: dict[bytes, np.ndarray] = {}


def excite_pitch_rebound(scn, table: dict, posture) -> Drive:
    """§10.1 frontal: hip stopped at once, torso pitch forced with a rebound history.

    Keys: element (2: the thesis forces theta_2), v0 (forward speed before the impact),
    peak_time (time of the largest forward pitch) or peak_pitch (its value, negative),
    damping (zeta, 0 < zeta < 1), rate0
    ("comparison": the torso pitch rate just after the comparison model's own hip-stop impact,
    as the thesis took HSRI 3-D's; or a value in rad/s or deg/s).

    theta(t) = (rate0 / wd) exp(-zeta w t) sin(wd t): the free response of a torsional
    spring-damper at the hip (the restraint that makes HSRI 3-D's torso rebound), w and wd set
    by zeta and peak_time or peak_pitch. The comparison torso pitches with the same theta(t) about the same
    hip point (its mass centre on VOM's chest mass centre)."""
    where = f"{scn.where}: excitation"
    _reject_unknown(where, table, {"kind", "element", "v0", "peak_time", "peak_pitch",
                                   "damping", "rate0", "hip"})
    element = int(table.get("element", 2))
    v0 = _positive(f"{where}.v0", table.get("v0", "15 mph"), "m/s")
    if ("peak_time" in table) == ("peak_pitch" in table):
        raise ScenarioError(f"{where}: give exactly one of peak_time (when the largest forward "
                            "pitch is reached) and peak_pitch (its value)")
    zeta = _fraction(f"{where}.damping", table.get("damping", 0.2), 0.0, 1.0)
    hip = table.get("hip", "element3")
    occ = scn.occupant
    names = [f"element{i}" for i in range(1, occ.n + 1)]
    if hip not in names:
        raise ScenarioError(f"{where}.hip = {hip!r}: allowed: {', '.join(names)}")
    hip_index = names.index(hip) + 1
    offset = _centre(occ, posture, hip_index) - _centre(occ, posture, 1)
    if abs(offset[0]) > 1e-9 * np.linalg.norm(offset) or abs(offset[1]) > 1e-9 * np.linalg.norm(offset):
        raise ScenarioError(f"{where}: pitch_rebound needs the chest mass centre straight above "
                            f"the hip ({hip}) at t = 0 (an upright torso); the initial posture "
                            "puts it elsewhere")
    arm = float(np.linalg.norm(offset))  # chest mass centre to the hip point
    p = cmp.from_occupant(occ)
    rate_spec = table.get("rate0", "comparison")
    notes = {"v0_m_s": v0, "hip_arm_m": arm}
    neck_rates = np.zeros(3)
    if rate_spec == "comparison":
        rate0, neck_rates, info = comparison_hip_impact(p, v0, arm)
        notes.update(info)
    else:
        rate0 = _number(f"{where}.rate0", rate_spec, "rad/s")
    if not rate0 < 0:
        raise ScenarioError(f"{where}.rate0 = {rate0:.6g} rad/s: a forward (negative) pitch rate "
                            "is required")
    # Largest |theta| at wd t = acos(zeta); its value is |rate0|/w exp(-zeta acos(zeta)/sqrt(1-z^2)).
    decay = math.exp(-zeta * math.acos(zeta) / math.sqrt(1.0 - zeta * zeta))
    if "peak_time" in table:
        t_peak = _positive(f"{where}.peak_time", table["peak_time"], "s")
        check_resolvable(where, "peak_time", table["peak_time"], t_peak, scn.timestep,
                         "the rise to the largest pitch")
        wd = math.acos(zeta) / t_peak
        w = wd / math.sqrt(1.0 - zeta * zeta)
    else:
        a_peak = _number(f"{where}.peak_pitch", table["peak_pitch"], "rad")
        if not -math.pi / 2 < a_peak < 0:
            raise ScenarioError(f"{where}.peak_pitch = {table['peak_pitch']!r}: allowed range is "
                                "-90 < peak_pitch < 0 deg (forward pitch is negative)")
        w = abs(rate0) / abs(a_peak) * decay
        wd = w * math.sqrt(1.0 - zeta * zeta)
        t_peak = math.acos(zeta) / wd
        if t_peak < MIN_FEATURE_STEPS * scn.timestep:
            raise ScenarioError(f"{where}.peak_pitch = {table['peak_pitch']!r}: the pitch would "
                                f"peak at {_show_s(t_peak)}, too soon for the timestep "
                                f"({_show_s(scn.timestep)}); the rise must span >= "
                                f"{MIN_FEATURE_STEPS} timesteps: a larger peak_pitch or a "
                                "smaller timestep")
    sig = zeta * w

    def q(t):
        return rate0 / wd * np.exp(-sig * t) * np.sin(wd * t)

    def qd(t):
        return rate0 * np.exp(-sig * t) * (np.cos(wd * t) - sig / wd * np.sin(wd * t))

    def qa(t):
        return rate0 / wd * np.exp(-sig * t) * (-2 * sig * wd * np.cos(wd * t)
                                                + (sig * sig - wd * wd) * np.sin(wd * t))

    pitch = Function(q, qd, qa, f"torso pitch rebound: {math.degrees(rate0):.4g} deg/s at t = 0, "
                     f"peak at {t_peak * 1e3:.4g} ms, zeta = {zeta:.3g}", smooth=True)
    # Comparison torso: mass centre `arm` above the fixed hip, pitching with theta(t).
    chest = np.asarray(posture.position, dtype=float)
    x0, z0 = chest[0], chest[2]
    cx = Function(lambda t: x0 - arm * np.sin(q(t)),
                  lambda t: -arm * np.cos(q(t)) * qd(t),
                  lambda t: arm * np.sin(q(t)) * qd(t) ** 2 - arm * np.cos(q(t)) * qa(t))
    cz = Function(lambda t: z0 + arm * (1.0 - np.cos(q(t))),
                  lambda t: arm * np.sin(q(t)) * qd(t),
                  lambda t: arm * np.cos(q(t)) * qd(t) ** 2 + arm * np.sin(q(t)) * qa(t))
    comp = {"x": cx, "y": float(chest[1]), "z": cz, "yaw": 0.0, "pitch": pitch, "roll": 0.0}
    vom_posture = FRONTAL_POSTURES.get(   # kinematics alone: kept by structure and posture
        inputs_key(structure(occ, actuators=False), posture, v0, rate0, hip_index),
        lambda: initial_stage.frontal_rates(occ, posture, v0, rate0,
                                            stopped=f"element{hip_index}"))
    notes.update(rate0_rad_s=rate0, omega_rad_s=w, zeta=zeta, peak_time_s=t_peak,
                 peak_pitch_rad=float(q(t_peak)))
    return Drive(element, {"pitch": pitch}, comp, vom_posture,
                 _comparison_posture(comp, _relative_head(vom_posture), neck_rates),
                 pitch.describe(), notes)


def comparison_hip_impact(p: cmp.ComparisonParams, v0: float, arm: float):
    """The comparison model moving forward at v0, its hip (a point `arm` below the torso mass
    centre) stopped at once (vom_mj.sim.impact): torso pitch rate and head relative rates after
    (kept by the comparison parameters, v0 and arm: a sweep over VOM's muscles repeats it)."""
    from ...sim import impact

    def stop():
        sim = cmp.ComparisonSimulation(p)
        lay = sim.laws.layout
        sim.d.qvel[lay.root_dof["x"]] = v0
        hit = impact.stop_point(sim.m, sim.d, ("element1", (0.0, 0.0, arm)), "xyz")
        rate = float(sim.d.qvel[lay.root_dof["pitch"]])
        neck = np.array([sim.d.qvel[k] for k in lay.neck_dof])
        return rate, neck, {"impact_energy_lost_J": hit.energy_lost,
                            "impulse_N_s": hit.impulse.tolist()}

    return HIP_IMPACTS.get(inputs_key(p, float(v0), float(arm)), stop)


def excite_lateral_pulse(scn, table: dict, posture) -> Drive:
    """§10.2-10.4 side: the vehicle, sliding left, stops against an object; the chest is
    forced (x, y, z, yaw, pitch, roll) as a belted torso rolling about the lap belt.

    Keys: element (1), delta_v (the vehicle's speed change; it starts at y-speed -delta_v),
    pulse (duration T of the haversine acceleration (delta_v/T)(1 - cos 2 pi t/T)), pivot (the
    roll centre's distance below the chest mass centre), roll_peak (the torso roll extreme,
    negative = toward the left), roll_frequency (w), roll_damping (zeta).

    Chest: x = x0, y = y0 + y_vehicle(t) + pivot sin(phi), z = z0 + pivot (1 - cos(phi)),
    yaw = pitch = 0, roll = phi, with phi'' + 2 zeta w phi' + w^2 phi = -G a(t) from rest and
    G set so the extreme of phi is roll_peak. The comparison torso gets the same six."""
    where = f"{scn.where}: excitation"
    _reject_unknown(where, table, {"kind", "element", "delta_v", "pulse", "pivot", "roll_peak",
                                   "roll_frequency", "roll_damping"})
    element = int(table.get("element", 1))
    dv = _positive(f"{where}.delta_v", table.get("delta_v", "19 mph"), "m/s")
    T = _positive(f"{where}.pulse", table.get("pulse", "80 ms"), "s")
    check_resolvable(where, "pulse", table.get("pulse", "80 ms"), T, scn.timestep,
                     "the haversine pulse")
    rho = _number(f"{where}.pivot", table.get("pivot", "11.5 in"), "m")
    if rho < 0:
        raise ScenarioError(f"{where}.pivot = {rho!r}: allowed range is >= 0 m")
    peak = _number(f"{where}.roll_peak", table.get("roll_peak", "-35 deg"), "rad")
    if not abs(peak) < math.pi / 2:
        raise ScenarioError(f"{where}.roll_peak: allowed range is -90 < roll_peak < 90 deg")
    w = _positive(f"{where}.roll_frequency", table.get("roll_frequency", "14 rad/s"), "rad/s")
    _check_frequency(where, "roll_frequency", table.get("roll_frequency", "14 rad/s"), w,
                     scn.timestep)
    zeta = _fraction(f"{where}.roll_damping", table.get("roll_damping", 0.5), 0.0, 10.0)
    acc, vel, pos = _haversine(dv, T)
    horizon = max(scn.duration, T + 12.0 / (zeta * w)) + 0.05
    uq, uqd, uqa, u_grid = _pulse_response(w, zeta, dv, T)
    t_peak, unit_peak = grid_extreme(u_grid, horizon)   # the roll extreme of the unit pulse
    gain = peak / unit_peak if unit_peak != 0 else 0.0

    x0, y0, z0 = (float(v) for v in posture.position)

    @_remember_last
    def chest(t):
        """y, y', y'', z, z', z'', phi, phi', phi'' at t (the three forced coordinates share
        one evaluation of phi and its sine and cosine)."""
        t = np.asarray(t, dtype=float)
        p, pd, pa = gain * uq(t), gain * uqd(t), gain * uqa(t)
        s, c = np.sin(p), np.cos(p)
        return (y0 - dv * t + pos(t) + rho * s, -dv + vel(t) + rho * c * pd,
                acc(t) - rho * s * pd ** 2 + rho * c * pa,
                z0 + rho * (1 - c), rho * s * pd, rho * c * pd ** 2 + rho * s * pa,
                p, pd, pa)

    def part(k):
        return lambda t: chest(t)[k]

    coords = {
        "x": x0,
        "y": Function(part(0), part(1), part(2), smooth=True),
        "z": Function(part(3), part(4), part(5), smooth=True),
        "yaw": 0.0,
        "pitch": 0.0,
        "roll": Function(part(6), part(7), part(8), "torso roll", smooth=True),
    }
    text = (f"lateral haversine pulse, delta-v {dv:.4g} m/s over {T * 1e3:.4g} ms (peak "
            f"{2 * dv / T / 9.80665:.3g} g); torso roll to {math.degrees(peak):.4g} deg at "
            f"{t_peak * 1e3:.4g} ms about a point {rho:.4g} m below the chest mass centre")
    notes = {"delta_v_m_s": dv, "pulse_s": T, "peak_acceleration_m_s2": 2 * dv / T,
             "roll_peak_rad": peak, "roll_peak_time_s": t_peak, "roll_gain_per_m": gain}
    return Drive(element, coords, dict(coords), posture,
                 _comparison_posture(coords, _relative_head(posture)), text, notes)


def excite_car_yaw(scn, table: dict, posture) -> Drive:
    """§10.5-10.6 oblique: the car yaws about its centre (fully specified in the thesis); the
    forced element (3: pelvis, §10.5; 1: chest, §10.6) follows the occupant torso yaw, which
    lags the car through the belts.

    Keys: element, yaw_acceleration (0 < t < impact_time), impact_time, spin_down (the
    negative tyre-friction yaw acceleration after it), belt_frequency (w), belt_damping (zeta).
    Torso yaw psi_t'' = w^2 (psi_car - psi_t) + 2 zeta w (psi_car' - psi_t'), from rest; the
    element's x, y, z (its mass centre), pitch and roll are held at their initial values.
    The comparison torso gets the same yaw (HSRI 3-D's torso yawed purely)."""
    where = f"{scn.where}: excitation"
    _reject_unknown(where, table, {"kind", "element", "yaw_acceleration", "impact_time",
                                   "spin_down", "belt_frequency", "belt_damping"})
    element = int(table.get("element", 3))
    acc1 = _number(f"{where}.yaw_acceleration", table.get("yaw_acceleration", "120 rad/s**2"),
                   "rad/s**2")
    t_r = _positive(f"{where}.impact_time", table.get("impact_time", "60 ms"), "s")
    check_resolvable(where, "impact_time", table.get("impact_time", "60 ms"), t_r,
                     scn.timestep, "the car's yaw acceleration phase")
    acc2 = _number(f"{where}.spin_down", table.get("spin_down", "-4.24 rad/s**2"), "rad/s**2")
    if not acc2 * acc1 < 0:
        raise ScenarioError(f"{where}.spin_down = {acc2:.6g} rad/s^2: it must oppose "
                            "yaw_acceleration (opposite sign)")
    w = _positive(f"{where}.belt_frequency", table.get("belt_frequency", "12 rad/s"), "rad/s")
    _check_frequency(where, "belt_frequency", table.get("belt_frequency", "12 rad/s"), w,
                     scn.timestep)
    zeta = _fraction(f"{where}.belt_damping", table.get("belt_damping", 1.0), 0.0, 10.0)
    (yq, yqd, yqa), (psi_c, _, _, t_max) = belt_lag(acc1, t_r, acc2, w, zeta,
                                                     scn.duration + 0.05)
    yaw = Function(yq, yqd, yqa, "torso yaw (car yaw through a belt lag)", smooth=True)
    if not 1 <= element <= scn.occupant.n:
        raise ScenarioError(f"{where}.element = {element}: allowed range is 1..{scn.occupant.n}")
    centre = _centre(scn.occupant, posture, element)  # held where the posture puts it
    coords = {"x": float(centre[0]), "y": float(centre[1]), "z": float(centre[2]), "yaw": yaw,
              "pitch": float(posture.euler[element - 1][1]),
              "roll": float(posture.euler[element - 1][2])}
    comp = {"x": 0.0, "y": 0.0, "z": 0.0, "yaw": yaw, "pitch": 0.0, "roll": 0.0}
    grid = np.linspace(0.0, scn.duration, 2001)
    lag = np.degrees(yq(grid) - psi_c(grid))
    k = int(np.argmin(lag))
    text = (f"car yaw {acc1:.4g} rad/s^2 for {t_r * 1e3:.4g} ms then {acc2:.4g} rad/s^2 "
            f"(rate peak {acc1 * t_r:.4g} rad/s, stops at {t_max:.4g} s); torso yaw through a "
            f"belt lag (w = {w:.4g} rad/s, zeta = {zeta:.3g}): lag extreme {lag[k]:.3g} deg at "
            f"{grid[k] * 1e3:.4g} ms")
    notes = {"car_rate_peak_rad_s": acc1 * t_r, "car_stop_s": t_max,
             "lag_extreme_deg": float(lag[k]), "lag_extreme_time_s": float(grid[k])}
    return Drive(element, coords, comp, posture,
                 _comparison_posture(comp, _relative_head(posture)), text, notes)


def excite_table(scn, table: dict, posture) -> Drive:
    """Tabulated forcing: `coordinates` maps coordinate names (x, y, z, yaw, pitch, roll,
    neck_x..) to a number or a table {t, q, qdot, qacc | t, q[, lam], unit, time_unit} as
    vom_mj.sim.forcing reads them. The comparison torso gets the same root coordinates."""
    where = f"{scn.where}: excitation"
    _reject_unknown(where, table, {"kind", "element", "coordinates"})
    element = int(table.get("element", 1))
    coords = table.get("coordinates")
    if not isinstance(coords, dict) or not coords:
        raise ScenarioError(f"{where}.coordinates: a table of forced coordinates is required; "
                            f"allowed names: {', '.join(prescription.COORDINATES)}")
    built = {}
    for key, value in coords.items():
        try:
            name = prescription.canonical(key, f"{where}.coordinates")
            presc = prescription.as_prescription(value, name, f"{where}.coordinates.{key}")
        except prescription.ForcingError as exc:
            raise ScenarioError(str(exc)) from None
        end = getattr(presc, "t_end", math.inf)
        if end < scn.duration + scn.timestep:
            raise ScenarioError(f"{where}.coordinates.{key}: the table ends at {end:.6g} s but "
                                f"the run lasts {scn.duration:.6g} s; it must cover the run")
        built[name] = presc
    comp = {k: v for k, v in built.items() if k in cmp.ROOT_COORDS}
    return Drive(element, built, comp, posture,
                 _comparison_posture(comp, _relative_head(posture)),
                 "; ".join(f"{k}: {v.describe()}" for k, v in built.items()))


DATA_DIR = Path(__file__).resolve().parents[2] / "validate" / "data"  # built-in data files


def data_file(scn, value, where: str) -> Path:
    """A measured file: a built-in data name (a stem in DATA_DIR, e.g. nbdl-8g-frontal-mean)
    or a path relative to the scenario file."""
    if not isinstance(value, str) or not value.strip():
        raise ScenarioError(f"{where}.file = {value!r}: a CSV or ISO-MME (.mme) file path or "
                            "a built-in data name is required")
    if "/" not in value and "\\" not in value and not value.endswith(".csv"):
        path = DATA_DIR / f"{value}.csv"
        if path.is_file():
            return path
    path = Path(value)
    if not path.is_absolute() and scn.path is not None:
        path = scn.path.parent / path
    if not path.is_file():
        names = sorted(p.stem for p in DATA_DIR.glob("*.csv"))
        raise ScenarioError(f"{where}.file = {value!r}: no such file ({path}); built-in data: "
                            f"{', '.join(names)}")
    return path


def _point(occ, value, element: int, where: str) -> np.ndarray:
    """The measured point from the element's mass centre, body axes (m)."""
    if value == "com":
        return np.zeros(3)
    if value == "nt":
        if element != 1:
            raise ScenarioError(f"{where}.point = 'nt': N-T is a point of element 1 (the chest), "
                                f"not of element {element}; give coordinates")
        from ...occupant.geometry import geometry

        return np.asarray(geometry(occ).nt, dtype=float)
    if isinstance(value, list) and len(value) == 3:
        return np.array([_number(f"{where}.point[{k}]", v, "m") for k, v in enumerate(value)])
    raise ScenarioError(f"{where}.point = {value!r}: allowed are 'nt' (N-T, element 1), 'com' "
                        "or [x, y, z] in the element's body axes from its mass centre")


def excite_measured(scn, table: dict, posture) -> Drive:
    """Measured motion (vom_mj.sim.measured): the forced element's six coordinates from the
    recorded motion of one of its points, read from a CSV file.

    Keys: element (1); file (a path relative to the scenario file, or a built-in data name:
    nbdl-8g-frontal-mean, nbdl-12g-frontal-mean); columns ({t, ax|x, ay|y, az|z, roll, pitch,
    yaw} = {column = "...", unit = "..."}); axes ("bowman", "sae-j211", "nbdl-lab"); point
    ("nt", "com" or [x, y, z] body axes from the mass centre); time_offset (data time of the
    run's t = 0; default 0); smoothing ("none", "gcv" or a penalty: angles and displacements).
    The comparison torso gets the same six coordinates."""
    where = f"{scn.where}: excitation"
    _reject_unknown(where, table, {"kind", "element", "file", "columns", "axes", "point",
                                   "time_offset", "smoothing"})
    element = int(table.get("element", 1))
    path = data_file(scn, table.get("file"), where)
    offset = _number(f"{where}.time_offset", table.get("time_offset", 0.0), "s")
    smoothing = table.get("smoothing", "none")
    point = _point(scn.occupant, table.get("point", "com"), element, where)
    centre = _centre(scn.occupant, posture, element)
    try:
        motion, notes = measured_stage.measured_motion(
            path, table.get("columns"), axes=table.get("axes", "bowman"), time_offset=offset,
            position0=centre, euler0=posture.euler[element - 1], offset=point,
            duration=scn.duration, timestep=scn.timestep,
            smoothing=None if smoothing == "none" else smoothing, where=where)
    except prescription.ForcingError as exc:
        raise ScenarioError(str(exc)) from None
    text = (f"measured motion of {path.name} ({notes['axes']} axes, data time - "
            f"{offset * 1e3:.4g} ms), point {table.get('point', 'com')} of element {element}")
    coords = motion.prescriptions(text)
    notes["point_m"] = point.tolist()
    return Drive(element, coords, dict(coords), posture,
                 _comparison_posture(coords, _relative_head(posture)), text, notes)


def _at_rest(excite):
    """The kind `excite`, started at rest under gravity when [initial] rest = true: every
    coordinate of the forced element forced, the posture (its forced angles at t = 0) held
    still by the neck compression and elastic references of vom_mj.sim.equilibrium.rest."""

    def run(scn, table: dict, posture) -> Drive:
        drive = excite(scn, table, posture)
        spec = scn.doc.get("initial", {})
        where = f"{scn.where}: initial"
        try:
            if not initial_stage.rest_requested(spec, where):
                return drive
        except initial_stage.InitialConditionError as exc:
            raise ScenarioError(str(exc)) from None
        missing = [c for c in prescription.ROOT_COORDINATES if c not in drive.vom]
        if missing:
            raise ScenarioError(f"{where}.rest = true: the forced element must be held in all "
                                f"six coordinates; kind {table.get('kind')!r} leaves "
                                f"{', '.join(missing)} free")
        start = drive.posture
        start.euler = np.array(start.euler, dtype=float)
        for k, name in enumerate(prescription.ANGLES):
            presc = prescription.as_prescription(drive.vom[name], name, where)
            start.euler[drive.element - 1, k] = presc(0.0)[0]
        try:
            held = equilibrium_stage.rest(scn.occupant, start, root=drive.element,
                                          where=f"{where}.rest")
        except equilibrium_stage.RestError as exc:
            raise ScenarioError(str(exc)) from None
        drive.posture, drive.references = held.posture, held.references
        drive.notes["rest"] = held.notes
        drive.description += (
            f"; at rest under gravity: neck compressed {held.notes['neck_compression_mm']:.3g} "
            f"mm, elastic references offset N-T {held.notes.get('nt_elastic_offset_deg', 0):.3g}"
            f" deg, N-H {held.notes.get('nh_elastic_offset_deg', 0):.3g} deg")
        return drive

    run.__doc__ = excite.__doc__
    run.__name__ = excite.__name__
    return run


EXCITATIONS = {name: _at_rest(f) for name, f in (
    ("pitch_rebound", excite_pitch_rebound), ("lateral_pulse", excite_lateral_pulse),
    ("car_yaw", excite_car_yaw), ("table", excite_table), ("measured", excite_measured))}
# The occupant in a vehicle, driven by its pulse alone (it builds its own simulation; a start
# at rest is its settling, so `[initial] rest` does not apply).
EXCITATIONS["vehicle"] = excite_vehicle
OWN_MODEL = frozenset({"vehicle"})  # kinds whose Drive builds its own Simulation (Drive.build)
