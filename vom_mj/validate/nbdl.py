"""The NBDL frontal validation: the volunteers' data, the channels compared (one table,
`CHANNELS`), the model's channels from a run, their peaks and ISO/TS 18571 ratings.

Axes and signs, converted in one place (`CHANNELS`' sign column, applied by `model_channels`):
the data are in the NBDL laboratory axes (x forward, y to the subject's left, z up; flexion,
chin toward the chest, positive about +y); the model reports Bowman's (x forward, y right,
z down; flexion is negative pitch). So lab x = Bowman x, lab z = -Bowman z, lab rotation and
angular velocity/acceleration about +y = minus Bowman's pitch, pitch rate (beta) and its rate.
Units: the data's (deg, g = 9.80665 m/s^2, rad/s, rad/s^2, mm); the model's SI times `scale`.

Time base: the data's time zero is not the pulse start (the T1 pulse begins near 51 ms); a
scenario that drives the occupant by the NBDL T1 motion starts at data time `time_offset`
(read from the scenario, `time_offset`), so data time = model time + offset.

Derived data channels (the source has no such column; stated in every report):
- head angular velocity: the mean is the time derivative of the mean head rotation (exact: a
  derivative of a point-wise mean is the mean of the derivatives); the band edges are the
  derivatives of the rotation's band edges, an approximation (a band of derivatives is not the
  derivative of a band);
- head displacement relative to T1: head minus T1 (both relative to the sled, so the sled's
  travel cancels); the band is the head's band minus the T1 mean (T1 is the model's input).

Evaluation interval (ISO/TS 18571 leaves it to the user): INTERVAL, data time 50-250 ms, from
the pulse onset past both cases' largest head flexion; cut to the model's end if it is shorter.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from importlib import resources

import numpy as np

from . import rating

G0 = 9.80665
DEG = 180.0 / math.pi
CASES = {"8g": "nbdl-8g", "12g": "nbdl-12g"}     # case -> scenario name
INTERVAL = (0.050, 0.250)                        # s, data time


@dataclass(frozen=True)
class Channel:
    """One compared channel: its data column, the model channel (Bowman, SI), the sign that
    turns the model's axes into the data's and the scale of SI to the data's unit."""

    name: str
    label: str
    unit: str
    data: str        # column of `load(case)` (with _lo, _hi)
    model: str       # key of `model_channels`
    sign: float
    scale: float


CHANNELS = (
    Channel("head_rotation", "head rotation (flexion +)", "deg", "head_roty_deg",
            "head_pitch_rad", -1.0, DEG),
    Channel("head_ax", "head CG acceleration x", "g", "head_ax_g", "head_ax_m_s2", 1.0, 1 / G0),
    Channel("head_az", "head CG acceleration z (up +)", "g", "head_az_g", "head_az_m_s2", -1.0,
            1 / G0),
    Channel("head_omega", "head angular velocity (flexion +)", "rad/s", "head_omegay_rad_s",
            "head_beta_rad_s", -1.0, 1.0),
    Channel("head_alpha", "head angular acceleration (flexion +)", "rad/s^2",
            "head_alphay_rad_s2", "head_beta_dot_rad_s2", -1.0, 1.0),
    Channel("head_x_t1", "head CG x relative to T1", "mm", "head_x_t1_mm", "head_x_t1_m", 1.0,
            1e3),
    Channel("head_z_t1", "head CG z relative to T1 (up +)", "mm", "head_z_t1_mm", "head_z_t1_m",
            -1.0, 1e3),
)
BY_NAME = {c.name: c for c in CHANNELS}


# ---------------------------------------------------------------------------------------------
# The data

def load(case: str) -> dict[str, np.ndarray]:
    """The columns of one case's file (t_ms and every channel with _lo and _hi) and the derived
    channels (head_omegay_rad_s; head_x_t1_mm, head_z_t1_mm), each with its band."""
    if case not in CASES:
        raise ValueError(f"NBDL case {case!r}: allowed are {', '.join(CASES)}")
    name = f"nbdl-{case}-frontal-mean.csv"
    with resources.files(__package__).joinpath("data", name).open("r", encoding="utf-8") as fh:
        table = np.genfromtxt(fh, delimiter=",", names=True)
    out = {key: np.asarray(table[key], dtype=float) for key in table.dtype.names}
    t = out["t_ms"] * 1e-3
    for suffix in ("", "_lo", "_hi"):
        out[f"head_omegay_rad_s{suffix}"] = np.gradient(out[f"head_roty_deg{suffix}"] / DEG, t)
        for axis in ("x", "z"):
            out[f"head_{axis}_t1_mm{suffix}"] = out[f"head_{axis}_mm{suffix}"] - out[f"t1_{axis}_mm"]
    return out


def band(data: dict, channel: Channel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(mean, lower edge, upper edge) of a channel (edges ordered point-wise)."""
    mean, a, b = (data[channel.data + s] for s in ("", "_lo", "_hi"))
    return mean, np.minimum(a, b), np.maximum(a, b)


# ---------------------------------------------------------------------------------------------
# The model's channels from a run

def model_channels(rec) -> dict[str, np.ndarray]:
    """The model's channels in Bowman's conventions, SI, at every recorded step, from a run's
    Record (vom_mj.report.record): time; head pitch change; the standard channels of
    vom_mj.report.channels (SAE J211 filtered: head mass-centre acceleration in laboratory
    axes, CFC 1000; head angular velocity about j, CFC 60; angular acceleration about j,
    CFC 1000); head mass centre relative to the N-T point (T1), change from its start."""
    import mujoco

    from ..report import channels as std

    m, traj = rec.sim.m, rec.traj
    chans = std.standard_channels(std.raw_kinematics(rec.sim, traj))
    d = mujoco.MjData(m)
    head = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "head_com")
    nt = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "nt")
    c = np.diag([1.0, -1.0, -1.0])           # MuJoCo world -> Bowman inertial
    rel = np.zeros((len(traj.time), 3))
    for i in range(len(traj.time)):
        d.qpos[:] = traj.qpos[i]
        mujoco.mj_kinematics(m, d)
        rel[i] = c @ (d.site_xpos[head] - d.site_xpos[nt])
    pitch = np.asarray(rec.res["euler"])[:, -1, 1]
    return {
        "time": np.asarray(traj.time, dtype=float),
        "head_pitch_rad": pitch - pitch[0],
        "head_ax_m_s2": chans["head_acc_lab_x_g"].values * G0,
        "head_az_m_s2": chans["head_acc_lab_z_g"].values * G0,
        "head_beta_rad_s": chans["head_av_y_rad_s"].values,
        "head_beta_dot_rad_s2": chans["head_aa_y_rad_s2"].values,
        "head_x_t1_m": rel[:, 0] - rel[0, 0],
        "head_z_t1_m": rel[:, 2] - rel[0, 2],
    }


def in_data_axes(model: dict, channel: Channel) -> np.ndarray:
    """A model channel in the data's axes, signs and unit (the one conversion)."""
    return channel.sign * channel.scale * np.asarray(model[channel.model], dtype=float)


def time_offset(scn) -> float:
    """The data time at the model's time zero (s), from the scenario: its top-level
    `time_offset` or its excitation's (a value with a time unit), or an attribute of that
    name on the scenario; 0 when the scenario states none."""
    for holder in (getattr(scn, "doc", {}) or {}, (getattr(scn, "doc", {}) or {}).get("excitation", {})):
        if isinstance(holder, dict) and "time_offset" in holder:
            from ..crash.scenario.values import _number

            return _number(f"{scn.where}: time_offset", holder["time_offset"], "s")
    value = getattr(scn, "time_offset", None)
    return float(value) if value is not None else 0.0


# ---------------------------------------------------------------------------------------------
# Peaks and ratings

@dataclass(frozen=True)
class Peak:
    value: float
    time: float      # s, data time


def peak(t: np.ndarray, y: np.ndarray, t_start: float, t_end: float, sign: float = 0.0) -> Peak:
    """The largest |y| on [t_start, t_end] (of the given sign when sign != 0)."""
    mask = (t >= t_start - 1e-12) & (t <= t_end + 1e-12)
    tt, yy = t[mask], y[mask]
    score = yy * sign if sign else np.abs(yy)
    k = int(np.argmax(score))
    return Peak(float(yy[k]), float(tt[k]))


@dataclass(frozen=True)
class ChannelResult:
    """One channel of one case: the rating, the peaks (model, mean, band edges' peaks)."""

    case: str
    channel: Channel
    rating: rating.Rating
    model_peak: Peak
    mean_peak: Peak
    band_peak: tuple[float, float]     # (lower, upper): the band edges' peaks of that sign
    interval: tuple[float, float]

    @property
    def peak_in_band(self) -> bool:
        lo, hi = self.band_peak
        return lo <= self.model_peak.value <= hi

    @property
    def peak_error(self) -> float:
        """(model - mean) / mean of the peak values: < 0 when the model's peak is smaller."""
        return (self.model_peak.value - self.mean_peak.value) / self.mean_peak.value

    @property
    def peak_dt(self) -> float:
        return self.model_peak.time - self.mean_peak.time

    def row(self) -> dict:
        r = self.rating
        return {
            "case": self.case, "channel": self.channel.name, "label": self.channel.label,
            "unit": self.channel.unit,
            "corridor": r.corridor, "phase": r.phase, "magnitude": r.magnitude,
            "slope": r.slope, "overall": r.overall, "grade": r.grade, "shift_ms": r.shift_s * 1e3,
            "model_peak": self.model_peak.value, "model_peak_ms": self.model_peak.time * 1e3,
            "mean_peak": self.mean_peak.value, "mean_peak_ms": self.mean_peak.time * 1e3,
            "band_peak_lo": self.band_peak[0], "band_peak_hi": self.band_peak[1],
            "peak_in_band": self.peak_in_band, "peak_error_pct": 100 * self.peak_error,
            "peak_dt_ms": self.peak_dt * 1e3,
            "interval_ms": f"{self.interval[0] * 1e3:.0f}-{self.interval[1] * 1e3:.0f}",
        }


def compare(case: str, data: dict, t_model: np.ndarray, model: dict,
            interval: tuple[float, float] = INTERVAL, channels=None) -> list[ChannelResult]:
    """Every channel of one case (`channels`, default CHANNELS): `t_model` is the model's time
    on the data's base (model time plus the offset), `model` its channels (model_channels).
    The interval is cut to the span both cover; ValueError when they do not overlap by 20 ms."""
    t_data = data["t_ms"] * 1e-3
    lo = max(interval[0], t_data[0], t_model[0])
    hi = min(interval[1], t_data[-1], t_model[-1])
    if hi - lo < 0.02:
        raise ValueError(f"NBDL {case}: the model's run (data time {t_model[0] * 1e3:.4g}-"
                         f"{t_model[-1] * 1e3:.4g} ms) does not cover the evaluation interval "
                         f"{interval[0] * 1e3:.4g}-{interval[1] * 1e3:.4g} ms")
    out = []
    for ch in CHANNELS if channels is None else channels:
        mean, low, high = band(data, ch)
        y = in_data_axes(model, ch)
        r = rating.rate_signals(t_data, mean, t_model, y, lo, hi)
        mp = peak(t_data, mean, lo, hi)
        sign = math.copysign(1.0, mp.value)
        edges = sorted((peak(t_data, low, lo, hi, sign).value, peak(t_data, high, lo, hi, sign).value))
        out.append(ChannelResult(case, ch, r, peak(t_model, y, lo, hi, sign), mp,
                                 (edges[0], edges[1]), (lo, hi)))
    return out


# ---------------------------------------------------------------------------------------------
# The numbers to reach (12 g, not fitted)

TARGETS = (
    "head rotation rating >= 0.9",
    "every channel's rating >= 0.7",
    "mean rating over the channels >= 0.8",
    "head rotation peak inside the band and within 10 ms of the mean's",
    "head angular velocity peak inside the band",
    "every peak within 10 % of the mean's",
)


def check_targets(results: list[ChannelResult]) -> list[dict]:
    """Each target (TARGETS) against one case's results: met, and what the model gets."""
    by = {r.channel.name: r for r in results}
    rot, omega = by["head_rotation"], by["head_omega"]
    ratings = [r.rating.overall for r in results]
    worst = min(results, key=lambda r: r.rating.overall)
    far = max(results, key=lambda r: abs(r.peak_error))
    return [
        {"target": TARGETS[0], "met": rot.rating.overall >= 0.9,
         "got": f"{rot.rating.overall:.3f}"},
        {"target": TARGETS[1], "met": min(ratings) >= 0.7,
         "got": f"lowest {worst.rating.overall:.3f} ({worst.channel.name}); "
                f"{sum(v < 0.7 for v in ratings)} of {len(ratings)} below"},
        {"target": TARGETS[2], "met": float(np.mean(ratings)) >= 0.8,
         "got": f"{float(np.mean(ratings)):.3f}"},
        {"target": TARGETS[3], "met": rot.peak_in_band and abs(rot.peak_dt) <= 0.010,
         "got": f"{rot.model_peak.value:.4g} {rot.channel.unit} at "
                f"{rot.model_peak.time * 1e3:.1f} ms (band {rot.band_peak[0]:.4g} to "
                f"{rot.band_peak[1]:.4g}; {rot.peak_dt * 1e3:+.1f} ms)"},
        {"target": TARGETS[4], "met": omega.peak_in_band,
         "got": f"{omega.model_peak.value:.4g} {omega.channel.unit} (band "
                f"{omega.band_peak[0]:.4g} to {omega.band_peak[1]:.4g})"},
        {"target": TARGETS[5], "met": all(abs(r.peak_error) <= 0.10 for r in results),
         "got": f"largest {100 * far.peak_error:+.0f} % ({far.channel.name}); "
                f"{sum(abs(r.peak_error) > 0.10 for r in results)} of {len(results)} outside"},
    ]
