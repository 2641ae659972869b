"""ISO/TS 18571 (vom_mj.validate.rating) against the reference implementation,
objective-rating-metrics 1.3 in .venv-peer, sub-score by sub-score, and against what the
standard says of identical, shifted and offset signals."""

from __future__ import annotations

import math

import numpy as np
import peer_rating
import pytest

from vom_mj.validate import nbdl, rating

RATE = rating.RATE_HZ


def _pulse(t, start, width, peak=1.0):
    s = np.clip((t - start) / width, 0.0, 1.0)
    return peak * np.sin(np.pi * s) ** 2


def _synthetic_pairs():
    t = np.arange(0.0, 0.2, 1 / RATE)
    ref = _pulse(t, 0.02, 0.12)
    rng = np.random.default_rng(18571)
    return {
        "late, larger, wavy": (ref, _pulse(t, 0.03, 0.12, 1.1) + 0.02 * np.sin(300 * t)),
        "early, smaller": (ref, _pulse(t, 0.012, 0.1, 0.8)),
        "noisy copy": (ref, ref + 0.03 * rng.standard_normal(len(t))),
        "damped oscillations": (np.exp(-t / 0.05) * np.sin(2 * np.pi * 15 * t),
                                0.7 * np.exp(-t / 0.08) * np.sin(2 * np.pi * 12 * t + 0.3)),
        "far off": (ref, -0.5 * ref + 0.4),
    }


def _nbdl_pairs():
    out = {}
    for case, channel, edge in (("12g", "head_roty_deg", "lo"), ("12g", "head_roty_deg", "hi"),
                                ("8g", "head_ax_g", "lo"), ("12g", "head_alphay_rad_s2", "hi"),
                                ("8g", "head_z_mm", "hi")):
        data = nbdl.load(case)
        t = data["t_ms"] * 1e-3
        lo, hi = nbdl.INTERVAL
        _, mean = rating.resample(t, data[channel], lo, hi)
        _, band = rating.resample(t, data[f"{channel}_{edge}"], lo, hi)
        out[f"NBDL {case} {channel}: {edge} band edge vs mean"] = (mean, band)
    return out


PAIRS = {**_synthetic_pairs(), **_nbdl_pairs()}
SCORES = ("corridor", "phase", "magnitude", "slope", "overall")


@pytest.fixture(scope="module")
def reference():
    if not peer_rating.available():
        pytest.skip("no .venv-peer with objective-rating-metrics (make test creates it)")
    return dict(zip(PAIRS, peer_rating.reference_scores(list(PAIRS.values()))))


@pytest.mark.parametrize("name", list(PAIRS))
def test_every_score_matches_the_reference_implementation(name, reference):
    ref, cmp = PAIRS[name]
    ours = rating.rate(ref, cmp)
    theirs = reference[name]
    assert abs(ours.shift) == theirs["shift"], name     # the reference keeps |n_eps| only
    for key in SCORES:
        assert getattr(ours, key) == pytest.approx(theirs[key], abs=1e-4), (name, key)


def test_the_pairs_exercise_every_score():
    """The parity pairs are not all perfect or all zero: each score takes inner values."""
    ratings = [rating.rate(*pair) for pair in PAIRS.values()]
    for key in ("corridor", "phase", "magnitude", "slope"):
        values = [getattr(r, key) for r in ratings]
        assert any(0.05 < v < 0.95 for v in values), (key, values)
    assert any(r.shift > 0 for r in ratings) and any(r.shift < 0 for r in ratings)


def test_a_signal_rated_against_itself_scores_one():
    for ref, _ in PAIRS.values():
        r = rating.rate(ref, ref.copy())
        assert (r.corridor, r.phase, r.magnitude, r.slope, r.overall) == (1, 1, 1, 1, 1)
        assert r.shift == 0 and r.grade == "excellent"


@pytest.mark.parametrize("delay", [50, -120, 300])
def test_a_shifted_copy_loses_phase_score_as_the_standard_says(delay):
    """E_P = (eps_p N - |n|) / (eps_p N): linear in the shift, 0 at 20 % of the interval."""
    t = np.arange(0.0, 0.3, 1 / RATE)
    n = len(t)
    ref = _pulse(t, 0.08, 0.1)
    cmp = _pulse(t, 0.08 + delay / RATE, 0.1)
    r = rating.rate(ref, cmp)
    assert r.shift == delay
    assert r.shift_s == pytest.approx(delay / RATE)
    limit = 0.2 * n
    assert r.phase == pytest.approx((limit - abs(delay)) / limit, abs=1e-12)
    assert r.phase < 1
    # the shifted copy of the same shape is matched exactly once aligned
    assert r.magnitude == pytest.approx(1.0, abs=1e-9)
    assert r.slope == pytest.approx(1.0, abs=1e-9)


def test_a_shift_beyond_a_fifth_of_the_interval_scores_zero():
    n = 2001
    assert rating.phase_score(n, int(0.2 * n) + 1) == 0
    assert rating.phase_score(n, 0) == 1
    assert rating.phase_score(n, -40) == pytest.approx(1 - 40 / (0.2 * n))


def test_corridor_zones():
    ref = np.linspace(0.0, 1.0, 101)       # max |ref| = 1: inner 0.05, outer 0.5
    assert rating.corridor_score(ref, ref + 0.049) == 1.0
    assert rating.corridor_score(ref, ref + 0.51) == 0.0
    mid = rating.corridor_score(ref, ref + 0.275)
    assert mid == pytest.approx(((0.5 - 0.275) / 0.45) ** 2)


def test_grades_and_weights():
    assert [rating.grade(v) for v in (0.95, 0.94, 0.81, 0.6, 0.58)] == \
        ["excellent", "good", "good", "fair", "poor"]
    t = np.arange(0.0, 0.1, 1 / RATE)
    r = rating.rate(_pulse(t, 0.0, 0.1), _pulse(t, 0.005, 0.09, 0.9))
    assert r.overall == pytest.approx(0.4 * r.corridor + 0.2 * (r.phase + r.magnitude + r.slope))


def test_dtw_path_is_a_warping_path_inside_its_band():
    x = np.sin(np.linspace(0, 6, 400))
    y = np.sin(np.linspace(0, 6, 400) ** 1.1 / 6 ** 0.1)
    i, j = rating.dtw_path(x, y, 0.1)
    assert (i[0], j[0]) == (0, 0) and (i[-1], j[-1]) == (399, 399)
    steps = np.column_stack([np.diff(i), np.diff(j)])
    assert set(map(tuple, steps)) <= {(1, 0), (0, 1), (1, 1)}
    assert np.max(np.abs(i - j)) <= np.ceil(0.1 * 400) - 1


def _phase_shift_every_shift(ref, cmp, eps_p=rating.ISO18571.eps_p):
    """The standard's search written plainly: np.corrcoef at every shift, first best kept."""
    def corr(a, b):
        with np.errstate(divide="ignore", invalid="ignore"):
            return float(np.corrcoef(a, b)[0][-1])

    n = len(cmp)
    best, shift = corr(ref, cmp), 0
    for k in range(1, int(math.floor(n * round(eps_p, 2)) + 1)):
        for s, (a, b) in ((k, (ref[:-k], cmp[k:])), (-k, (ref[k:], cmp[:-k]))):
            r = corr(a, b)
            if r > best:
                best, shift = r, s
    return shift, best


def _dtw_full_matrix(x, y, window=0.1):
    """DTW on the whole n x n matrix (inf outside the band), backtracked as dtw_path says."""
    n = len(x)
    w = max(math.ceil(window * n) - 1, 0)
    d = np.full((n + 1, n + 1), np.inf)
    d[0, 0] = 0.0
    for i in range(1, n + 1):
        for j in range(max(1, i - w), min(n, i + w) + 1):
            d[i, j] = (x[i - 1] - y[j - 1]) ** 2 + min(d[i - 1, j], d[i, j - 1], d[i - 1, j - 1])
    i = j = n
    path = [(i - 1, j - 1)]
    while i > 1 or j > 1:
        c = (d[i - 1, j] if i > 1 else np.inf, d[i, j - 1] if j > 1 else np.inf,
             d[i - 1, j - 1] if i > 1 and j > 1 else np.inf)
        pick = min(range(3), key=lambda q: (c[q], q))
        i, j = (i - 1, j) if pick == 0 else (i, j - 1) if pick == 1 else (i - 1, j - 1)
        path.append((i - 1, j - 1))
    idx = np.array(path[::-1])
    return idx[:, 0], idx[:, 1]


def test_phase_shift_and_dtw_are_the_plain_searches():
    """phase_shift (estimates, then np.corrcoef near the best) and dtw_path (by anti-diagonal)
    give the answers of the plain searches: every shift by np.corrcoef, the whole DTW matrix;
    on smooth, noisy, offset, quantised (ties) and constant signals."""
    rng = np.random.default_rng(5)
    for n in (3, 12, 60, 250):
        t = np.linspace(0.0, 1.0, n)
        for kind in range(5):
            x = np.sin(7 * t + rng.uniform()) + 0.05 * rng.standard_normal(n) + rng.uniform(-40, 40)
            y = np.sin(7 * t * rng.uniform(0.8, 1.2) + 0.3) + 0.05 * rng.standard_normal(n)
            if kind == 1:
                y = np.round(x, 1)
            elif kind == 2:
                y = np.full(n, 2.0)
            elif kind == 3:
                x, y = np.round(x), np.round(y)
            elif kind == 4:                          # exact ties at every even shift
                x = y = np.arange(n) % 2.0
            got, want = rating.phase_shift(x, y), _phase_shift_every_shift(x, y)
            assert got[0] == want[0] and (got[1] == want[1] or (got[1] != got[1]
                                                                and want[1] != want[1]))
            for window in (0.1, 0.3):
                for a, b in zip(rating.dtw_path(x, y, window), _dtw_full_matrix(x, y, window)):
                    np.testing.assert_array_equal(a, b)


def test_resampling_rules():
    t = np.arange(0.0, 0.3001, 5e-4)
    grid, y = rating.resample(t, 2 * t, 0.05, 0.25)
    assert len(grid) == 2001 and grid[1] - grid[0] == pytest.approx(1e-4)
    assert np.allclose(y, 2 * grid)
    with pytest.raises(ValueError, match="not inside"):
        rating.resample(t, t, 0.05, 0.31)
    with pytest.raises(ValueError, match="equal length"):
        rating.rate(np.ones(30), np.ones(31))
    with pytest.raises(ValueError, match="zero everywhere"):
        rating.rate(np.zeros(30), np.ones(30))
