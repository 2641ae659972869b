"""The surrogate responses the excitations are made of (surrogates of the HSRI 3-D outputs that
survive only as figures): the vehicle's haversine pulse (`_haversine`), the closed-form
response of a damped oscillator to it (`_pulse_response`), the §10.5 car yaw (`car_yaw`), a
second-order system integrated from rest with restarts at its input's breakpoints
(`_segments`), and the memo of the last evaluation they share (`_remember_last`).

Pure functions of time (numbers or arrays); nothing here knows a scenario or a model.
"""

from __future__ import annotations

import itertools
import math

import numpy as np

from ...occupant.kept import Kept, inputs_key
from .values import ScenarioError


def _remember_last(fn):
    """fn(t) (a number or an array of times) remembering its last argument and result: the
    forcing asks for q, qdot, qacc of several coordinates, each through the same surrogate
    response, at the same time or on the same grid of stage times."""
    cache = [None]  # (key, times, result), replaced whole so threads never see half of one

    def call(t):
        if np.ndim(t) == 0:
            key, times = float(t), None
        else:
            times = np.array(t, dtype=float)
            key = times.shape
        hit = cache[0]
        if hit is not None and hit[0] == key and (times is None or np.array_equal(hit[1], times)):
            return hit[2]
        out = fn(key if times is None else times)
        cache[0] = (key, times, out)
        return out

    return call


def _segments(rhs, breaks, horizon):
    """Integrate y'' = rhs(t, y, y') from rest on [0, horizon] (DOP853, rtol 1e-12) with
    restarts at the input's breakpoints; returns (q, qdot, qacc) callables of t (arrays ok).
    rhs takes numbers, or arrays of equal shape (numpy expressions: the stage-time grid of a
    forcing table is evaluated in one call)."""
    from scipy.integrate import solve_ivp

    edges = [0.0] + sorted(b for b in breaks if 0.0 < b < horizon) + [horizon]
    sols = []
    y0 = [0.0, 0.0]
    for a, b in itertools.pairwise(edges):
        s = solve_ivp(lambda t, y: [y[1], float(rhs(t, y[0], y[1]))], (a, b), y0,
                      method="DOP853", rtol=1e-12, atol=1e-14, dense_output=True)
        if not s.success:
            raise ScenarioError(f"excitation: integrating the surrogate failed ({s.message})")
        sols.append(s.sol)
        y0 = s.y[:, -1]
    starts = np.array(edges[:-1])

    @_remember_last
    def state(t):
        """(y, y', y'') at t."""
        flat = np.atleast_1d(t)
        seg = np.clip(np.searchsorted(starts, flat, side="right") - 1, 0, len(sols) - 1)
        out = np.empty((3, flat.size))
        for k in np.unique(seg):
            mask = seg == k
            out[:2, mask] = sols[k](flat[mask])
        out[2] = rhs(flat, out[0], out[1])
        return out[:, 0] if np.ndim(t) == 0 else out

    return (lambda t: state(t)[0]), (lambda t: state(t)[1]), (lambda t: state(t)[2])


def _pulse_response(w: float, zeta: float, dv: float, T: float):
    """u'' + 2 zeta w u' + w^2 u = -a(t) from rest, a the haversine pulse of `_haversine`
    ((dv/T)(1 - cos 2 pi t/T) for t < T, then 0), in closed form; returns (u, u', u'')
    callables of t (arrays ok; u'' from the equation), and u alone for an array of times.

    The pulse part is the particular response to the constant and the cosine plus the free
    response e^(At) x_h(0) that starts it from rest; after T the free response from x(T).
    e^(At) = e^(mu t) (cosh(delta t) I + sinh(delta t)/delta (A - mu I)), mu = -zeta w,
    delta^2 = w^2 (zeta^2 - 1), in the form of each regime (zeta < 1, = 1, > 1), all
    well-conditioned near zeta = 1. (It equals the DOP853 solution of the same equation at
    rtol 1e-12 to ~5e-12 relative; tests/test_scenario.py checks it against `_segments`.)"""
    k = 2 * math.pi / T
    c = dv / T
    u_c = -c / (w * w)                          # response to the constant -c
    amp = c / complex(w * w - k * k, 2 * zeta * w * k)  # to +c cos kt: Re(amp e^{ikt})
    p_cos, p_sin = amp.real, -amp.imag
    d2 = w * w * (zeta * zeta - 1.0)
    mu = -zeta * w

    def free(tau, x0, v0, rate=True):
        """e^(A tau) (x0, v0), A = [[0, 1], [-w^2, -2 zeta w]] (rate False: its first row)."""
        if d2 < 0:
            beta = math.sqrt(-d2)
            e = np.exp(mu * tau)
            ch, sh = e * np.cos(beta * tau), e * np.sin(beta * tau) / beta
        elif d2 > 0:
            delta = math.sqrt(d2)
            ep, em = np.exp((mu + delta) * tau), np.exp((mu - delta) * tau)
            ch, sh = (ep + em) / 2, (ep - em) / (2 * delta)
        else:
            e = np.exp(mu * tau)
            ch, sh = e, e * tau
        # A - mu I = [[zeta w, 1], [-w^2, -zeta w]]
        x = ch * x0 + sh * (zeta * w * x0 + v0)
        return (x, ch * v0 + sh * (-w * w * x0 - zeta * w * v0)) if rate else (x, None)

    x_p0, v_p0 = u_c + p_cos, k * p_sin          # the particular response at t = 0

    def during(t, rate=True):
        x, v = free(t, -x_p0, -v_p0, rate)
        ck, sk = np.cos(k * t), np.sin(k * t)
        u = u_c + p_cos * ck + p_sin * sk + x
        return (u, -k * p_cos * sk + k * p_sin * ck + v) if rate else (u, None)

    x_T, v_T = (float(a) for a in during(T))
    acc, _, _ = _haversine(dv, T)

    @_remember_last
    def state(t):
        """(u, u', u'') at t."""
        flat = np.atleast_1d(np.asarray(t, dtype=float))
        out = np.empty((3, flat.size))
        inside = flat < T
        out[:2, inside] = during(flat[inside])
        out[:2, ~inside] = free(flat[~inside] - T, x_T, v_T)
        out[2] = -2 * zeta * w * out[1] - w * w * out[0] - acc(flat)
        return out[:, 0] if np.ndim(t) == 0 else out

    def displacement(t):
        """u alone at an array of times (the same numbers as state's first row)."""
        t = np.asarray(t, dtype=float)
        out = np.empty(t.shape)
        inside = t < T
        out[inside] = during(t[inside], rate=False)[0]
        out[~inside] = free(t[~inside] - T, x_T, v_T, rate=False)[0]
        return out

    return ((lambda t: state(t)[0]), (lambda t: state(t)[1]), (lambda t: state(t)[2]),
            displacement)


def grid_extreme(f, horizon: float, points: int = 20001, every: int = 10) -> tuple[float, float]:
    """(t, f(t)) at the sample of largest |f| on np.linspace(0, horizon, points): the same
    sample as evaluating f on the whole grid, from every `every`-th sample and the fine samples
    beside the coarse grid's three largest local maxima of |f| (f: an array function of t).
    Within one lobe of |f| (unimodal) the fine maximum lies within `every` samples of the best
    coarse one, so this differs from the whole grid only where lobes tie within the coarse
    sampling's error (it then gives one of them) or a spike is narrower than `every` samples;
    it evaluates ~12x fewer samples (a side sweep sets up one a case)."""
    grid = np.linspace(0.0, horizon, points)
    coarse = np.abs(f(grid[::every]))
    inner = np.flatnonzero((coarse[1:-1] >= coarse[:-2]) & (coarse[1:-1] >= coarse[2:])) + 1
    ends = [k for k in (0, coarse.size - 1) if coarse.size]
    candidates = np.concatenate([inner, ends]).astype(int)
    best = candidates[np.argsort(-coarse[candidates], kind="stable")[:3]]
    windows = np.unique(np.concatenate(
        [np.arange(max(0, k * every - every), min(points, k * every + every + 1)) for k in best]))
    values = f(grid[windows])
    j = int(np.argmax(np.abs(values)))
    return float(grid[windows[j]]), float(values[j])


def _haversine(dv: float, T: float):
    """Vehicle y acceleration (dv/T)(1 - cos 2 pi t/T) on [0, T], its velocity change and
    displacement (from 0), as callables (arrays ok)."""
    k = 2 * math.pi / T

    def acc(t):
        t = np.asarray(t, dtype=float)
        return np.where(t < T, dv / T * (1 - np.cos(k * np.minimum(t, T))), 0.0)

    def vel(t):
        t = np.asarray(t, dtype=float)
        s = np.minimum(t, T)
        return dv / T * (s - np.sin(k * s) / k)

    def pos(t):
        t = np.asarray(t, dtype=float)
        s = np.minimum(t, T)
        inside = dv / T * (s * s / 2 - (1 - np.cos(k * s)) / k ** 2)
        return inside + np.where(t > T, dv * (t - T), 0.0)

    return acc, vel, pos


def car_yaw(acc1: float, t_r: float, acc2: float):
    """The §10.5 vehicle yaw: acceleration acc1 on [0, t_r], then acc2 until the yaw rate is 0
    (t_max), then at rest. Returns (psi, psidot, psiddot) callables and t_max."""
    rate_r = acc1 * t_r
    t_max = t_r + (-rate_r / acc2 if acc2 < 0 else math.inf)
    psi_r = 0.5 * acc1 * t_r * t_r

    def parts(t):
        t = np.asarray(t, dtype=float)
        s = np.minimum(t, t_max) - t_r
        p1 = 0.5 * acc1 * np.minimum(t, t_r) ** 2
        p2 = psi_r + rate_r * s + 0.5 * acc2 * s * s
        return t, np.where(t <= t_r, p1, p2)

    def psi(t):
        return parts(t)[1]

    def rate(t):
        t = np.asarray(t, dtype=float)
        return np.where(t <= t_r, acc1 * t, np.where(t < t_max, rate_r + acc2 * (t - t_r), 0.0))

    def accel(t):
        t = np.asarray(t, dtype=float)
        return np.where(t < t_r, acc1, np.where(t < t_max, acc2, 0.0))

    return psi, rate, accel, t_max


BELT_LAGS = Kept(16)     # belt_lag's integrations by their numbers


def belt_lag(acc1: float, t_r: float, acc2: float, w: float, zeta: float, horizon: float):
    """The §10.5 torso yaw lagging the car yaw (car_yaw(acc1, t_r, acc2)) through a belt:
    psi'' = w^2 (psi_car - psi) + 2 zeta w (psi_car' - psi') from rest, integrated by
    _segments on [0, horizon] s with restarts at the car's breaks; returns the torso's (q, q',
    q'') callables and the car's (psi, psi', psi'', t_max). The last 16 are kept by their
    numbers (the callables are pure functions of t): every case of a sweep over the occupant
    integrates the same one (~14 ms)."""
    def make():
        car = car_yaw(acc1, t_r, acc2)
        psi_c, rate_c, _, t_max = car
        torso = _segments(lambda t, y, yd: w * w * (psi_c(t) - y)
                          + 2 * zeta * w * (rate_c(t) - yd), [t_r, t_max], horizon)
        return torso, car

    numbers = (acc1, t_r, acc2, w, zeta, horizon)
    return BELT_LAGS.get(inputs_key(*(float(v) for v in numbers)), make)
