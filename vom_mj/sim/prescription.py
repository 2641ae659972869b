"""Prescribed motion of one coordinate (SPEC §5, thesis §7): the coordinates that can be
forced, the prescription kinds and how scenario data become them.

Any subset of these coordinates may be prescribed (names as used in scenario files):

| name | model joint | meaning (Bowman's conventions, SI) |
|---|---|---|
| x, y, z | root_x, root_y, root_z | root element's mass-centre position (m; x forward, y right, z down) |
| yaw, pitch, roll | root_yaw, root_pitch, root_roll | root element's inertial Euler angles psi, theta, phi (rad) |
| neck_x, neck_y, neck_z | neck_x, neck_y, neck_z | neck vector N-T -> N-H in e_1 (m); qpos = value + l_eq for z |
| vehicle_x .. vehicle_roll | the same | the vehicle's position (m) and Euler angles (rad) in Bowman's inertial frame, from its rest position at t = 0 (models with a vehicle: vom_mj.model.vehicle) |

Aliases: root_x .. root_roll, psi, theta, phi (`canonical`). How a set of them is imposed on a
model: vom_mj.sim.forcing.

Prescriptions:
- `Function(q, qdot, qacc)`: three callables of t (s);  `Constant(value)`.
- `Table(t, q, qdot, qacc)`: each made continuous by linear interpolation (thesis §7.2.1).
- `SplineTable(t, q, lam=None)`: q alone, differentiated through the cubic smoothing spline of
  scipy.interpolate.make_smoothing_spline (lam None: chosen by generalized cross-validation).
  `Table.from_q(t, q, lam)` builds one.
Tables must start at or before t = 0; evaluating past their last time is an error.
`as_prescription` makes one from a number, a triple of callables or a scenario table mapping
(units read strictly: an angle needs an angle unit).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from ..occupant.units import unit_factor

# Canonical names in model order, their joints and kinds.
ROOT_COORDINATES = ("x", "y", "z", "yaw", "pitch", "roll")
NECK_COORDINATES = ("neck_x", "neck_y", "neck_z")
COORDINATES = ROOT_COORDINATES + NECK_COORDINATES
# The vehicle's six coordinates (x, y, z slides, then yaw, pitch, roll hinges in Bowman's order);
# forced in a model that carries a vehicle body (vom_mj.model.vehicle).
VEHICLE_COORDINATES = tuple(f"vehicle_{n}" for n in ROOT_COORDINATES)
VEHICLE_ANGLES = ("vehicle_yaw", "vehicle_pitch", "vehicle_roll")
ALL_COORDINATES = COORDINATES + VEHICLE_COORDINATES
JOINTS = {name: (f"root_{name}" if name in ROOT_COORDINATES else name) for name in ALL_COORDINATES}
ANGLES = ("yaw", "pitch", "roll")
ALIASES = {**{f"root_{n}": n for n in ROOT_COORDINATES}, "psi": "yaw", "theta": "pitch",
           "phi": "roll", **{n: n for n in ALL_COORDINATES}}
_TIME_TOL = 1e-9


class ForcingError(ValueError):
    """Bad forcing input or a forcing that cannot be imposed on this model or state."""


def canonical(name: str, where: str = "forcing") -> str:
    """The canonical coordinate name for `name` (or an alias); ForcingError if unknown."""
    try:
        return ALIASES[name]
    except (KeyError, TypeError):
        raise ForcingError(
            f"{where}: unknown forced coordinate {name!r}; allowed: {', '.join(ALL_COORDINATES)} "
            "(aliases root_x .. root_roll, psi, theta, phi)") from None


def base_unit(name: str) -> str:
    return "rad" if name in ANGLES or name in VEHICLE_ANGLES else "m"


# ---------------------------------------------------------------------------------------------
# Prescriptions of one coordinate

class Prescription:
    """q(t), qdot(t), qacc(t) of one coordinate (SI). Subclasses define `sample`."""

    t_start = -math.inf
    t_end = math.inf

    def sample(self, times) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        raise NotImplementedError

    def __call__(self, t: float) -> tuple[float, float, float]:
        q, qd, qa = self.sample(np.array([t]))
        return float(q[0]), float(qd[0]), float(qa[0])

    def describe(self) -> str:
        return type(self).__name__

    def _check_range(self, times: np.ndarray, where: str) -> None:
        if times.size and (times.min() < self.t_start - _TIME_TOL
                           or times.max() > self.t_end + _TIME_TOL):
            raise ForcingError(
                f"{where}: time {times.max() if times.max() > self.t_end else times.min():.6g} s "
                f"is outside the table's range [{self.t_start:.6g}, {self.t_end:.6g}] s")


def _call_vectorized(f: Callable, t: np.ndarray) -> np.ndarray:
    try:
        out = np.asarray(f(t), dtype=float)
        if out.shape == t.shape:
            return out
        if out.ndim == 0:
            return np.full(t.shape, float(out))
    except TypeError:
        pass
    return np.array([float(f(float(x))) for x in t])


class Function(Prescription):
    """Analytic prescription: callables q(t), qdot(t), qacc(t) (SI; t in s). smooth: the
    callables are smooth on the scale of the steps (no kinks or breaks in qacc within tens of
    us), which lets variable steps tabulate them more coarsely (sim.adaptive.knot_spacing);
    the default False suits measured motion and pulses with corners."""

    def __init__(self, q: Callable, qdot: Callable, qacc: Callable, description: str = "",
                 smooth: bool = False):
        for key, f in (("q", q), ("qdot", qdot), ("qacc", qacc)):
            if not callable(f):
                raise ForcingError(f"Function.{key}: a callable of t is required, got {f!r}")
        self.q, self.qdot, self.qacc = q, qdot, qacc
        self.description = description or "analytic function"
        self.smooth = bool(smooth)

    def sample(self, times):
        t = np.asarray(times, dtype=float)
        return (_call_vectorized(self.q, t), _call_vectorized(self.qdot, t),
                _call_vectorized(self.qacc, t))

    def __call__(self, t):
        return float(self.q(t)), float(self.qdot(t)), float(self.qacc(t))

    def describe(self):
        return self.description


class Constant(Prescription):
    """q = value, qdot = qacc = 0 (e.g. a non-participating coordinate held at 0, §7.2.2)."""

    def __init__(self, value: float = 0.0):
        value = float(value)
        if not math.isfinite(value):
            raise ForcingError(f"Constant: value {value!r} is not finite")
        self.value = value

    def sample(self, times):
        t = np.asarray(times, dtype=float)
        return np.full(t.shape, self.value), np.zeros(t.shape), np.zeros(t.shape)

    def __call__(self, t):
        return self.value, 0.0, 0.0

    def describe(self):
        return f"constant {self.value:.6g}"


def _check_times(t, where: str) -> np.ndarray:
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.size < 2:
        raise ForcingError(f"{where}.t: a 1-D list of at least 2 times is required (got shape "
                           f"{t.shape})")
    bad = np.flatnonzero(~np.isfinite(t))
    if bad.size:
        raise ForcingError(f"{where}.t[{bad[0]}] = {float(t[bad[0]])!r}: times must be finite "
                           "numbers")
    step = np.diff(t)
    bad = np.flatnonzero(step <= 0)
    if bad.size:
        k = int(bad[0])
        raise ForcingError(f"{where}.t: times must be strictly increasing; t[{k + 1}] = "
                           f"{t[k + 1]:.6g} s follows t[{k}] = {t[k]:.6g} s")
    if t[0] > _TIME_TOL:
        raise ForcingError(f"{where}.t: the table must cover t = 0 (first time is {t[0]:.6g} s)")
    return t


def _check_values(values, n: int, where: str, key: str) -> np.ndarray:
    v = np.asarray(values, dtype=float)
    if v.shape != (n,):
        raise ForcingError(f"{where}.{key}: {v.size} values given for {n} times (shape "
                           f"{v.shape}); one value per time is required")
    bad = np.flatnonzero(~np.isfinite(v))
    if bad.size:
        raise ForcingError(f"{where}.{key}[{bad[0]}] = {float(v[bad[0]])!r}: values must be finite "
                           "numbers (NaN or inf found)")
    return v


class Table(Prescription):
    """Tabulated q, qdot, qacc (SI), each continuous by linear interpolation (thesis §7.2.1)."""

    def __init__(self, t, q, qdot, qacc, where: str = "table"):
        self.t = _check_times(t, where)
        n = self.t.size
        self.q = _check_values(q, n, where, "q")
        self.qdot = _check_values(qdot, n, where, "qdot")
        self.qacc = _check_values(qacc, n, where, "qacc")
        self.where = where
        self.t_start, self.t_end = float(self.t[0]), float(self.t[-1])

    @staticmethod
    def from_q(t, q, lam: float | None = None, where: str = "table") -> SplineTable:
        """A table of q alone, differentiated by a cubic smoothing spline (see SplineTable)."""
        return SplineTable(t, q, lam=lam, where=where)

    def sample(self, times):
        t = np.asarray(times, dtype=float)
        self._check_range(t, self.where)
        return (np.interp(t, self.t, self.q), np.interp(t, self.t, self.qdot),
                np.interp(t, self.t, self.qacc))

    def __call__(self, t):
        if not self.t_start - _TIME_TOL <= t <= self.t_end + _TIME_TOL:
            self._check_range(np.array([t]), self.where)
        i = int(np.clip(np.searchsorted(self.t, t) - 1, 0, self.t.size - 2))
        w = (t - self.t[i]) / (self.t[i + 1] - self.t[i])
        w = min(max(w, 0.0), 1.0)
        return tuple(float(a[i] + w * (a[i + 1] - a[i])) for a in (self.q, self.qdot, self.qacc))

    def describe(self):
        return (f"table of q, qdot, qacc, {self.t.size} points on [{self.t_start:.6g}, "
                f"{self.t_end:.6g}] s, linear interpolation")


class SplineTable(Prescription):
    """Tabulated q alone; qdot and qacc from scipy.interpolate.make_smoothing_spline (cubic,
    penalty lam * integral of q''^2; lam None: chosen by generalized cross-validation).

    q, qdot, qacc are one function and its derivatives, so the forcing is consistent; qacc is
    continuous and piecewise linear. The fitted q differs from the data by the smoothing:
    `residual` is the largest |q_spline - q_data| (SI)."""

    def __init__(self, t, q, lam: float | None = None, where: str = "table"):
        from scipy.interpolate import make_smoothing_spline

        self.t = _check_times(t, where)
        data = _check_values(q, self.t.size, where, "q")
        if self.t.size < 5:
            raise ForcingError(f"{where}: a smoothing spline needs at least 5 points "
                               f"(got {self.t.size}); give qdot and qacc instead")
        if lam is not None and not (math.isfinite(lam) and lam >= 0):
            raise ForcingError(f"{where}.lam = {lam!r}: allowed range is >= 0 (or none for GCV)")
        self.lam = lam
        self.spline = make_smoothing_spline(self.t, data, lam=lam)
        self.d1 = self.spline.derivative(1)
        self.d2 = self.spline.derivative(2)
        self.where = where
        self.t_start, self.t_end = float(self.t[0]), float(self.t[-1])
        self.residual = float(np.max(np.abs(self.spline(self.t) - data)))

    def sample(self, times):
        t = np.asarray(times, dtype=float)
        self._check_range(t, self.where)
        return self.spline(t), self.d1(t), self.d2(t)

    def __call__(self, t):
        if not self.t_start - _TIME_TOL <= t <= self.t_end + _TIME_TOL:
            self._check_range(np.array([t]), self.where)
        return float(self.spline(t)), float(self.d1(t)), float(self.d2(t))

    def describe(self):
        how = "GCV-chosen lam" if self.lam is None else f"lam = {self.lam:.6g}"
        return (f"table of q, {self.t.size} points on [{self.t_start:.6g}, {self.t_end:.6g}] s, "
                f"differentiated by scipy make_smoothing_spline (cubic, {how}; "
                f"max |fit - data| = {self.residual:.3g})")


# ---------------------------------------------------------------------------------------------
# From scenario data

def as_prescription(value, name: str, where: str) -> Prescription:
    """A Prescription from a Prescription, a number, a (q, qdot, qacc) triple of callables or a
    table mapping (its keys: vom_mj.sim.forcing.Forcing.from_spec)."""
    if isinstance(value, Prescription):
        return value
    if isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool):
        if not math.isfinite(float(value)):
            raise ForcingError(f"{where} = {value!r}: a finite number is required")
        return Constant(float(value))
    if isinstance(value, tuple) and len(value) == 3 and all(callable(f) for f in value):
        return Function(*value)
    if isinstance(value, dict):
        return _table_from_dict(value, name, where)
    raise ForcingError(f"{where}: {value!r} is not a prescription; give a number, a table "
                       "mapping (t, q, qdot, qacc | t, q[, lam]), a Function or a Table")


_TABLE_KEYS = {"t", "q", "qdot", "qacc", "lam", "unit", "time_unit", "value"}


def _factor(unit: str, base: str, where: str) -> float:
    """The factor from a unit alone to `base`, angles strict (vom_mj.occupant.units.unit_factor:
    'deg' for rad; a plain number or a length is refused for an angle)."""
    try:
        return unit_factor(unit, base)
    except Exception as exc:  # noqa: BLE001 (pint's parser raises many kinds on malformed text)
        raise ForcingError(f"{where} = {unit!r}: not a unit convertible to {base} ({exc})") from None


def _table_from_dict(doc: dict, name: str, where: str) -> Prescription:
    unknown = sorted(set(doc) - _TABLE_KEYS)
    if unknown:
        raise ForcingError(f"{where}: unknown key(s) {', '.join(unknown)}; allowed: "
                           f"{', '.join(sorted(_TABLE_KEYS))}")
    fq = _factor(doc.get("unit", base_unit(name)), base_unit(name), f"{where}.unit")
    ft = _factor(doc.get("time_unit", "s"), "s", f"{where}.time_unit")
    if "value" in doc:
        extra = sorted(set(doc) - {"value", "unit"})
        if extra:
            raise ForcingError(f"{where}: 'value' (a constant) cannot be combined with "
                               f"{', '.join(extra)}")
        value = doc["value"]
        if isinstance(value, str) and "unit" not in doc:
            return as_prescription(_text_value(value, base_unit(name), f"{where}.value"), name,
                                   f"{where}.value")
        return as_prescription(_plain_number(value, f"{where}.value", doc.get("unit")) * fq,
                               name, f"{where}.value")
    for key in ("t", "q"):
        if key not in doc:
            raise ForcingError(f"{where}: a table needs key {key!r} (keys: t, q, qdot, qacc "
                               "for linear interpolation; t, q[, lam] for a smoothing spline)")
    time_unit = doc.get("time_unit", "s")
    unit = doc.get("unit", base_unit(name))
    t = _numbers(doc["t"], f"{where}.t", f"time_unit = {time_unit!r}") * ft
    q = _numbers(doc["q"], f"{where}.q", f"unit = {unit!r}") * fq
    has = [k for k in ("qdot", "qacc") if k in doc]
    if len(has) == 2:
        if "lam" in doc:
            raise ForcingError(f"{where}.lam: only for a table of q alone (smoothing spline)")
        rate = f"unit/time_unit = {unit!r}/{time_unit!r}"
        return Table(t, q, _numbers(doc["qdot"], f"{where}.qdot", rate) * fq / ft,
                     _numbers(doc["qacc"], f"{where}.qacc", rate + "**2") * fq / ft ** 2,
                     where=where)
    if has:
        raise ForcingError(f"{where}: {has[0]} given without "
                           f"{'qacc' if has[0] == 'qdot' else 'qdot'}; give both, or neither "
                           "(q is then differentiated by a smoothing spline)")
    lam = doc.get("lam")
    if lam is not None:
        lam = _plain_number(lam, f"{where}.lam", None) * ft ** 3  # penalty: q''^2 over time
    return SplineTable(t, q, lam=lam, where=where)


def _plain_number(value, where: str, unit) -> float:
    """A number of a forcing table (its unit given by the table's unit keys)."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        hint = f" in unit = {unit!r}" if unit else ""
        shown = repr(value) if len(repr(value)) <= 60 else repr(value)[:57] + "..."
        raise ForcingError(f"{where} = {shown}: a number{hint} is required")
    return float(value)


def _text_value(text: str, unit: str, where: str) -> float:
    """A constant written with its unit ('3 deg'), angles strict."""
    from ..occupant.units import AngleUnitError, convert, describe_unit

    try:
        return convert(text, unit)
    except AngleUnitError as exc:
        raise ForcingError(f"{where} = {text!r}: {exc}") from None
    except Exception as exc:  # noqa: BLE001 (pint's parser raises many kinds on malformed text)
        raise ForcingError(f"{where} = {text!r}: cannot read as {unit} "
                           f"({describe_unit(unit)}): {exc}") from None


def _numbers(values, where: str, units: str) -> np.ndarray:
    """A list of plain numbers of a forcing table (units from the table's unit keys)."""
    if isinstance(values, (list, tuple)):
        for k, v in enumerate(values):
            if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
                shown = repr(v) if len(repr(v)) <= 60 else repr(v)[:57] + "..."
                raise ForcingError(f"{where}[{k}] = {shown}: a number is required (a table's "
                                   f"numbers take their units from {units}; write units there, "
                                   "not in the list)")
        return np.array(values, dtype=float)
    if isinstance(values, np.ndarray) and values.dtype.kind in "iuf":
        return values.astype(float)
    shown = repr(values) if len(repr(values)) <= 60 else repr(values)[:57] + "..."
    raise ForcingError(f"{where} = {shown}: a list of numbers is required (in {units})")
