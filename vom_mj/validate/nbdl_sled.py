"""The NBDL frontal validation of the restrained torso (issue 12, item 7): the seated, harnessed
occupant driven by the sled's pulse alone (scenarios nbdl-8g-sled, nbdl-12g-sled: excitation
kind "vehicle", pulse shape "measured"), its T1 and head channels against the volunteers.

Channels (`CHANNELS`): the T1 motion relative to the sled (`T1_CHANNELS`) and the head channels
of vom_mj.validate.nbdl.CHANNELS, with the same one conversion of axes and signs (the data's
NBDL laboratory axes: x forward, z up, flexion positive about +y; Bowman's: x forward, z down,
flexion negative pitch):
- T1 x, z relative to the sled (mm): the model's N-T point (site `nt`, the point the forced-T1
  scenarios force: vom_mj.crash.scenario.excitations, point = "nt") in the vehicle frame, change
  from the run's start; lab z = -Bowman z. The data's t1_x_mm is relative to the sled (data
  README), its t1_z_mm the double integral of t1_az (the sled does not move vertically, so it is
  relative to the sled too).
- T1 rotation (deg, flexion +): minus the change of the chest's Bowman pitch (the data's
  t1_roty, in radians in these files, shown in degrees; the ISO/TS 18571 rating does not depend
  on the unit).
Head channels as vom_mj.validate.nbdl (head accelerations inertial, in laboratory axes; head
relative to T1 = the site `nt`).

Time base as nbdl.py: data time = model time + the scenario's time offset, here the measured
pulse's `time_offset` ([excitation.pulse]). Ratings: vom_mj.validate.rating (ISO/TS 18571) on
nbdl.INTERVAL (data time 50-250 ms).
"""

from __future__ import annotations

from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np

from . import nbdl

CASES = {"8g": "nbdl-8g-sled", "12g": "nbdl-12g-sled"}    # case -> scenario name
DEG = nbdl.DEG

T1_CHANNELS = (
    nbdl.Channel("t1_x", "T1 x relative to the sled", "mm", "t1_x_mm", "t1_x_m", 1.0, 1e3),
    nbdl.Channel("t1_z", "T1 z relative to the sled (up +)", "mm", "t1_z_mm", "t1_z_m", -1.0,
                 1e3),
    nbdl.Channel("t1_rotation", "T1 rotation (flexion +)", "deg", "t1_roty_deg",
                 "t1_pitch_rad", -1.0, DEG),
)
CHANNELS = T1_CHANNELS + nbdl.CHANNELS
T1_NAMES = tuple(c.name for c in T1_CHANNELS)

TARGETS = (
    "every T1 channel's rating >= 0.7 (the issue's goal)",
    "mean T1 rating >= 0.8",
    "T1 x peak within 10 % of the mean's",
    "T1 rotation peak inside the band",
    "head rotation rating >= 0.9",
)


def load(case: str) -> dict[str, np.ndarray]:
    """nbdl.load(case) and the T1 rotation in degrees (t1_roty_deg with its band)."""
    data = nbdl.load(case)
    for suffix in ("", "_lo", "_hi"):
        data[f"t1_roty_deg{suffix}"] = data[f"t1_roty{suffix}"] * DEG
    return data


# ---------------------------------------------------------------------------------------------
# The model's channels

def body_euler(sim, traj, body: str) -> np.ndarray:
    """Bowman yaw, pitch, roll (rad) of a body at every step (kinematics' z-y-x angles of its
    A matrix, as vom_mj.validate.calibrate.head_euler), shape (steps, 3)."""
    import mujoco
    from scipy.spatial.transform import Rotation

    m = sim.m
    d = mujoco.MjData(m)
    b = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, body)
    c = np.diag([1.0, -1.0, -1.0])
    mats = np.empty((len(traj.time), 3, 3))
    for k in range(len(traj.time)):
        d.qpos[:] = traj.qpos[k]
        mujoco.mj_kinematics(m, d)
        mats[k] = c @ d.xmat[b].reshape(3, 3) @ c
    return Rotation.from_matrix(mats).as_euler("ZYX")


def t1_relative(sim, traj) -> np.ndarray:
    """The N-T point (site `nt`) in the vehicle frame (Bowman axes, m) at every step: C R_v'
    (x_nt - x_v), R_v and x_v the vehicle body's orientation and position."""
    import mujoco

    m = sim.m
    d = mujoco.MjData(m)
    nt = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "nt")
    vb = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "vehicle")
    c = np.diag([1.0, -1.0, -1.0])
    out = np.empty((len(traj.time), 3))
    for k in range(len(traj.time)):
        d.qpos[:] = traj.qpos[k]
        mujoco.mj_kinematics(m, d)
        out[k] = c @ (d.xmat[vb].reshape(3, 3).T @ (d.site_xpos[nt] - d.xpos[vb]))
    return out


def model_channels(sim, traj) -> dict[str, np.ndarray]:
    """The head channels of nbdl.model_channels (from a lean record: the head's Euler angles)
    and the T1 channels (Bowman, SI): t1_x_m, t1_z_m (N-T in the vehicle frame, change from the
    start), t1_pitch_rad (change of the chest's Bowman pitch)."""
    head = body_euler(sim, traj, "head")
    rec = SimpleNamespace(sim=sim, traj=traj, res={"euler": head[:, None, :]})
    out = nbdl.model_channels(rec)
    rel = t1_relative(sim, traj)
    chest = body_euler(sim, traj, "element1")[:, 1]
    out["t1_x_m"] = rel[:, 0] - rel[0, 0]
    out["t1_z_m"] = rel[:, 2] - rel[0, 2]
    out["t1_pitch_rad"] = chest - chest[0]
    return out


def time_offset(scn) -> float:
    """The data time of the run's t = 0 (s): [excitation.pulse] time_offset (0 if none)."""
    from ..crash.scenario.values import _number

    pulse = ((getattr(scn, "doc", {}) or {}).get("excitation", {}) or {}).get("pulse", {})
    if isinstance(pulse, dict) and "time_offset" in pulse:
        return _number(f"{scn.where}: excitation.pulse.time_offset", pulse["time_offset"], "s")
    return 0.0


@dataclass
class SledRun:
    """One case's run on the data's time base: time (s, data time), the model's channels
    (model_channels), the offset (s), the scenario file, the belts' peak tensions (N)."""

    case: str
    scenario: str
    time: np.ndarray
    model: dict
    offset: float
    where: str = ""
    belts: dict | None = None
    vehicle: str = ""


def run_case(case: str, sets=(), echo=None, belts: bool = False) -> SledRun:
    """Run the case's scenario (CASES) with `sets` and take its channels; belts: also the
    belts' peak tensions."""
    from ..crash import scenario as crash
    from ..sim import simulate as simulate_stage

    echo = echo or (lambda text: None)
    name = CASES[case]
    scn = crash.load(name, list(sets))
    echo(f"{name}: simulating {scn.duration * 1e3:.4g} ms")
    prep = crash.prepare(scn)
    traj, _ = crash.simulate(prep, progress=False)
    simulate_stage.check_prescription(prep.forcing, prep.sim.m, traj, where=scn.where)
    model = model_channels(prep.sim, traj)
    offset = time_offset(scn)
    peaks = None
    if belts:
        hist = prep.sim.belt_history(traj)
        peaks = {k: float(np.max(v["tension"])) for k, v in hist.items()}
    return SledRun(case, name, model["time"] + offset, model, offset, scn.where, peaks,
                   prep.sim.vehicle.where)


# ---------------------------------------------------------------------------------------------
# Ratings and targets

def compare(case: str, data: dict, t_model: np.ndarray, model: dict,
            channels=CHANNELS, interval=nbdl.INTERVAL) -> list[nbdl.ChannelResult]:
    """Every channel of `channels` of one case, as nbdl.compare: t_model on the data's time
    base, model its channels (Bowman, SI; converted by nbdl.in_data_axes); the interval cut to
    the span both cover; ValueError when they overlap by less than 20 ms."""
    return nbdl.compare(case, data, t_model, model, interval, channels)


def check_targets(results: list[nbdl.ChannelResult]) -> list[dict]:
    """Each of TARGETS against one case's results: met, and what the model gets."""
    by = {r.channel.name: r for r in results}
    t1 = [by[n] for n in T1_NAMES]
    worst = min(t1, key=lambda r: r.rating.overall)
    mean_t1 = float(np.mean([r.rating.overall for r in t1]))
    x, rot, head = by["t1_x"], by["t1_rotation"], by["head_rotation"]
    return [
        {"target": TARGETS[0], "met": worst.rating.overall >= 0.7,
         "got": f"lowest {worst.rating.overall:.3f} ({worst.channel.name}); "
                f"{sum(r.rating.overall < 0.7 for r in t1)} of {len(t1)} below"},
        {"target": TARGETS[1], "met": mean_t1 >= 0.8, "got": f"{mean_t1:.3f}"},
        {"target": TARGETS[2], "met": abs(x.peak_error) <= 0.10,
         "got": f"{x.model_peak.value:.4g} mm at {x.model_peak.time * 1e3:.1f} ms against "
                f"{x.mean_peak.value:.4g} ({100 * x.peak_error:+.0f} %)"},
        {"target": TARGETS[3], "met": rot.peak_in_band,
         "got": f"{rot.model_peak.value:.4g} deg (band {rot.band_peak[0]:.4g} to "
                f"{rot.band_peak[1]:.4g})"},
        {"target": TARGETS[4], "met": head.rating.overall >= 0.9,
         "got": f"{head.rating.overall:.3f}"},
    ]


def case_results(case: str, sets=()) -> list[nbdl.ChannelResult]:
    """Run one case with `sets` and rate every channel."""
    run = run_case(case, sets)
    return compare(case, load(case), run.time, run.model)
