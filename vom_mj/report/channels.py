"""Standard crash-test channels of a run, SAE J211 filtered, and the injury criteria from them.

Axes and signs (SAE J211/1 occupant conventions, which are Bowman's, SPEC §2): laboratory axes
x forward, y to the occupant's right, z down (Bowman's inertial frame); head axes and T1
(chest) axes are the body's i forward, j right, k down along the body (kinematics.bowman_axes);
angular quantities right-handed about those axes. Upper-neck loads are the force and moment
that the neck applies to the head, reduced to N-H and in head axes: Fx positive forward, Fz
positive in **tension** (the neck pulls the head toward itself, +k), My positive in **flexion**
(the neck's moment on a flexed head turns it back: +j); this is J211's "load on the upper
part from the lower" rule.

How each is computed, at every integration step, from the recorded state (mj_forward with the
run's laws and forcing, then mj_rnePostConstraint):
- head mass-centre linear acceleration a = d2r/dt2 (kinematic: gravity not included; an
  accelerometer would read a - g), in head axes and in laboratory axes;
- head angular velocity w and angular acceleration alpha (MuJoCo's, analytic), head axes;
- upper-neck loads by Newton-Euler on the head, whose only other load is gravity:
  F = m (a - g); M_NH = I alpha + w x I w - (r_NH - r_cg) x F (I about the mass centre);
  tests check F and M against MuJoCo's cfrc_int of the head body;
- T1: acceleration (kinematic) of the N-T point on the chest and the chest's angular velocity,
  in chest (element 1) axes.

Filter classes (filters.cfc_filter; pyisomme encodes none of these, it only filters by the
class a code names): head acceleration CFC 1000, neck forces CFC 1000, neck moments CFC 600,
T1 (thoracic spine) acceleration CFC 180: SAE J211/1's table. Head and T1 angular velocity
CFC 60: J211's table has no angular-rate row; CFC 60 is what NHTSA's BrIC procedure uses for
angular rate sensors. Head angular acceleration CFC 1000 (as the AA channels pyisomme's Euro
NCAP reports read). Criteria refilter from the unfiltered channels where their rule says so:
Nij from Fz and My at CFC 600 (FMVSS 208 S6.6), NIC from head and T1 x accelerations at CFC 180.
Resultants are taken after filtering the components (J211).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from ..laws import kinematics as kin
from . import criteria as crit
from .filters import CLASS_LETTER, cfc_filter, sampling_interval

G0 = crit.G0


@dataclass
class Channel:
    """One filtered standard channel: values in `unit`, its CFC (Hz), ISO-MME code (None: no
    standard code) and what it is."""

    values: np.ndarray
    unit: str
    cfc: float
    code: str | None
    description: str


# (name, raw key, component, unit, scale SI -> unit, CFC, ISO-MME code prefix, description)
_SPECS = [
    ("head_acc", "head_acc", "g", 1 / G0, 1000, "11HEAD000000AC",
     "head mass-centre linear acceleration, head axes"),
    ("head_acc_lab", "head_acc_lab", "g", 1 / G0, 1000, None,
     "head mass-centre linear acceleration, laboratory axes"),
    ("head_av", "head_av", "rad/s", 1.0, 60, "11HEAD000000AV", "head angular velocity, head axes"),
    ("head_aa", "head_aa", "rad/s^2", 1.0, 1000, "11HEAD000000AA",
     "head angular acceleration, head axes"),
    ("neck_upper_f", "neck_force", "N", 1.0, 1000, "11NECKUP0000FO",
     "upper-neck force at N-H on the head, head axes (Fz tension positive)"),
    ("neck_upper_m", "neck_moment", "N*m", 1.0, 600, "11NECKUP0000MO",
     "upper-neck moment at N-H on the head, head axes (My flexion positive)"),
    ("t1_acc", "t1_acc", "g", 1 / G0, 180, "11THSP010000AC",
     "T1 (N-T point) linear acceleration, chest axes"),
    ("t1_av", "t1_av", "rad/s", 1.0, 60, "11THSP010000AV", "chest angular velocity, chest axes"),
]
_RESULTANTS = ("head_acc", "head_acc_lab", "head_av", "head_aa", "t1_acc")
_UNIT_TAG = {"g": "g", "rad/s": "rad_s", "rad/s^2": "rad_s2", "N": "N", "N*m": "Nm"}


# ---------------------------------------------------------------------------------------------
# Kinematics at every step (SI)

def upper_neck_loads(mass: float, inertia: np.ndarray, rot: np.ndarray, w: np.ndarray,
                     com: np.ndarray, nh: np.ndarray,
                     acc: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Neck force on the head and its moment about N-H (MuJoCo world components, N and N m)
    by Newton-Euler, at every row: the head's mass and principal inertia (3,), its inertial
    frame `rot` (k, 3, 3: ximat), angular velocity `w` (k, 3: cvel), mass centre `com` (k, 3),
    N-H's world position `nh` (k, 3) and its spatial acceleration `acc` (k, 6:
    mj_objectAcceleration at the mass centre, angular then linear, less gravity)."""
    def inertia_times(v):    # R diag(I) R^T v, row by row
        return np.einsum("kij,kj->ki", rot, inertia * np.einsum("kji,kj->ki", rot, v))

    force = mass * acc[:, 3:]
    m_cg = inertia_times(acc[:, :3]) + np.cross(w, inertia_times(w))
    return force, m_cg - np.cross(nh - com, force)


def raw_kinematics(sim, traj) -> dict[str, np.ndarray]:
    """Unfiltered channels at every recorded step, SI, J211 axes: time; head_acc, head_acc_lab,
    head_av, head_aa, neck_force, neck_moment, t1_acc, t1_av, each (steps, 3). MuJoCo's
    accelerations and velocities are read row by row; the algebra runs on all rows at once."""
    m, d = sim.m, sim.d
    head = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "head")
    chest = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "element1")
    nh_site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "nh_site")
    nt_site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "nt")
    g = np.asarray(m.opt.gravity, dtype=float)
    k = len(traj.time)
    rows = {key: np.zeros((k,) + shape) for key, shape in (
        ("head_xmat", (9,)), ("chest_xmat", (9,)), ("head_ximat", (9,)), ("head_w", (3,)),
        ("head_com", (3,)), ("nh", (3,)), ("head_acc", (6,)), ("head_vel", (6,)),
        ("nt_acc", (6,)), ("chest_vel", (6,)))}
    saved = (d.qpos.copy(), d.qvel.copy(), d.act.copy(), d.time)
    try:
        with sim.installed():
            for s in range(k):
                sim.set_state(traj.qpos[s], traj.qvel[s], traj.act[s], traj.time[s])
                mujoco.mj_forward(m, d)
                mujoco.mj_rnePostConstraint(m, d)
                rows["head_xmat"][s], rows["chest_xmat"][s] = d.xmat[head], d.xmat[chest]
                rows["head_ximat"][s], rows["head_w"][s] = d.ximat[head], d.cvel[head, :3]
                rows["head_com"][s], rows["nh"][s] = d.xipos[head], d.site_xpos[nh_site]
                for obj, oid, key, fn in (
                        (mujoco.mjtObj.mjOBJ_BODY, head, "head_acc", mujoco.mj_objectAcceleration),
                        (mujoco.mjtObj.mjOBJ_BODY, head, "head_vel", mujoco.mj_objectVelocity),
                        (mujoco.mjtObj.mjOBJ_SITE, nt_site, "nt_acc", mujoco.mj_objectAcceleration),
                        (mujoco.mjtObj.mjOBJ_BODY, chest, "chest_vel", mujoco.mj_objectVelocity)):
                    fn(m, d, obj, oid, rows[key][s], 0)
    finally:
        sim.set_state(*saved)

    def axes(xmat):           # kinematics.bowman_axes of every row: (R C)^T
        return np.swapaxes(xmat.reshape(-1, 3, 3) @ kin.C, -1, -2)

    def along(a, v):          # a @ v row by row
        return np.einsum("kij,kj->ki", a, v)

    h, c = axes(rows["head_xmat"]), axes(rows["chest_xmat"])
    acc = rows["head_acc"]
    lin = acc[:, 3:] + g
    force, moment = upper_neck_loads(m.body_mass[head], m.body_inertia[head],
                                     rows["head_ximat"].reshape(-1, 3, 3), rows["head_w"],
                                     rows["head_com"], rows["nh"], acc)
    return {"head_acc": along(h, lin), "head_acc_lab": lin @ kin.C.T,
            "head_av": along(h, rows["head_vel"][:, :3]), "head_aa": along(h, acc[:, :3]),
            "neck_force": along(h, force), "neck_moment": along(h, moment),
            "t1_acc": along(c, rows["nt_acc"][:, 3:] + g),
            "t1_av": along(c, rows["chest_vel"][:, :3]),
            "time": np.asarray(traj.time, dtype=float).copy()}


# ---------------------------------------------------------------------------------------------
# Filtered channels

def standard_channels(raw: dict) -> dict[str, Channel]:
    """The filtered standard channels, named `<name>_<axis>_<unit>` (axis x, y, z, r)."""
    dt = sampling_interval(raw["time"])
    out: dict[str, Channel] = {}
    for name, key, unit, scale, cfc, code, what in _SPECS:
        comps = [cfc_filter(raw[key][:, i], dt, cfc) * scale for i in range(3)]
        tag = _UNIT_TAG[unit]
        letter = CLASS_LETTER[cfc]
        for i, ax in enumerate("xyz"):
            out[f"{name}_{ax}_{tag}"] = Channel(
                comps[i], unit, cfc, f"{code}{ax.upper()}{letter}" if code else None,
                f"{what}, {ax} component")
        if name in _RESULTANTS:
            out[f"{name}_r_{tag}"] = Channel(
                np.sqrt(sum(c_ ** 2 for c_ in comps)), unit, cfc,
                f"{code}R{letter}" if code else None, f"{what}, resultant")
    return out


# ---------------------------------------------------------------------------------------------
# Criteria (value, unit, the channels and CFC they come from)

def criteria_table(raw: dict, chans: dict[str, Channel]) -> dict[str, dict]:
    """Every criterion of criteria.py on this run's channels: name -> {value, unit, channels,
    cfc_hz, ...times and parts}."""
    t = raw["time"]
    dt = sampling_interval(t)
    head_r = chans["head_acc_r_g"].values
    out: dict[str, dict] = {}
    for name, window in (("HIC15", 0.015), ("HIC36", 0.036)):
        h = crit.hic(t, head_r, window)
        out[name] = {"value": h["value"], "unit": "1", "channels": ["head_acc_r_g"],
                     "cfc_hz": 1000, "t1_s": h["t1_s"], "t2_s": h["t2_s"]}
    long_enough = t[-1] - t[0] >= 3e-3 * (1 - 1e-9)
    out["head_3ms"] = {"value": crit.exceedance_level(t, head_r, 3e-3) if long_enough else None,
                       "unit": "g", "channels": ["head_acc_r_g"], "cfc_hz": 1000,
                       "definition": "level exceeded for a cumulative 3 ms"
                                     + ("" if long_enough else " (record shorter than 3 ms)")}
    b = crit.bric(*(chans[f"head_av_{ax}_rad_s"].values for ax in "xyz"))
    out["BrIC"] = {"value": b["value"], "unit": "1",
                   "channels": [f"head_av_{ax}_rad_s" for ax in "xyz"], "cfc_hz": 60,
                   "critical_rad_s": b["critical_rad_s"], "peaks_rad_s": b["peaks_rad_s"],
                   "definition": "MPS critical angular velocities (pyisomme's default)"}
    fz = cfc_filter(raw["neck_force"][:, 2], dt, 600)
    my = cfc_filter(raw["neck_moment"][:, 1], dt, 600)
    n = crit.nij(t, fz, my)
    out["Nij"] = {"value": n["value"], "unit": "1", "channels": ["neck_upper_f_z_N",
                  "neck_upper_m_y_Nm"], "cfc_hz": 600, "refiltered": True, "t_s": n["t_s"], "mode": n["mode"],
                  **{k: n[k] for k in ("Nte", "Ntf", "Nce", "Ncf")},
                  "intercepts": {"tension_N": crit.NIJ_INTERCEPTS[0],
                                 "compression_N": crit.NIJ_INTERCEPTS[1],
                                 "flexion_Nm": crit.NIJ_INTERCEPTS[2],
                                 "extension_Nm": crit.NIJ_INTERCEPTS[3]},
                  "definition": "FMVSS 208 Hybrid III 50th in position; moment at N-H, no "
                                "occipital-condyle lever correction (N-H is the condyle joint)"}
    a_t1 = cfc_filter(raw["t1_acc"][:, 0], dt, 180)
    a_head = cfc_filter(raw["head_acc"][:, 0], dt, 180)
    v = crit.nic(t, a_t1, a_head, 0.150)
    out["NIC"] = {"value": v["value"], "unit": "m^2/s^2", "channels": ["t1_acc_x_g",
                  "head_acc_x_g"], "cfc_hz": 180, "refiltered": True, "t_s": v["t_s"],
                  "definition": "max over t <= 150 ms of 0.2 a_rel + v_rel^2, "
                                "a_rel = a_T1,x - a_head,x"}
    for key, name, unit, cfc in (("head_av_r_rad_s", "head_angular_velocity_peak", "rad/s", 60),
                                 ("head_aa_r_rad_s2", "head_angular_acceleration_peak",
                                  "rad/s^2", 1000),
                                 ("head_acc_r_g", "head_acceleration_peak", "g", 1000)):
        p = crit.peak(t, chans[key].values)
        out[name] = {"value": p["value"], "unit": unit, "channels": [key], "cfc_hz": cfc,
                     "t_s": p["t_s"]}
    for key, name, unit in (("neck_upper_f_z_N", "neck_tension_peak", "N"),
                            ("neck_upper_m_y_Nm", "neck_flexion_moment_peak", "N*m")):
        p = crit.peak(t, chans[key].values)
        out[name] = {"value": p["value"], "unit": unit, "channels": [key],
                     "cfc_hz": chans[key].cfc, "t_s": p["t_s"]}
    for key, name, unit in (("neck_upper_f_z_N", "neck_compression_peak", "N"),
                            ("neck_upper_m_y_Nm", "neck_extension_moment_peak", "N*m")):
        p = crit.peak(t, -chans[key].values)
        out[name] = {"value": -p["value"], "unit": unit, "channels": [key],
                     "cfc_hz": chans[key].cfc, "t_s": p["t_s"]}
    return out
