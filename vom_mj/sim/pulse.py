"""Crash pulses: the vehicle's motion along one of its coordinates from a stated pulse shape or
a table of accelerations, as exact prescriptions (q, qdot, qacc) for vom_mj.sim.forcing.

The vehicle starts at rest at t = 0 (the frame moving with it before the crash is inertial, so
a vehicle that slows down by dv is the same crash as one at rest that gains -dv); a pulse is the
vehicle's acceleration a(t) along one coordinate, and its velocity and displacement are its
exact integrals from rest:

- `half_sine(dv, duration, start)`: a = (pi dv / 2 T) sin(pi (t - t0) / T) on [t0, t0 + T];
- `trapezoid(dv, duration, rise, start)`: a rises linearly over `rise`, holds, falls over `rise`,
  peak dv / (T - rise);
- `acceleration_table(t, a)`: a linear between knots (zero before the first and after the
  last), integrated exactly (piecewise polynomials).

Each returns a vom_mj.sim.prescription.Function whose q, qdot, qacc agree to rounding; units SI
(m/s, s, m/s^2; for an angle coordinate rad/s, rad/s^2).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.interpolate import PPoly

from .prescription import ForcingError, Function


def _positive(name: str, value: float) -> float:
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
        raise ForcingError(f"{name} = {value!r}: allowed range is > 0")
    return float(value)


def half_sine(dv: float, duration: float, start: float = 0.0) -> Function:
    """Half-sine pulse: velocity change dv (m/s, signed) over `duration` (s) from `start` (s,
    >= 0). Peak acceleration pi dv / (2 T) at the middle."""
    big_t = _positive("duration", duration)
    if not (math.isfinite(start) and start >= 0):
        raise ForcingError(f"start = {start!r}: allowed range is >= 0 s")
    w = math.pi / big_t
    amp = 0.5 * math.pi * dv / big_t

    def qacc(t):
        t = np.asarray(t, dtype=float)
        s = t - start
        return np.where((s > 0) & (s < big_t), amp * np.sin(w * np.clip(s, 0, big_t)), 0.0)

    def qdot(t):
        s = np.clip(np.asarray(t, dtype=float) - start, 0.0, big_t)
        v = 0.5 * dv * (1.0 - np.cos(w * s))
        return np.where(np.asarray(t) - start >= big_t, dv, v)

    def q(t):
        t = np.asarray(t, dtype=float)
        s = np.clip(t - start, 0.0, big_t)
        inside = 0.5 * dv * (s - np.sin(w * s) / w)
        after = 0.5 * dv * big_t + dv * np.maximum(t - start - big_t, 0.0)
        return np.where(t - start >= big_t, after, inside)

    return Function(q, qdot, qacc, f"half-sine pulse, delta-v {dv:.6g} over {big_t:.6g} s "
                                   f"from {start:.6g} s")


def _from_ppoly(acc: PPoly, description: str) -> Function:
    """q, qdot, qacc from a piecewise-polynomial acceleration (zero outside its breakpoints
    before, constant velocity after), integrated exactly from rest at its first breakpoint."""
    vel = acc.antiderivative(1)
    pos = acc.antiderivative(2)
    t0, t1 = float(acc.x[0]), float(acc.x[-1])
    v1, x1 = float(vel(t1)), float(pos(t1))

    def clip(t):
        return np.clip(np.asarray(t, dtype=float), t0, t1)

    def qacc(t):
        t = np.asarray(t, dtype=float)
        return np.where((t >= t0) & (t <= t1), acc(clip(t)), 0.0)

    def qdot(t):
        t = np.asarray(t, dtype=float)
        return np.where(t > t1, v1, np.where(t < t0, 0.0, vel(clip(t))))

    def q(t):
        t = np.asarray(t, dtype=float)
        return np.where(t > t1, x1 + v1 * (t - t1), np.where(t < t0, 0.0, pos(clip(t))))

    return Function(q, qdot, qacc, description)


def _linear(t: np.ndarray, a: np.ndarray) -> PPoly:
    """The PPoly of a piecewise-linear function through (t, a)."""
    slopes = np.diff(a) / np.diff(t)
    return PPoly(np.vstack([slopes, a[:-1]]), t)


def trapezoid(dv: float, duration: float, rise: float, start: float = 0.0) -> Function:
    """Trapezoidal pulse: velocity change dv (m/s) over `duration` (s), rising and falling
    linearly over `rise` (s, 0 < rise <= duration / 2) from `start` (s, >= 0); peak
    acceleration dv / (T - rise)."""
    big_t = _positive("duration", duration)
    rise = _positive("rise", rise)
    if rise > big_t / 2 * (1 + 1e-12):
        raise ForcingError(f"rise = {rise!r} s: allowed range is (0, duration / 2 = "
                           f"{big_t / 2:.6g} s]")
    if not (math.isfinite(start) and start >= 0):
        raise ForcingError(f"start = {start!r}: allowed range is >= 0 s")
    peak = dv / (big_t - rise)
    knots = [start, start + rise, start + big_t - rise, start + big_t]
    values = [0.0, peak, peak, 0.0]
    if rise >= big_t / 2 * (1 - 1e-12):  # a triangle
        knots, values = [start, start + rise, start + big_t], [0.0, peak, 0.0]
    return _from_ppoly(_linear(np.array(knots), np.array(values)),
                       f"trapezoidal pulse, delta-v {dv:.6g} over {big_t:.6g} s "
                       f"(rise {rise:.6g} s) from {start:.6g} s")


def acceleration_table(t, a, where: str = "pulse") -> Function:
    """A pulse from a table of accelerations (SI), linear between knots; before the first knot
    the vehicle is at rest, after the last it moves at the velocity reached. The first knot
    must be >= 0 (the vehicle is at rest at t = 0) and the knots increasing."""
    t = np.asarray(t, dtype=float)
    a = np.asarray(a, dtype=float)
    if t.ndim != 1 or t.size < 2 or a.shape != t.shape:
        raise ForcingError(f"{where}: t and a must be lists of the same length >= 2 "
                           f"(got {t.size} and {a.size})")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(a))):
        raise ForcingError(f"{where}: t and a must be finite")
    if np.any(np.diff(t) <= 0):
        k = int(np.argmax(np.diff(t) <= 0))
        raise ForcingError(f"{where}.t: times must increase (t[{k}] = {t[k]:.6g} s, "
                           f"t[{k + 1}] = {t[k + 1]:.6g} s)")
    if t[0] < 0:
        raise ForcingError(f"{where}.t[0] = {t[0]:.6g} s: a pulse starts at t >= 0 (the vehicle "
                           "is at rest at t = 0)")
    return _from_ppoly(_linear(t, a), f"tabulated pulse of {t.size} knots")
