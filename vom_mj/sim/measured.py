"""Measured motion of a forced element: recorded channels (a CSV file, or an ISO-MME test:
vom_mj.sim.isomme_input) made into exact prescriptions of its six Bowman coordinates (x, y, z of
the mass centre, yaw, pitch, roll).

The CSV file: a header row of column names, then one row of numbers per sample (an ISO-MME
test, a .mme file: channels named by code or name, time "time", units from the channel files). Which column is
which input, and its unit, is given by the caller (a scenario's `[excitation.columns]`):

    t              time, unit a time ("ms", "s"): strictly increasing, finite
    ax, ay, az     acceleration of the measured point, unit an acceleration ("m/s**2",
                   "ft/s**2"; "g" is standard gravity, 9.80665 m/s**2, not the gram)
    x, y, z        displacement of the measured point, unit a length ("mm", "in")
    roll, pitch,   rotation of the element about the x, y, z axes of the file: an angle
    yaw            ("rad", "deg"), an angular velocity ("rad/s", "deg/s") or an angular
                   acceleration ("rad/s**2"); the unit says which

An axis takes either its acceleration or its displacement, not both; an axis or a rotation not
given is held (the point does not move along it, the angle keeps its initial value).

Axis conventions (`AXES`), converted in one place (`_convert`): "bowman" (x forward, y right,
z down); "sae-j211" (SAE J211 / ISO 6487 occupant and vehicle axes: x forward, y right, z down,
the same as Bowman's); "nbdl-lab" (the NBDL laboratory: x forward, y left, z up, so x_B = x,
y_B = -y, z_B = -z; a 180 deg turn about x, so the z-y-x Euler angles map exactly as
yaw_B = -yaw, pitch_B = -pitch, roll_B = roll: the NBDL flexion, positive about +y, is a
negative Bowman pitch).

Time: run time t = data time - time_offset. What is applied is the change from the run's
start: the element starts at its initial posture and moves by the measured change after it.

Between samples (all exact, so q, qdot, qacc are one function and its derivatives):
- accelerations: an interpolating cubic spline (make_interp_spline, k = 3, not-a-knot: through
  every sample, twice continuously differentiable), integrated twice exactly from rest at
  t = 0 (velocity and displacement 0 there): piecewise-quintic displacement. (Linear
  interpolation would give exact cubic positions too, but a qacc with a kink at every sample,
  which RK4 and finite differences follow only to O(h) there.)
- angular velocities: an interpolating quartic spline (k = 4), integrated once exactly (angle
  change 0 at t = 0); angular accelerations as translational ones;
- angles and displacements: an interpolating quintic spline (make_interp_spline, k = 5), or
  with `smoothing` "gcv" or a penalty lam (SI: q-unit**2 s**3) the cubic smoothing spline of
  scipy make_smoothing_spline; q(t) - q(0) is applied.
Every qacc is so twice continuously differentiable except a smoothing spline's (continuous,
piecewise linear): the transport terms carry the angles' second derivatives into x, y, z,
and a kink at every sample would be followed by RK4 and finite differences only to O(h).

The measured point (`point`) is a point fixed in the element, given in its body axes relative
to its mass centre (m). The mass centre follows exactly (`RigidMotion`, the one place the
transport terms live): x_cm = x_p + R d, v_cm = v_p + R' d, a_cm = a_p + R'' d with
d = r_cm - r_p and R = Rz(yaw) Ry(pitch) Rx(roll) (body to inertial), R' and R'' by the
product rule from the angles' rates and accelerations.

Errors (ForcingError) name the file, the column and what is allowed: a missing column, a unit
that does not convert, times that are not finite and strictly increasing, a value that is not a
finite number, data that do not cover the run, an unknown axis convention.
"""

from __future__ import annotations

import copy
import csv
import hashlib
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..occupant.kept import Kept, inputs_key
from ..occupant.units import unit_factor
from .prescription import ForcingError, Function, Prescription

STANDARD_GRAVITY = 9.80665
# Sign of each Bowman axis against the file's axes (x, y, z): v_B = diag(signs) v_file.
AXES = {"bowman": (1.0, 1.0, 1.0), "sae-j211": (1.0, 1.0, 1.0), "nbdl-lab": (1.0, -1.0, -1.0)}
TRANSLATION = {"x": (0, "m"), "y": (1, "m"), "z": (2, "m"),
               "ax": (0, "m/s**2"), "ay": (1, "m/s**2"), "az": (2, "m/s**2")}
ROTATION = {"roll": 0, "pitch": 1, "yaw": 2}   # index in the file's (x, y, z) axes
INPUTS = ("t",) + tuple(TRANSLATION) + tuple(ROTATION)
_ANGLE_KINDS = (("rad", 0), ("rad/s", 1), ("rad/s**2", 2))  # unit base, derivative order


@dataclass(frozen=True)
class Channel:
    """One input read from the file: key (t, ax, pitch, ...), column, unit as written, the
    factor to SI and the derivative order of the quantity (0 q, 1 rate, 2 acceleration)."""

    key: str
    column: str
    unit: str
    factor: float
    order: int


def _unit(text, base: str, where: str) -> float:
    if isinstance(text, str) and text.strip() in ("g", "G") and base == "m/s**2":
        return STANDARD_GRAVITY
    try:
        return unit_factor(text, base)
    except Exception as exc:  # noqa: BLE001 (pint raises many kinds on malformed text)
        raise ForcingError(f"{where} = {text!r}: not a unit convertible to {base} "
                           f"({exc})") from None


def channel(key: str, spec, where: str) -> Channel:
    """A Channel from `{ column = "...", unit = "..." }` (where: names the file and key)."""
    if key not in INPUTS:
        raise ForcingError(f"{where}: unknown input {key!r}; allowed: {', '.join(INPUTS)}")
    if not isinstance(spec, dict) or set(spec) != {"column", "unit"} \
            or not all(isinstance(v, str) and v.strip() for v in spec.values()):
        raise ForcingError(f"{where}.{key} = {spec!r}: a table {{ column = \"<name>\", unit = "
                           "\"<unit>\" }} is required (the column's name in the file's header "
                           "and its unit)")
    unit = spec["unit"]
    if key == "t":
        return Channel(key, spec["column"], unit, _unit(unit, "s", f"{where}.t.unit"), 0)
    if key in TRANSLATION:
        base = TRANSLATION[key][1]
        return Channel(key, spec["column"], unit, _unit(unit, base, f"{where}.{key}.unit"),
                       2 if key.startswith("a") else 0)
    for base, order in _ANGLE_KINDS:
        try:
            return Channel(key, spec["column"], unit, unit_factor(unit, base), order)
        except Exception:  # noqa: BLE001, S112 (not this kind of angle quantity: the next)
            continue
    raise ForcingError(f"{where}.{key}.unit = {unit!r}: not an angle (rad, deg), an angular "
                       "velocity (rad/s, deg/s) or an angular acceleration (rad/s**2)")


def read_columns(path: Path, channels: list[Channel], where: str) -> dict[str, np.ndarray]:
    """The named columns of a CSV file (or the channels of an ISO-MME test, a .mme file:
    vom_mj.sim.isomme_input) as SI arrays {key: values}; ForcingError naming the file, the
    column and the row of anything missing, non-numeric or not finite."""
    if path.suffix.lower() == ".mme":
        return _read_isomme(path, channels, where)
    try:
        with open(path, newline="", encoding="utf-8") as fh:
            rows = list(csv.reader(fh))
    except (OSError, UnicodeDecodeError) as exc:
        raise ForcingError(f"{where}: cannot read measured file {path} ({exc})") from None
    if len(rows) < 3:
        raise ForcingError(f"{path}: a header row and at least 2 rows of samples are required "
                           f"(the file has {len(rows)} rows)")
    header = [h.strip() for h in rows[0]]
    out = {}
    for ch in channels:
        if ch.column not in header:
            shown = ", ".join(header[:40]) + (" ..." if len(header) > 40 else "")
            raise ForcingError(f"{path}: no column {ch.column!r} (the {ch.key} input of "
                               f"{where}); the header has: {shown}")
        k = header.index(ch.column)
        values = np.empty(len(rows) - 1)
        for r, row in enumerate(rows[1:], start=2):
            text = row[k].strip() if k < len(row) else ""
            try:
                values[r - 2] = float(text)
            except ValueError:
                values[r - 2] = math.nan
            if not math.isfinite(values[r - 2]):
                raise ForcingError(f"{path}: row {r}, column {ch.column!r} = {text!r}: a finite "
                                   f"number ({ch.unit}) is required")
        out[ch.key] = values * ch.factor
    return out


def _read_isomme(path: Path, channels: list[Channel], where: str) -> dict[str, np.ndarray]:
    """ISO-MME channels in SI: each in its file's unit, converted to the column table's."""
    from . import isomme_input

    data = isomme_input.read(path, [c.column for c in channels], where)
    out = {}
    for ch in channels:
        values, unit = data[ch.column]
        if ch.key == "t":
            base = "s"
        elif ch.key in TRANSLATION:
            base = TRANSLATION[ch.key][1]
        else:
            base = _ANGLE_KINDS[ch.order][0]
        try:   # the file's unit, read as the column table's kind of quantity
            factor = _unit(unit, base, f"{path}: channel {ch.column!r} unit")
        except ForcingError:
            raise ForcingError(f"{path}: channel {ch.column!r} is in {unit!r}, which does not "
                               f"convert to {ch.unit!r} (the unit of {where}.columns."
                               f"{ch.key})") from None
        bad = np.flatnonzero(~np.isfinite(values))
        if bad.size:
            raise ForcingError(f"{path}: channel {ch.column!r}, sample {int(bad[0]) + 1}: a "
                               "finite number is required")
        out[ch.key] = values * factor
    return out


def _convert(axes: str, vectors: dict[int, np.ndarray], angles: dict[int, np.ndarray],
             where: str) -> tuple[dict[int, np.ndarray], dict[int, np.ndarray]]:
    """File axes -> Bowman: translations v_B[i] = s_i v[i]; rotations about axis i (Euler
    z-y-x of the file) times s_i det(S) (exact for the diagonal S of AXES)."""
    if not isinstance(axes, str) or axes not in AXES:
        raise ForcingError(f"{where}.axes = {axes!r}: unknown axis convention; allowed: "
                           f"{', '.join(AXES)}")
    s = AXES[axes]
    det = s[0] * s[1] * s[2]
    return ({i: s[i] * v for i, v in vectors.items()},
            {i: s[i] * det * v for i, v in angles.items()})


# ---------------------------------------------------------------------------------------------
# One axis: samples -> exact q, qdot, qacc (change from t = 0)

class Piece:
    """q(t) - q(0), qdot, qacc of one measured quantity on [t_start, t_end] (run time, SI)."""

    def __init__(self, t: np.ndarray, values: np.ndarray, order: int, smoothing=None):
        from scipy.interpolate import make_interp_spline, make_smoothing_spline

        if order == 2:
            spline = make_interp_spline(t, values, k=3).antiderivative(2)
        elif order == 1:
            spline = make_interp_spline(t, values, k=4).antiderivative(1)
        elif smoothing is None:
            spline = make_interp_spline(t, values, k=5)
        else:
            spline = make_smoothing_spline(t, values, lam=None if smoothing == "gcv"
                                           else float(smoothing))
        self.q, self.d1, self.d2 = spline, spline.derivative(1), spline.derivative(2)
        self.q0, self.v0 = float(self.q(0.0)), float(self.d1(0.0))
        # From rest for integrated quantities: the velocity at t = 0 is removed too.
        self.rest = order == 2
        self.t_start, self.t_end = float(t[0]), float(t[-1])

    def sample(self, t: np.ndarray):
        v0 = self.v0 if self.rest else 0.0
        return (self.q(t) - self.q0 - v0 * t, self.d1(t) - v0, self.d2(t))


def _rotated(angles, rates, accs, d) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """R d and its first and second time derivatives, (3, k) each, for R = Rz(psi) Ry(theta)
    Rx(phi) (angles, rates, accs: roll, pitch, yaw arrays (k,), about x, y, z) and a body
    vector d (3,). From the frame's angular velocity: (R d)' = w x R d and (R d)'' =
    w' x R d + w x (w x R d), with w = psi' e_z + theta' Rz e_y + phi' Rz Ry e_x (intrinsic
    z-y-x); element-wise on (3, k) arrays, so a measured run's ~25,000 knots cost ~3 ms (as
    matrix products on a (k, 3, 3) stack they cost ~100 ms)."""
    phi, theta, psi = (np.asarray(a, dtype=float) for a in angles)
    dphi, dtheta, dpsi = (np.asarray(a, dtype=float) for a in rates)
    aphi, atheta, apsi = (np.asarray(a, dtype=float) for a in accs)
    cx, sx, cy, sy, cz, sz = (np.cos(phi), np.sin(phi), np.cos(theta), np.sin(theta),
                              np.cos(psi), np.sin(psi))
    zero = np.zeros_like(phi)
    d = np.asarray(d, dtype=float)
    # R d, one rotation at a time: Rx, then Ry, then Rz
    x1 = d[0] + zero
    y1, z1 = cx * d[1] - sx * d[2], sx * d[1] + cx * d[2]
    x2, z2 = cy * x1 + sy * z1, -sy * x1 + cy * z1
    p = np.array([cz * x2 - sz * y1, sz * x2 + cz * y1, z2])
    e_z = np.array([zero, zero, zero + 1.0])
    e_y = np.array([-sz, cz, zero])                       # Rz e_y
    e_x = np.array([cz * cy, sz * cy, -sy])               # Rz Ry e_x
    w_zy = dpsi * e_z + dtheta * e_y                      # the angular velocity of Rz Ry
    w = w_zy + dphi * e_x
    dw = (apsi * e_z + atheta * e_y + dtheta * np.cross(dpsi * e_z, e_y, axis=0)
          + aphi * e_x + dphi * np.cross(w_zy, e_x, axis=0))
    v = np.cross(w, p, axis=0)
    a = np.cross(dw, p, axis=0) + np.cross(w, v, axis=0)
    return p, v, a


class RigidMotion:
    """The element's six Bowman coordinates from its measured point's motion (module docs).

    pieces: {0|1|2: Piece} translations of the point (Bowman x, y, z) and {"yaw"|"pitch"|
    "roll": Piece} angle changes; position0: the mass centre at t = 0 (Bowman, m); euler0: its
    yaw, pitch, roll at t = 0 (rad); offset: the measured point from the mass centre, body
    axes (m)."""

    def __init__(self, moves: dict, turns: dict, position0, euler0, offset, where: str):
        self.moves, self.turns = moves, turns
        self.euler0 = np.asarray(euler0, dtype=float)
        self.d = -np.asarray(offset, dtype=float)          # r_cm - r_p in body axes
        r0d = _rotated([np.array([self.euler0[2 - k]]) for k in range(3)],
                       [np.zeros(1)] * 3, [np.zeros(1)] * 3, self.d)[0][:, 0]
        self.p0 = np.asarray(position0, dtype=float) - r0d
        pieces = list(moves.values()) + list(turns.values())
        self.t_start = max([p.t_start for p in pieces], default=-math.inf)
        self.t_end = min([p.t_end for p in pieces], default=math.inf)
        self.where = where
        # the last three time arrays evaluated and their values (threads share a motion that
        # measured_motion kept): a sweep's cases sample the same knots, check their steps in
        # between, and ask for the targets at t = 0
        self._sampled = Kept(3)

    def evaluate(self, times) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]:
        t = np.atleast_1d(np.asarray(times, dtype=float))
        return self._sampled.get(t.tobytes(), lambda: self._evaluate(t))

    def _evaluate(self, t: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]:
        if t.size and (t.min() < self.t_start - 1e-9 or t.max() > self.t_end + 1e-9):
            bad = t.max() if t.max() > self.t_end + 1e-9 else t.min()
            raise ForcingError(f"{self.where}: time {bad:.6g} s is outside the measured data "
                               f"[{self.t_start:.6g}, {self.t_end:.6g}] s (run time)")
        zero = np.zeros_like(t)
        ang, rate, acc = [], [], []
        for k, name in enumerate(("roll", "pitch", "yaw")):  # x, y, z axes
            piece = self.turns.get(name)
            q, qd, qa = piece.sample(t) if piece else (zero, zero, zero)
            ang.append(self.euler0[2 - k] + q)
            rate.append(qd)
            acc.append(qa)
        rd, drd, ddrd = _rotated(ang, rate, acc, self.d)     # R d and its rates, (3, k)
        out = {}
        for i, name in enumerate(("x", "y", "z")):
            piece = self.moves.get(i)
            q, qd, qa = piece.sample(t) if piece else (zero, zero, zero)
            out[name] = (self.p0[i] + q + rd[i], qd + drd[i], qa + ddrd[i])
        for k, name in enumerate(("roll", "pitch", "yaw")):
            out[name] = (ang[k], rate[k], acc[k])
        return out

    def prescriptions(self, text: str) -> dict[str, Prescription]:
        """{x, y, z, yaw, pitch, roll: Function} sharing one evaluation per time array."""
        out = {}
        for name in ("x", "y", "z", "yaw", "pitch", "roll"):
            def part(k, name=name):
                return lambda t: (self.evaluate(t)[name][k] if np.ndim(t)
                                  else float(self.evaluate(t)[name][k][0]))
            out[name] = Function(part(0), part(1), part(2), f"{name}: {text}")
        return out


MOTIONS = Kept(4)    # measured_motion's (motion, notes) by their inputs


def measured_motion(path: Path, columns: dict, *, axes: str, time_offset: float,
                    position0, euler0, offset, duration: float, timestep: float,
                    smoothing=None, where: str = "measured") -> tuple[RigidMotion, dict]:
    """Read `path` (channels per `columns`: {input: {column, unit}}), convert to Bowman axes,
    shift by time_offset (s) and build the RigidMotion; (motion, notes). ForcingError on bad
    input (see the module docstring); the data must cover [0, duration + timestep] s.

    The last 4 motions are kept (MOTIONS) by their inputs, the file's bytes among them, and
    handed out again with a copy of their notes: a sweep's or a calibration's cases build the
    same motion, and sampling it on the forcing's knots was most of a case's set-up
    (RigidMotion remembers its last three samplings)."""
    args = {"axes": axes, "time_offset": time_offset, "position0": position0,
            "euler0": euler0, "offset": offset, "duration": duration, "timestep": timestep,
            "smoothing": smoothing, "where": where}
    try:
        content = Path(path).read_bytes()
    except OSError:          # read_columns says what is wrong with the file
        return _measured_motion(path, columns, **args)
    arrays = ("position0", "euler0", "offset")
    key = inputs_key(str(path), hashlib.sha256(content).digest(), columns,
                     *(np.asarray(v, dtype=float) if k in arrays else v for k, v in args.items()))
    motion, notes = MOTIONS.get(key, lambda: _measured_motion(path, columns, **args))
    return motion, copy.deepcopy(notes)


def _measured_motion(path: Path, columns: dict, *, axes: str, time_offset: float,
                     position0, euler0, offset, duration: float, timestep: float,
                     smoothing=None, where: str = "measured") -> tuple[RigidMotion, dict]:
    """measured_motion, computed."""
    if not isinstance(columns, dict) or "t" not in columns:
        raise ForcingError(f"{where}.columns: a table with t and at least one motion input is "
                           f"required; allowed inputs: {', '.join(INPUTS)}")
    chans = [channel(k, v, f"{where}.columns") for k, v in columns.items()]
    if len(chans) < 2:
        raise ForcingError(f"{where}.columns: no motion input besides t; allowed: "
                           f"{', '.join(INPUTS[1:])}")
    for axis in "xyz":
        if axis in columns and f"a{axis}" in columns:
            raise ForcingError(f"{where}.columns: {axis} and a{axis} both given; an axis takes "
                               "its displacement or its acceleration, not both")
    _convert(axes, {}, {}, where)  # the axis convention checked before the file is read
    if smoothing is not None and smoothing != "gcv" and not (
            isinstance(smoothing, (int, float)) and not isinstance(smoothing, bool)
            and math.isfinite(smoothing) and smoothing >= 0):
        raise ForcingError(f"{where}.smoothing = {smoothing!r}: allowed are \"none\" "
                           "(interpolating spline), \"gcv\" or a penalty >= 0")
    data = read_columns(path, chans, where)
    tch = next(c for c in chans if c.key == "t")
    t = data["t"] - time_offset
    step = np.diff(t)
    bad = np.flatnonzero(step <= 0)
    if bad.size:
        k = int(bad[0])
        raw = data["t"] / tch.factor
        raise ForcingError(f"{path}: column {tch.column!r}: times must be strictly increasing; "
                           f"row {k + 3} ({raw[k + 1]:.6g} {tch.unit}) follows row {k + 2} "
                           f"({raw[k]:.6g} {tch.unit})")
    need = duration + timestep
    if t[0] > 1e-9 or t[-1] < need - 1e-9:
        raise ForcingError(
            f"{path}: column {tch.column!r} covers run time {t[0]:.6g} .. {t[-1]:.6g} s "
            f"(data time {data['t'][0]:.6g} .. {data['t'][-1]:.6g} s, time_offset "
            f"{time_offset:.6g} s); the run needs 0 .. {need:.6g} s: allowed time_offset is "
            f"{data['t'][0]:.6g} .. {data['t'][-1] - need:.6g} s, or a shorter duration")
    if step.min() < timestep * (1 - 1e-9):
        k = int(np.argmin(step))
        raise ForcingError(f"{path}: column {tch.column!r}: samples {step[k]:.3g} s apart (rows "
                           f"{k + 2}, {k + 3}), closer than the timestep ({timestep:.6g} s) can "
                           "follow; allowed spacing is >= the timestep")
    moves = {TRANSLATION[c.key][0]: (data[c.key], c.order) for c in chans if c.key in TRANSLATION}
    turns = {ROTATION[c.key]: (data[c.key], c.order) for c in chans if c.key in ROTATION}
    mv, tv = _convert(axes, {i: v for i, (v, _) in moves.items()},
                      {i: v for i, (v, _) in turns.items()}, where)
    moves = {i: Piece(t, mv[i], order, smoothing) for i, (_, order) in moves.items()}
    names = {0: "roll", 1: "pitch", 2: "yaw"}
    turns = {names[i]: Piece(t, tv[i], order, smoothing) for i, (_, order) in turns.items()}
    motion = RigidMotion(moves, turns, position0, euler0, offset, where)
    notes = {"file": str(path), "axes": axes, "time_offset_s": float(time_offset),
             "samples": int(t.size), "columns": {c.key: f"{c.column} [{c.unit}]" for c in chans}}
    return motion, notes
