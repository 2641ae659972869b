"""ISO/TS 18571 objective rating of a model signal (comparison, CAE) against a measured one
(reference, test): the corridor, phase, magnitude and slope scores and their weighted sum.

The standard's parameters are `ISO18571` (a `Parameters`):

- sampling: both signals on one time base at 10 kHz over the same evaluation interval
  [t_start, t_end] (`resample`; the interval is the user's, stated with each rating);
- corridor score Z: inner corridor half width a_0 = 0.05 and outer b_0 = 0.5 of the
  reference's largest absolute value; a point inside the inner corridor scores 1, outside the
  outer 0, between ((outer - |diff|) / (outer - inner))^k_z with k_z = 2; Z is the mean;
- phase score E_P: the comparison signal is shifted left and right by up to eps_p = 20 % of
  the interval's N samples (the curves overlapping on at least 80 %); the shift n_eps of the
  largest Pearson correlation wins (left tried before right at each step, a later shift only
  when strictly better, so the smallest shift wins a tie); E_P = 1 at n_eps = 0, 0 at
  |n_eps| >= eps_p N, else ((eps_p N - |n_eps|) / (eps_p N))^k_p with k_p = 1;
- magnitude score E_M, on the shifted curves aligned by dynamic time warping (squared
  difference as the local cost; steps (1,0), (0,1), (1,1) of weight 1, no normalisation; a
  Sakoe-Chiba band of 10 % of the samples): e_mag = ||c_w - r_w||_1 / ||r_w||_1 and
  E_M = ((eps_m - e_mag) / eps_m)^k_m, 0 beyond eps_m = 0.5, k_m = 1;
- slope score E_S, on the shifted curves: central-difference derivatives averaged over 9
  points (1, 3, 5, 7 at the ends); e_slope = ||c' - r'||_1 / ||r'||_1, E_S = (eps_s - e_slope)
  / eps_s, 0 beyond eps_s = 2;
- overall R = 0.4 Z + 0.2 E_P + 0.2 E_M + 0.2 E_S; grades: excellent R > 0.94, good > 0.80,
  fair > 0.58, poor otherwise.

Held to the reference implementation, objective-rating-metrics 1.3 (VSI TU Graz), sub-score
by sub-score (tests/test_rating.py): its DTW (dtwalign's `dtw_low` with that step pattern and
band, backtracking by the first smallest of (i-1, j), (i, j-1), (i-1, j-1)) is reproduced here
exactly, computed by anti-diagonals on the band only.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

RATE_HZ = 10_000.0     # ISO/TS 18571's sampling rate


@dataclass(frozen=True)
class Parameters:
    """The rating's parameters (ISO18571 holds the standard's)."""

    a_0: float = 0.05          # inner corridor half width, fraction of max |reference|
    b_0: float = 0.5           # outer corridor half width
    k_z: float = 2.0           # corridor regression exponent
    eps_p: float = 0.2         # largest time shift, fraction of the interval's samples
    k_p: float = 1.0
    eps_m: float = 0.5         # largest magnitude error
    k_m: float = 1.0
    eps_s: float = 2.0         # largest slope error
    k_s: float = 1.0
    dtw_window: float = 0.1    # Sakoe-Chiba band, fraction of the samples
    w_z: float = 0.4
    w_p: float = 0.2
    w_m: float = 0.2
    w_s: float = 0.2
    rate_hz: float = RATE_HZ


ISO18571 = Parameters()

GRADES = ((0.94, "excellent"), (0.80, "good"), (0.58, "fair"))


def grade(overall: float) -> str:
    """ISO/TS 18571's grade of an overall rating."""
    for bound, name in GRADES:
        if overall > bound:
            return name
    return "poor"


@dataclass(frozen=True)
class Rating:
    """One channel's rating: the four scores, the overall, the phase shift found."""

    corridor: float
    phase: float
    magnitude: float
    slope: float
    overall: float
    shift: int          # samples; > 0: the comparison lags (moved earlier to match)
    shift_s: float      # the same in seconds

    @property
    def grade(self) -> str:
        return grade(self.overall)

    def as_dict(self) -> dict:
        return {**asdict(self), "grade": self.grade}


# ---------------------------------------------------------------------------------------------
# Sampling

def resample(t: np.ndarray, y: np.ndarray, t_start: float, t_end: float,
             rate_hz: float = RATE_HZ) -> tuple[np.ndarray, np.ndarray]:
    """(time, values) of a signal linearly interpolated at `rate_hz` on [t_start, t_end]
    (seconds); ValueError when the interval is not inside the signal's time span."""
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    if t.ndim != 1 or t.shape != y.shape or len(t) < 2:
        raise ValueError("a signal needs matching 1-D time and value arrays of 2 or more samples")
    if not np.all(np.diff(t) > 0):
        raise ValueError("the time base must increase")
    if not np.all(np.isfinite(y)):
        raise ValueError("the signal has values that are not finite")
    tol = 1e-9 * max(1.0, abs(t_end))
    if not (t_end > t_start >= t[0] - tol and t_end <= t[-1] + tol):
        raise ValueError(f"evaluation interval [{t_start:.6g}, {t_end:.6g}] s is not inside the "
                         f"signal's [{t[0]:.6g}, {t[-1]:.6g}] s")
    n = int(round((t_end - t_start) * rate_hz)) + 1  # noqa: RUF046 (numpy scalars on numpy 1.x)
    grid = t_start + np.arange(n) / rate_hz
    return grid, np.interp(grid, t, y)


# ---------------------------------------------------------------------------------------------
# The four scores

def corridor_score(ref: np.ndarray, cmp: np.ndarray, p: Parameters = ISO18571) -> float:
    """Z: the mean over the samples of the corridor fit."""
    t_norm = float(np.max(np.abs(ref)))
    if t_norm == 0:
        raise ValueError("the reference signal is zero everywhere: no corridor to rate against")
    inner, outer = p.a_0 * t_norm, p.b_0 * t_norm
    diff = np.abs(ref - cmp)
    c = ((outer - diff) / (outer - inner)) ** p.k_z
    c[diff < inner] = 1.0
    c[diff > outer] = 0.0
    return float(np.sum(c) / len(diff))


def _corr(a: np.ndarray, b: np.ndarray) -> float:
    with np.errstate(divide="ignore", invalid="ignore"):
        return float(np.corrcoef(a, b)[0][-1])


def phase_shift(ref: np.ndarray, cmp: np.ndarray, p: Parameters = ISO18571) -> tuple[int, float]:
    """(n_eps, rho): the shift of the comparison (in samples, > 0 when it must move earlier,
    i.e. it lags) with the largest correlation within eps_p N, and that correlation; ties go
    to the first in the order 0, 1, -1, 2, -2, ...

    Every shift's correlation is first estimated at once from prefix sums and one
    cross-correlation (means removed first); np.corrcoef then decides among the shifts within
    1e-8 of the best estimate (and any whose estimate is not finite), in that order, so the
    answer is that of trying every shift with np.corrcoef (~0.1 s a channel): the estimates
    err far below that margin."""
    n = len(cmp)
    steps = int(math.floor(n * round(p.eps_p, 2)) + 1)
    order = [0] + [s for k in range(1, steps) for s in (k, -k)]
    a = np.asarray(ref, dtype=float) - np.mean(ref)
    b = np.asarray(cmp, dtype=float) - np.mean(cmp)
    with np.errstate(divide="ignore", invalid="ignore"):
        estimate = _shift_correlations(a, b, np.array(order))
    finite = np.isfinite(estimate)
    best, shift = _corr(ref, cmp), 0
    if math.isnan(best):        # NaN at no shift: no shift is better, as the loop found
        return shift, best
    top = estimate[finite].max() if np.any(finite) else -math.inf
    # the shifts near the best estimate, and those whose estimate failed (asked exactly)
    near = set(np.array(order)[~finite | (estimate >= top - 1e-8)].tolist())
    for s in order[1:]:
        if s in near:
            r = _corr(*_shifted(ref, cmp, s))
            if r > best:
                best, shift = r, s
    return shift, best


def _shift_correlations(a: np.ndarray, b: np.ndarray, shifts: np.ndarray) -> np.ndarray:
    """Pearson correlation of the overlaps _shifted(a, b, s) for every shift s, from raw
    moments: prefix sums of a, a^2, b, b^2 and the cross-correlation of a and b."""
    n = len(a)
    pa, pa2 = np.concatenate([[0.0], np.cumsum(a)]), np.concatenate([[0.0], np.cumsum(a * a)])
    pb, pb2 = np.concatenate([[0.0], np.cumsum(b)]), np.concatenate([[0.0], np.cumsum(b * b)])
    xc = np.correlate(b, a, mode="full")      # xc[n - 1 + s] = sum_i a[i] b[i + s]
    k = np.abs(shifts)
    m = n - k
    # s > 0: a[:n-k] with b[k:]; s < 0: a[k:] with b[:n-k]
    a_lo, a_hi = np.where(shifts >= 0, 0, k), np.where(shifts >= 0, n - k, n)
    b_lo, b_hi = np.where(shifts >= 0, k, 0), np.where(shifts >= 0, n, n - k)
    sa, sa2 = pa[a_hi] - pa[a_lo], pa2[a_hi] - pa2[a_lo]
    sb, sb2 = pb[b_hi] - pb[b_lo], pb2[b_hi] - pb2[b_lo]
    sab = xc[n - 1 + shifts]
    cov = sab - sa * sb / m
    return cov / np.sqrt((sa2 - sa * sa / m) * (sb2 - sb * sb / m))


def _shifted(ref: np.ndarray, cmp: np.ndarray, shift: int) -> tuple[np.ndarray, np.ndarray]:
    """(reference, comparison) overlapping after the phase shift."""
    if shift > 0:
        return ref[:-shift], cmp[shift:]
    if shift < 0:
        return ref[-shift:], cmp[:shift]
    return ref, cmp


def phase_score(n: int, shift: int, p: Parameters = ISO18571) -> float:
    """E_P of a shift of `shift` samples in an interval of n samples."""
    limit = n * round(p.eps_p, 2)
    if shift == 0:
        return 1.0
    if abs(shift) >= limit:
        return 0.0
    return float(((limit - abs(shift)) / limit) ** p.k_p)


def dtw_path(x: np.ndarray, y: np.ndarray, window: float = 0.1) -> tuple[np.ndarray, np.ndarray]:
    """Indices (i, j) of the dynamic-time-warping path of x against y (equal lengths n):
    local cost (x_i - y_j)^2, D[i, j] = cost + min(D[i-1, j], D[i, j-1], D[i-1, j-1]) inside the
    Sakoe-Chiba band |i - j| <= ceil(window n) - 1, backtracked from (n-1, n-1) taking the first
    smallest of those three (dtwalign's order)."""
    n = len(x)
    if len(y) != n:
        raise ValueError("DTW here aligns signals of equal length")
    w = max(math.ceil(window * n) - 1, 0)
    # D by anti-diagonal: A[d + 2, k + w + 1] = D[i, j] with d = i + j, k = j - i, so that
    # D[i-1, j], D[i, j-1], D[i-1, j-1] of a whole anti-diagonal are three slices of the two
    # rows before it (one pass of ~2n slice operations instead of per-cell index arrays; the
    # same sums and minima, so the same numbers). Cells outside the band or of the other
    # parity, two guard rows and two guard columns hold inf.
    cost = np.full((2 * n + 1, 2 * w + 3), np.inf)
    ii = np.arange(n)[:, None]
    kk = np.arange(-w, w + 1)[None, :]
    jj = ii + kk
    inside = (jj >= 0) & (jj < n)
    i_in, j_in = np.broadcast_to(ii, jj.shape)[inside], jj[inside]
    k_in = np.broadcast_to(kk, jj.shape)[inside]
    cost[i_in + j_in + 2, k_in + w + 1] = (x[i_in] - y[j_in]) ** 2
    a = np.full_like(cost, np.inf)
    a[2] = cost[2]                                   # D[0, 0]: the only cell with d = 0
    for r in range(3, 2 * n + 1):
        a[r, 1:-1] = cost[r, 1:-1] + np.minimum(np.minimum(a[r - 1, 2:], a[r - 1, :-2]),
                                                a[r - 2, 1:-1])
    if not np.isfinite(a[2 * n, w + 1]):
        raise ValueError("no alignment path found")

    def at(i: int, j: int) -> float:
        if i < 0 or j < 0 or abs(j - i) > w:
            return math.inf
        return a[i + j + 2, j - i + w + 1]

    i = j = n - 1
    path = [(i, j)]
    while i or j:
        cands = (at(i - 1, j), at(i, j - 1), at(i - 1, j - 1))
        if all(c == math.inf for c in cands):
            break
        pick = min(range(3), key=lambda q: (cands[q], q))
        i, j = (i - 1, j) if pick == 0 else (i, j - 1) if pick == 1 else (i - 1, j - 1)
        path.append((i, j))
    idx = np.array(path[::-1])
    return idx[:, 0], idx[:, 1]


def magnitude_score(ref_s: np.ndarray, cmp_s: np.ndarray, p: Parameters = ISO18571) -> float:
    """E_M of the shifted curves, aligned by DTW."""
    i, j = dtw_path(cmp_s, ref_s, p.dtw_window)
    cw, rw = cmp_s[i], ref_s[j]
    e_mag = float(np.sum(np.abs(cw - rw)) / np.sum(np.abs(rw)))
    if e_mag == 0:
        return 1.0
    if e_mag > p.eps_m:
        return 0.0
    return float(((p.eps_m - e_mag) / p.eps_m) ** p.k_m)


def smoothed_slope(y: np.ndarray, dt: float) -> np.ndarray:
    """Central-difference derivative averaged over 9 samples (1, 3, 5, 7 at either end)."""
    d0 = np.gradient(y, dt)
    d = np.zeros(len(d0))
    for idx, nr in enumerate((1, 3, 5, 7)):
        d[idx] = 1 / nr * np.sum(d0[0:nr])
        d[-idx - 1] = 1 / nr * np.sum(d0[-nr:])
    d[4:-4] = np.convolve(d0, np.ones(9) / 9, mode="valid")
    return d


def slope_score(ref_s: np.ndarray, cmp_s: np.ndarray, p: Parameters = ISO18571) -> float:
    """E_S of the shifted curves."""
    dt = 1.0 / p.rate_hz
    rd, cd = smoothed_slope(ref_s, dt), smoothed_slope(cmp_s, dt)
    e_slope = float(np.sum(np.abs(cd - rd)) / np.sum(np.abs(rd)))
    if e_slope <= 0:
        return 1.0
    if e_slope >= p.eps_s:
        return 0.0
    return float(((p.eps_s - e_slope) / p.eps_s) ** p.k_s)


# ---------------------------------------------------------------------------------------------
# The rating

def rate(reference, comparison, p: Parameters = ISO18571) -> Rating:
    """The rating of `comparison` against `reference`: two arrays on one time base at
    p.rate_hz over the evaluation interval (use `rate_signals` to resample)."""
    ref = np.asarray(reference, dtype=float)
    cmp = np.asarray(comparison, dtype=float)
    if ref.ndim != 1 or ref.shape != cmp.shape:
        raise ValueError(f"the signals must be 1-D and of equal length ({ref.shape} and "
                         f"{cmp.shape})")
    if len(ref) < 20:
        raise ValueError("an evaluation interval of fewer than 20 samples")
    if not (np.all(np.isfinite(ref)) and np.all(np.isfinite(cmp))):
        raise ValueError("a signal has values that are not finite")
    weights = p.w_z + p.w_p + p.w_m + p.w_s
    if abs(weights - 1.0) > 1e-12:
        raise ValueError(f"the weights sum to {weights}, not 1")
    z = corridor_score(ref, cmp, p)
    shift, _ = phase_shift(ref, cmp, p)
    e_p = phase_score(len(ref), shift, p)
    ref_s, cmp_s = _shifted(ref, cmp, shift)
    e_m = magnitude_score(ref_s, cmp_s, p)
    e_s = slope_score(ref_s, cmp_s, p)
    overall = p.w_z * z + p.w_p * e_p + p.w_m * e_m + p.w_s * e_s
    return Rating(z, e_p, e_m, e_s, overall, shift, shift / p.rate_hz)


def rate_signals(t_ref, ref, t_cmp, cmp, t_start: float, t_end: float,
                 p: Parameters = ISO18571) -> Rating:
    """Rate two signals on their own time bases (seconds): both are resampled at p.rate_hz on
    the evaluation interval [t_start, t_end], which must lie inside both."""
    _, r = resample(t_ref, ref, t_start, t_end, p.rate_hz)
    _, c = resample(t_cmp, cmp, t_start, t_end, p.rate_hz)
    return rate(r, c, p)
