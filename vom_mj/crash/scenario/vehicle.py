"""The excitation kind `vehicle`: the occupant on a seat, in belts, against the interior of a
vehicle file, moved by the vehicle's crash pulse alone (vom_mj.sim.vehicle; issue 12).

Keys of [excitation] (kind = "vehicle"):
    vehicle    a vehicle file: a shipped name (`nbdl-sled`, ...; vom_mj/occupant/data/vehicle-*)
               or a path relative to the scenario file
    settle     settling time under gravity before the crash (default "0.5 s"; "0 s": none)
    [excitation.pulse]    the vehicle's velocity change, one of
        shape = "half-sine":  delta_v = ["x mph", "y mph"] (vehicle frame at t = 0; signed: a
                              frontal crash slows the vehicle, delta_v x < 0), duration, start
        shape = "trapezoid":  the same and rise (ramp time)
        shape = "table":      t = [...] with time_unit, ax = [...], ay = [...] with unit
                              (e.g. "g", "m/s**2"); linear between knots
        shape = "none":       no translation (a yaw-only crash)
        shape = "measured":   the sled's x acceleration recovered from a measured occupant
                              point (`measured_pulse`): file (a built-in data name such as
                              nbdl-8g-frontal-mean, or a CSV path relative to the scenario),
                              time_offset (data time of the run's t = 0, default 0),
                              smoothing (penalty of the displacement's smoothing spline,
                              s**3, default 1e-8; "none": interpolating quintic), columns
                              ({t, ax, x} = {column, unit}; default the NBDL T1 columns
                              t_ms, t1_ax_g, t1_x_mm), axes (default "nbdl-lab")
    [excitation.yaw]      optional car yaw (thesis §10.5), with pulse shape "none":
        acceleration = "120 rad/s**2", until = "0.06 s", then = "-4.24 rad/s**2" (until the
        yaw rate is 0); centre = ["x ft", "y ft"], the yaw centre in the vehicle frame
        (default its origin: the vehicle frame's origin then moves on a circle about it)
The vehicle starts at rest (the frame moving with it before the crash); nothing of the
occupant is forced, and there is no comparison model.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ...occupant import units as occ_units
from ...occupant.vehicle import load_vehicle
from ...sim import measured as measured_stage
from ...sim import pulse as pulse_stage
from ...sim.prescription import ForcingError, Function
from .drive import Drive
from .responses import car_yaw
from .values import ScenarioError, _number, _positive, _reject_unknown

G = 9.80665
# Built-in measured data (the same folder vom_mj.crash.scenario.excitations reads).
DATA_DIR = Path(__file__).resolve().parents[2] / "validate" / "data"
# The NBDL T1 columns: inertial x acceleration and x displacement relative to the sled.
MEASURED_COLUMNS = {"t": {"column": "t_ms", "unit": "ms"},
                    "ax": {"column": "t1_ax_g", "unit": "g"},
                    "x": {"column": "t1_x_mm", "unit": "mm"}}
# Default penalty of the smoothing spline of the relative displacement (s**3, scipy
# make_smoothing_spline's lam with t in s and x in m). The NBDL means are stored in steps of
# ~0.05 mm, which an interpolating spline turns into +-20 g of second derivative; lam = 1e-8
# follows the samples to 0.03 mm (8 g; 12 g alike) and leaves a plateau smooth to ~0.3 g.
# GCV is not offered: on these files it picks an almost straight line (35 mm off).
MEASURED_SMOOTHING = 1e-8
YAW_RAMP = 2e-3  # s: the car yaw's acceleration steps as linear ramps (see _yaw)


def _vehicle(scn, value, where: str):
    if not isinstance(value, str) or not value.strip():
        raise ScenarioError(f"{where}.vehicle = {occ_units._show(value)}: a vehicle file (a "
                            "shipped name like 'nbdl-sled' or a path) is required")
    path = Path(value)
    if not path.is_absolute() and scn.path is not None and (scn.path.parent / path).is_file():
        value = str(scn.path.parent / path)
    try:
        return load_vehicle(value)
    except occ_units.ParameterError as exc:
        raise ScenarioError(f"{where}.vehicle: {exc}") from None


def _pair(where: str, value, unit: str) -> tuple[float, float]:
    if not isinstance(value, list) or len(value) != 2:
        raise ScenarioError(f"{where} = {occ_units._show(value)}: two values with units "
                            f"(x, y in the vehicle frame), like ['-15 mph', '0 mph']")
    return _number(f"{where}[0]", value[0], unit), _number(f"{where}[1]", value[1], unit)


def _pulse(table, where: str, duration: float, timestep: float = 1e-4,
           base: Path | None = None) -> dict:
    """The vehicle's x and y prescriptions from [excitation.pulse] (base: the scenario file,
    for a measured file's relative path)."""
    if not isinstance(table, dict):
        raise ScenarioError(f"{where} = {occ_units._show(table)}: a table with shape = "
                            "'half-sine', 'trapezoid', 'table', 'measured' or 'none' is "
                            "required")
    shape = table.get("shape")
    try:
        if shape in ("half-sine", "trapezoid"):
            allowed = {"shape", "delta_v", "duration", "start"} | (
                {"rise"} if shape == "trapezoid" else set())
            _reject_unknown(where, table, allowed)
            if "delta_v" not in table or "duration" not in table:
                raise ScenarioError(f"{where}: shape = {shape!r} needs delta_v and duration")
            dv = _pair(f"{where}.delta_v", table["delta_v"], "m/s")
            big_t = _positive(f"{where}.duration", table["duration"], "s")
            start = _number(f"{where}.start", table.get("start", 0.0), "s")
            if start < 0:
                raise ScenarioError(f"{where}.start = {table['start']!r}: allowed range is "
                                    ">= 0 s")
            if start + big_t > duration + 1e-12 and start >= duration:
                raise ScenarioError(f"{where}.start = {table.get('start')!r}: the pulse starts "
                                    f"after the run ends ({duration:.6g} s)")
            out = {}
            for name, v in zip(("vehicle_x", "vehicle_y"), dv):
                if v == 0.0:
                    continue
                if shape == "half-sine":
                    out[name] = pulse_stage.half_sine(v, big_t, start)
                else:
                    rise = _positive(f"{where}.rise", table.get("rise"), "s")
                    out[name] = pulse_stage.trapezoid(v, big_t, rise, start)
            return out
        if shape == "table":
            _reject_unknown(where, table, {"shape", "t", "time_unit", "ax", "ay", "unit"})
            unit = table.get("unit", "m/s**2")
            factor = occ_units.unit_factor(unit, "m/s**2") if unit != "g" else G
            tf = occ_units.unit_factor(table.get("time_unit", "s"), "s")
            t = table.get("t")
            if not isinstance(t, list):
                raise ScenarioError(f"{where}.t: a list of times is required")
            out = {}
            for name, key in (("vehicle_x", "ax"), ("vehicle_y", "ay")):
                if key in table:
                    a = table[key]
                    if not isinstance(a, list) or any(
                            isinstance(v, bool) or not isinstance(v, (int, float)) for v in a):
                        raise ScenarioError(f"{where}.{key}: a list of numbers in {unit} is "
                                            "required")
                    out[name] = pulse_stage.acceleration_table(
                        [tf * float(v) for v in t], [factor * float(v) for v in a],
                        where=f"{where}.{key}")
            if not out:
                raise ScenarioError(f"{where}: shape = 'table' needs ax or ay")
            return out
        if shape == "none":
            _reject_unknown(where, table, {"shape"})
            return {}
        if shape == "measured":
            return {"vehicle_x": measured_pulse(table, where, duration, timestep, base)}
    except occ_units.ParameterError as exc:
        raise ScenarioError(f"{where}: {exc}") from None
    except ForcingError as exc:
        raise ScenarioError(f"{where}: {exc}") from None
    raise ScenarioError(f"{where}.shape = {occ_units._show(shape)}: allowed values are "
                        "half-sine, trapezoid, table, measured, none")


def _measured_file(value, where: str, base: Path | None) -> Path:
    """A built-in data name (a stem in DATA_DIR) or a CSV path relative to the scenario."""
    if not isinstance(value, str) or not value.strip():
        raise ScenarioError(f"{where}.file = {occ_units._show(value)}: a CSV file path or a "
                            "built-in data name (like 'nbdl-8g-frontal-mean') is required")
    if "/" not in value and "\\" not in value and not value.endswith(".csv"):
        path = DATA_DIR / f"{value}.csv"
        if path.is_file():
            return path
    path = Path(value)
    if not path.is_absolute() and base is not None:
        path = base.parent / path
    if not path.is_file():
        names = sorted(p.stem for p in DATA_DIR.glob("*.csv"))
        raise ScenarioError(f"{where}.file = {value!r}: no such file ({path}); built-in data: "
                            f"{', '.join(names)}")
    return path


def sled_acceleration(t, ax, x, smoothing=MEASURED_SMOOTHING) -> np.ndarray:
    """The sled's acceleration (m/s^2, the file's x axis) at the samples t (s): the point's
    inertial acceleration ax (m/s^2) minus the second derivative of its displacement relative
    to the sled x (m). The second derivative is that of a cubic smoothing spline of x
    (scipy make_smoothing_spline, penalty `smoothing` in s**3; continuous, piecewise linear),
    or with smoothing None of the interpolating quintic spline (make_interp_spline, k = 5)."""
    from scipy.interpolate import make_interp_spline, make_smoothing_spline

    t, ax, x = (np.asarray(v, dtype=float) for v in (t, ax, x))
    spline = (make_interp_spline(t, x, k=5) if smoothing is None
              else make_smoothing_spline(t, x, lam=float(smoothing)))
    return ax - spline.derivative(2)(t)


def measured_pulse(table: dict, where: str, duration: float, timestep: float = 1e-4,
                   base: Path | None = None) -> Function:
    """shape = "measured": the vehicle's x prescription from a measured occupant point whose
    inertial acceleration (ax) and displacement relative to the vehicle (x) are both recorded
    (the NBDL sled tests: T1; the data README: the sled's own acceleration is t1_ax minus the
    second derivative of t1_x). Read through vom_mj.sim.measured (columns, units, axes: the
    file's x axis to Bowman's x by measured.AXES, lab x = Bowman x for nbdl-lab); the sled's
    acceleration at every sample is `sled_acceleration` (ax minus the smoothed x''), then
    linear between the samples from run time 0 (data time time_offset; earlier samples are
    dropped, the vehicle starts at rest there) and integrated exactly twice
    (vom_mj.sim.pulse.acceleration_table). The data must cover run time 0 .. duration +
    timestep; ScenarioError names the file, the key and the allowed range."""
    _reject_unknown(where, table, {"shape", "file", "time_offset", "smoothing", "columns",
                                   "axes"})
    path = _measured_file(table.get("file"), where, base)
    offset = _number(f"{where}.time_offset", table.get("time_offset", 0.0), "s")
    smoothing = table.get("smoothing", MEASURED_SMOOTHING)
    if smoothing == "none":
        smoothing = None
    elif (isinstance(smoothing, bool) or not isinstance(smoothing, (int, float))
          or not (math.isfinite(smoothing) and smoothing > 0)):
        raise ScenarioError(f"{where}.smoothing = {occ_units._show(smoothing)}: allowed are "
                            "\"none\" (interpolating quintic) or a penalty > 0 (s**3; default "
                            f"{MEASURED_SMOOTHING:g})")
    columns = table.get("columns", MEASURED_COLUMNS)
    if not isinstance(columns, dict) or set(columns) != {"t", "ax", "x"}:
        raise ScenarioError(f"{where}.columns = {occ_units._show(columns)}: a table of exactly "
                            "t, ax and x, each {{ column = \"<name>\", unit = \"<unit>\" }}")
    axes = table.get("axes", "nbdl-lab")
    if not isinstance(axes, str) or axes not in measured_stage.AXES:
        raise ScenarioError(f"{where}.axes = {occ_units._show(axes)}: allowed values are "
                            f"{', '.join(measured_stage.AXES)}")
    sign = measured_stage.AXES[axes][0]
    try:
        chans = [measured_stage.channel(k, v, f"{where}.columns") for k, v in columns.items()]
        data = measured_stage.read_columns(path, chans, where)
    except ForcingError as exc:
        raise ScenarioError(str(exc)) from None
    t_data = data["t"]
    if np.any(np.diff(t_data) <= 0):
        k = int(np.argmax(np.diff(t_data) <= 0))
        raise ScenarioError(f"{path}: column {columns['t']['column']!r}: times must be strictly "
                            f"increasing (rows {k + 2}, {k + 3})")
    t = t_data - offset
    need = duration + timestep
    if t[0] > 1e-9 or t[-1] < need - 1e-9:
        raise ScenarioError(
            f"{where}.time_offset = {occ_units._show(table.get('time_offset', 0.0))}: {path} "
            f"covers data time {t_data[0]:.6g} .. {t_data[-1]:.6g} s, the run needs 0 .. "
            f"{need:.6g} s of run time: allowed time_offset is {t_data[0]:.6g} .. "
            f"{t_data[-1] - need:.6g} s, or a shorter duration")
    acc = sign * sled_acceleration(t_data, data["ax"], data["x"], smoothing)
    keep = t >= timestep - 1e-12
    knots = np.concatenate([[0.0], t[keep]])
    values = np.concatenate([[np.interp(0.0, t, acc)], acc[keep]])
    try:
        pulse = pulse_stage.acceleration_table(knots, values, where=where)
    except ForcingError as exc:
        raise ScenarioError(f"{where}: {exc}") from None
    inside = knots <= duration
    peak = float(values[inside][np.argmax(np.abs(values[inside]))])
    dv = float(pulse.qdot(duration))
    lam = "none" if smoothing is None else f"{smoothing:g} s^3"
    pulse.description = (f"measured sled pulse from {path.name} (ax - d2x/dt2, smoothing "
                         f"{lam}; data time - {offset * 1e3:.4g} ms): peak {peak / G:.3g} g, "
                         f"delta-v {dv:.4g} m/s by {duration * 1e3:.4g} ms")
    return pulse


def _yaw(table, where: str) -> dict:
    """The vehicle's yaw about a point of it (`centre`, vehicle frame; default its origin):
    vehicle_yaw, and with a centre off the origin the origin's x, y, which then move on the
    circle o = c - R(psi) c (o' = -psi' R'(psi) c, o'' = -psi'' R'(psi) c + psi'^2 R(psi) c)."""
    if not isinstance(table, dict):
        raise ScenarioError(f"{where} = {occ_units._show(table)}: a table with acceleration, "
                            "until and then is required")
    _reject_unknown(where, table, {"acceleration", "until", "then", "centre"})
    acc1 = _number(f"{where}.acceleration", table.get("acceleration"), "rad/s**2")
    t_r = _positive(f"{where}.until", table.get("until"), "s")
    acc2 = _number(f"{where}.then", table.get("then", 0.0), "rad/s**2")
    if acc1 * acc2 > 0:
        raise ScenarioError(f"{where}.then = {table.get('then')!r}: must slow the yaw down "
                            "(opposite sign to acceleration) or be 0")
    _, _, _, t_max = car_yaw(acc1, t_r, acc2)
    # The thesis's yaw acceleration steps from acc1 to acc2 at t_r and to 0 at t_max; a step
    # between two forcing knots cannot be followed exactly (the native forcing interpolates
    # linearly: 2.3e-6 rad off at t_r, over check_prescription's tolerance), so each step is a
    # linear ramp of YAW_RAMP centred on it: the same yaw-rate history outside the ramps, the
    # same peak rate and stopping time (a symmetric ramp keeps the integral of the step).
    r = YAW_RAMP
    knots = [0.0, t_r - r / 2, t_r + r / 2]
    values = [acc1, acc1, acc2]
    if math.isfinite(t_max):
        knots += [t_max - r / 2, t_max + r / 2]
        values += [acc2, 0.0]
    yaw = pulse_stage.acceleration_table(knots, values, where=where)
    psi, rate, accel = yaw.q, yaw.qdot, yaw.qacc
    text = (f"car yaw {acc1:.4g} rad/s^2 until {t_r:.4g} s, then {acc2:.4g} rad/s^2 (steps as "
            f"{r * 1e3:.3g} ms ramps)")
    out = {"vehicle_yaw": Function(psi, rate, accel, text)}
    centre = table.get("centre")
    if centre is None:
        return out
    if not isinstance(centre, list) or len(centre) != 2:
        raise ScenarioError(f"{where}.centre = {occ_units._show(centre)}: two lengths (x, y of "
                            "the yaw centre in the vehicle frame), like ['-1 ft', '1.25 ft']")
    cx, cy = (_number(f"{where}.centre[{k}]", v, "m") for k, v in enumerate(centre))

    def parts(t):
        p, w, a = psi(t), rate(t), accel(t)
        c, s = np.cos(p), np.sin(p)
        rc = (c * cx - s * cy, s * cx + c * cy)          # R c
        dc = (-s * cx - c * cy, c * cx - s * cy)         # R' c
        return rc, dc, w, a

    def axis(k):
        def q(t):
            rc, _, _, _ = parts(t)
            return (cx, cy)[k] - rc[k]

        def qd(t):
            _, dc, w, _ = parts(t)
            return -w * dc[k]

        def qa(t):
            rc, dc, w, a = parts(t)
            return -a * dc[k] + w * w * rc[k]

        return Function(q, qd, qa, f"origin on the yaw circle about ({cx:.4g}, {cy:.4g}) m")

    out["vehicle_x"], out["vehicle_y"] = axis(0), axis(1)
    return out


def excite_vehicle(scn, table: dict, posture) -> Drive:
    """The occupant in the vehicle file's seat and belts, driven by its pulse alone (see the
    module docstring)."""
    from ...sim import vehicle as vehicle_stage

    where = f"{scn.where}: excitation"
    _reject_unknown(where, table, {"kind", "vehicle", "settle", "pulse", "yaw"})
    vehicle = _vehicle(scn, table.get("vehicle"), where)
    try:
        vehicle.check_bodies(list(_body_names(scn.occupant)))
    except occ_units.ParameterError as exc:
        raise ScenarioError(f"{where}.vehicle: {exc}") from None
    settle = _number(f"{where}.settle", table.get("settle", "0.5 s"), "s")
    if settle < 0:
        raise ScenarioError(f"{where}.settle = {table['settle']!r}: allowed range is >= 0 s")
    coords = _pulse(table.get("pulse", {"shape": "none"}), f"{where}.pulse", scn.duration,
                    scn.timestep, scn.path)
    if "yaw" in table:
        if coords:
            raise ScenarioError(f"{where}: a yaw with a translation pulse is not supported yet "
                                "(give pulse.shape = 'none' with yaw)")
        coords.update(_yaw(table["yaw"], f"{where}.yaw"))
    seated = vehicle_stage.seated_posture(scn.occupant, vehicle.seat)
    text = (f"vehicle {vehicle.name} ({vehicle.where}): "
            + ("; ".join(f"{k} {p.describe()}" for k, p in coords.items()) or "at rest"))
    notes = {"vehicle": vehicle.where, "settle_s": settle}

    def build(forcing, timestep: float, horizon: float, path: str = "plugin",
              tolerance: float | None = None):
        sim = vehicle_stage.VehicleSimulation(scn.occupant, vehicle, seated, forcing=forcing,
                                              timestep=timestep, path=path,
                                              forcing_horizon=horizon, tolerance=tolerance)
        if settle > 0:
            settled = vehicle_stage.settle(scn.occupant, vehicle, seated, path=path,
                                           timestep=timestep, duration=settle)
            vehicle_stage.start_settled(sim, settled)
            notes["settled"] = {"speed": settled.speed, "reused": settled.reused}
        return sim

    full = vehicle_stage.vehicle_forcing(coords, where=where).prescriptions
    return Drive(vehicle_stage.PELVIS, dict(full), {}, seated, None, text, notes, build=build)


def _body_names(occ):
    yield "head"
    for i, e in enumerate(occ.elements, 1):
        yield f"element{i}"
        if e.name:
            yield e.name
