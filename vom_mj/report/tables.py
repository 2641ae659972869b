"""Tables and summary of one run: the output columns, timeseries.csv / .npz, summary.json.

Holds the columns (`vom_columns`, `comparison_columns`: name with its unit -> full-resolution
array, Bowman's conventions, angles in degrees), the writers (`write_csv`: one row per output
interval and the last step; `write_npz`: every quantity at every integration step and the raw
MuJoCo trajectories), and the summary (`summary`: peaks with their times, stop `contacts`,
peak moment per law per joint, neck length extremes, head angular velocity and acceleration
peaks, for VOM and the comparison model, all from the full record). docs/outputs.md lists
every column and key.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .record import DEG, EULER, IN, OMEGA, Record, _joint_names, continuous_euler, direction

# ---------------------------------------------------------------------------------------------
# Columns (name with unit -> full-resolution array)

def vom_columns(rec: Record) -> dict[str, np.ndarray]:
    """VOM output columns, SI with angles in degrees, named <quantity>_<unit>."""
    res, occ = rec.res, rec.sim.occ
    cols: dict[str, np.ndarray] = {"t_s": res["time"]}
    bodies = [f"element{i}" for i in range(1, occ.n + 1)] + ["head"]
    for b, name in enumerate(bodies):
        e = continuous_euler(res["euler"][:, b]) * DEG
        for k, ang in enumerate(EULER):
            cols[f"{name}_{ang}_deg"] = e[:, k]
    rel = continuous_euler(res["relative"][:, -1]) * DEG
    for k, ang in enumerate(EULER):
        cols[f"head_rel_{ang}_deg"] = rel[:, k]
    for b, name in enumerate(bodies):
        for k, ax in enumerate("xyz"):
            cols[f"{name}_{ax}_m"] = res["position"][:, b, k]
    ex = rec.extra
    for k, c in enumerate(OMEGA):
        cols[f"head_{c}_rad_s"] = ex["omega"][:, k]
    cols["head_omega_rad_s"] = np.linalg.norm(ex["omega"], axis=1)
    for k, c in enumerate(OMEGA):
        cols[f"head_{c}_dot_rad_s2"] = ex["omega_dot"][:, k]
    cols["head_omega_dot_rad_s2"] = np.linalg.norm(ex["omega_dot"], axis=1)
    for k, ang in enumerate(EULER):
        cols[f"head_{ang}_rate_rad_s"] = ex["euler_rate"][:, k]
    for k, ang in enumerate(EULER):
        cols[f"head_{ang}_acc_rad_s2"] = ex["euler_acc"][:, k]
    for j in _joint_names(res):
        if j == "length":
            continue
        for q in ("R", "Theta", "psi", "S"):
            if f"{j}.{q}" in res:
                cols[f"{j}_{q}_deg"] = res[f"{j}.{q}"] * DEG
    cols["neck_length_m"] = res["length.l"]
    cols["neck_extension_m"] = res["length.l"] - occ.neck.l_eq
    for k, ax in enumerate("xyz"):
        cols[f"neck_{ax}_m"] = res["neck"][:, k]
    for key in res:
        if ".M_" in key and not key.startswith("length."):
            j, law = key.split(".M_")
            cols[f"{j}_M_{law}_Nm"] = res[key]
    for key in res:
        if key.startswith("length.M_"):
            cols[f"neck_F_{key[len('length.M_'):]}_N"] = res[key]
    cols["neck_force_N"] = res["neck.F"]
    for k, ax in enumerate("xyz"):
        cols[f"neck_force_{ax}_N"] = res["neck.F_e1"][:, k]
    for key in sorted(k for k in res if k.startswith("E_")):
        cols[f"{key}_J"] = res[key]
    return cols


def comparison_columns(rec: Record) -> dict[str, np.ndarray]:
    """Comparison-model output columns (prefix cmp_)."""
    if not rec.cres:
        return {}
    c, ex = rec.cres, rec.cextra
    cols: dict[str, np.ndarray] = {}
    for key, label in (("torso_euler", "torso"), ("head_euler", "head"), ("relative", "head_rel")):
        e = continuous_euler(c[key]) * DEG
        for k, ang in enumerate(EULER):
            cols[f"cmp_{label}_{ang}_deg"] = e[:, k]
    for key, label in (("torso_position", "torso"), ("head_position", "head")):
        for k, ax in enumerate("xyz"):
            cols[f"cmp_{label}_{ax}_m"] = c[key][:, k]
    for k, w in enumerate(OMEGA):
        cols[f"cmp_head_{w}_rad_s"] = ex["omega"][:, k]
    cols["cmp_head_omega_rad_s"] = np.linalg.norm(ex["omega"], axis=1)
    for k, w in enumerate(OMEGA):
        cols[f"cmp_head_{w}_dot_rad_s2"] = ex["omega_dot"][:, k]
    cols["cmp_head_omega_dot_rad_s2"] = np.linalg.norm(ex["omega_dot"], axis=1)
    for k, ang in enumerate(EULER):
        cols[f"cmp_head_{ang}_acc_rad_s2"] = ex["euler_acc"][:, k]
    for law in ("stop", "elastic"):
        for ang in EULER:
            cols[f"cmp_neck_M_{law}_{ang}_Nm"] = c[f"neck.M_{law}_{ang}"]
    return cols


def _rows(time: np.ndarray, interval: float) -> np.ndarray:
    """Indices of the CSV rows: every `interval` seconds, and always the last step."""
    step = max(1, round(interval / (time[1] - time[0]))) if len(time) > 1 else 1
    idx = np.arange(0, len(time), step)
    if idx[-1] != len(time) - 1:
        idx = np.append(idx, len(time) - 1)
    return idx


def write_csv(path: Path, cols: dict[str, np.ndarray], interval: float) -> None:
    idx = _rows(cols["t_s"], interval)
    data = np.column_stack([np.asarray(v)[idx] for v in cols.values()])
    np.savetxt(path, data, delimiter=",", header=",".join(cols), comments="", fmt="%.9g")


def write_channels_csv(path: Path, time, chans: dict) -> None:
    """channels.csv: the filtered standard channels (channels.py) at every integration step,
    columns `<name>_<unit>` after `t_s`."""
    data = np.column_stack([np.asarray(time)] + [np.asarray(c.values) for c in chans.values()])
    np.savetxt(path, data, delimiter=",", header=",".join(["t_s", *chans]), comments="",
               fmt="%.9g")


def write_criteria_csv(path: Path, crit: dict) -> None:
    """criteria.csv: one row per criterion: value, unit, source channels, their CFC, times."""
    lines = ["criterion,value,unit,channels,cfc_hz,t_s,t1_s,t2_s"]
    for name, c in crit.items():
        times = [c.get(k) for k in ("t_s", "t1_s", "t2_s")]
        value = "" if c["value"] is None else f"{c['value']:.9g}"
        cells = [name, value, c["unit"], " ".join(c["channels"]),
                 f"{c['cfc_hz']:g}", *("" if x is None else f"{x:.9g}" for x in times)]
        lines.append(",".join(cells))
    Path(path).write_text("\n".join(lines) + "\n")


def write_npz(path: Path, rec: Record, cols: dict) -> None:
    arrays = {f"vom/{k}": np.asarray(v) for k, v in rec.res.items()}
    arrays.update({f"vom/head/{k}": v for k, v in rec.extra.items()})
    arrays.update({"vom/qpos": rec.traj.qpos, "vom/qvel": rec.traj.qvel, "vom/act": rec.traj.act})
    arrays.update({f"columns/{k}": np.asarray(v) for k, v in cols.items()})
    if rec.cres:
        arrays.update({f"cmp/{k}": np.asarray(v) for k, v in rec.cres.items()})
        arrays.update({f"cmp/head/{k}": v for k, v in rec.cextra.items()})
        arrays.update({"cmp/qpos": rec.ctraj.qpos, "cmp/qvel": rec.ctraj.qvel})
    np.savez_compressed(path, **arrays)


# ---------------------------------------------------------------------------------------------
# Summary

def _peak(time, values) -> dict:
    v = np.asarray(values, dtype=float)
    i, j = int(np.argmax(v)), int(np.argmin(v))
    return {"max": float(v[i]), "t_max_s": float(time[i]), "min": float(v[j]),
            "t_min_s": float(time[j])}


def _extreme(time, values) -> dict:
    """Largest magnitude, signed, and its time."""
    v = np.asarray(values, dtype=float)
    i = int(np.argmax(np.abs(v)))
    return {"value": float(v[i]), "t_s": float(time[i])}


def contacts(time, moment, heading=None, angle=None, sign_words=("-", "+")) -> list[dict]:
    """Intervals where a stop law's moment is non-zero (the stop is deformed), from every
    integration step: start, end, direction at first contact (Bowman heading Theta, or the
    sign of the angle for one-dimensional stops), peak moment and its time."""
    moment = np.asarray(moment, dtype=float)
    on = moment != 0.0
    out = []
    k = 0
    n = len(on)
    while k < n:
        if not on[k]:
            k += 1
            continue
        s = k
        while k + 1 < n and on[k + 1]:
            k += 1
        seg = slice(s, k + 1)
        p = s + int(np.argmax(np.abs(moment[seg])))
        item = {"start_s": float(time[s]), "end_s": float(time[k]),
                "duration_s": float(time[k] - time[s]), "peak_moment_Nm": float(moment[p]),
                "t_peak_s": float(time[p])}
        if heading is not None:
            item["heading_deg"] = float(heading[s] * DEG)
            item["direction"] = direction(float(heading[s]))
            item["heading_at_peak_deg"] = float(heading[p] * DEG)
        if angle is not None:
            item["angle_at_peak_deg"] = float(angle[p] * DEG)
            if heading is None:
                item["direction"] = sign_words[1] if angle[s] > 0 else sign_words[0]
        out.append(item)
        k += 1
    return out


def _step_columns(rec: Record) -> dict[str, np.ndarray]:
    """An error-controlled run's output columns at its accepted steps themselves (uneven
    times; rates by np.gradient over them): the peaks are taken from these as well as from
    the resampled uniform rows, so no peak between two grid rows is lost."""
    from dataclasses import replace

    from . import results
    from .record import body_omega, head_kinematics

    res = results.histories(rec.sim, rec.steps, every=1)
    extra = head_kinematics(res["time"], continuous_euler(res["euler"][:, -1]),
                            body_omega(rec.sim.m, rec.steps, rec.sim.laws.layout.head))
    return vom_columns(replace(rec, traj=rec.steps, res=res, extra=extra))


def _merged_peak(time, values, step_time, step_values) -> dict:
    """_peak over the union of the uniform rows and the accepted steps."""
    a, b = _peak(time, values), _peak(step_time, step_values)
    out = dict(a)
    if b["max"] > a["max"]:
        out["max"], out["t_max_s"] = b["max"], b["t_max_s"]
    if b["min"] < a["min"]:
        out["min"], out["t_min_s"] = b["min"], b["t_min_s"]
    return out


def vom_summary(rec: Record, cols: dict) -> dict:
    res, time, occ = rec.res, rec.res["time"], rec.sim.occ
    out: dict = {}
    out["peaks"] = {k: _peak(time, v) for k, v in cols.items() if k != "t_s"
                    and not k.startswith("E_")}
    if rec.steps is not None:   # timestep = "auto": also every accepted step
        scols = _step_columns(rec)
        for k in out["peaks"]:
            if k in scols:
                out["peaks"][k] = _merged_peak(time, cols[k], scols["t_s"], scols[k])
    stops = []
    for j in _joint_names(res):
        if f"{j}.M_stop" in res:
            for c in contacts(time, res[f"{j}.M_stop"], res[f"{j}.Theta"], res[f"{j}.R"]):
                stops.append({"joint": j, "law": "stop", **c})
        if f"{j}.M_twist_stop" in res:
            for c in contacts(time, res[f"{j}.M_twist_stop"], None, res[f"{j}.psi"],
                              ("left", "right")):
                stops.append({"joint": j, "law": "twist_stop", **c})
    out["stop_contacts"] = sorted(stops, key=lambda c: c["start_s"])
    out["peak_moments_Nm"] = {}
    for key in res:
        if ".M_" in key:
            j, law = key.split(".M_")
            out["peak_moments_Nm"].setdefault(j, {})[law] = _extreme(time, res[key])
    ext = res["length.l"] - occ.neck.l_eq
    i, j = int(np.argmax(ext)), int(np.argmin(ext))
    out["neck_length"] = {
        "l_eq_m": occ.neck.l_eq,
        "max_extension_m": float(max(ext[i], 0.0)), "t_max_extension_s": float(time[i]),
        "max_compression_m": float(max(-ext[j], 0.0)), "t_max_compression_s": float(time[j]),
        "max_extension_in": float(max(ext[i], 0.0) / IN),
        "max_compression_in": float(max(-ext[j], 0.0) / IN),
        "max_force_N": _extreme(time, res["neck.F"]),
    }
    out["head_angular_velocity_rad_s"] = _head_peaks(time, rec.extra, "omega", "euler_rate")
    out["head_angular_acceleration_rad_s2"] = _head_peaks(time, rec.extra, "omega_dot",
                                                          "euler_acc")
    out["forcing_deviation"] = {k: {"q": v[0], "qdot": v[1]} for k, v in rec.deviation.items()}
    return out


def _head_peaks(time, ex, body_key, euler_key) -> dict:
    out = {c: _extreme(time, ex[body_key][:, k]) for k, c in enumerate(OMEGA)}
    out["magnitude"] = _extreme(time, np.linalg.norm(ex[body_key], axis=1))
    out.update({ang: _extreme(time, ex[euler_key][:, k]) for k, ang in enumerate(EULER)})
    return out


def comparison_summary(rec: Record, cols: dict) -> dict:
    if not rec.cres:
        return {}
    c, time = rec.cres, rec.cres["time"]
    out: dict = {"peaks": {k: _peak(time, v) for k, v in cols.items()}}
    words = {"yaw": ("left", "right"), "pitch": ("flexion (front)", "extension (back)"),
             "roll": ("left", "right")}
    stops = []
    for k, ang in enumerate(EULER):
        for item in contacts(time, c[f"neck.M_stop_{ang}"], None, c["relative"][:, k],
                             words[ang]):
            stops.append({"joint": "neck", "law": f"stop_{ang}", **item})
    out["stop_contacts"] = sorted(stops, key=lambda s: s["start_s"])
    out["peak_moments_Nm"] = {"neck": {f"{law}_{ang}": _extreme(time, c[f"neck.M_{law}_{ang}"])
                                       for law in ("stop", "elastic") for ang in EULER}}
    out["head_angular_velocity_rad_s"] = _head_peaks(time, rec.cextra, "omega", "euler_rate")
    out["head_angular_acceleration_rad_s2"] = _head_peaks(time, rec.cextra, "omega_dot",
                                                          "euler_acc")
    return out


def summary(rec: Record, vcols: dict, ccols: dict) -> dict:
    scn = rec.scenario
    return {
        "scenario": {
            "name": scn.name, "title": scn.title, "section": scn.section, "source": scn.source,
            "file": str(scn.path) if scn.path else None, "duration_s": scn.duration,
            "timestep_s": scn.timestep, "steps": len(rec.res["time"]) - 1,
            "forced_element": rec.drive.element, "excitation": rec.drive.description,
            "excitation_notes": _plain(rec.drive.notes),
            "parameters": _plain(scn.doc.get("parameters", {})),
            "initial": _plain(scn.doc.get("initial", {})),
            "simulation_path": getattr(rec.sim, "path", "reference"),
            "step_control": _step_control(rec),
        },
        "conventions": "Bowman: x forward, y right, z down; flexion negative pitch, lean right "
                       "positive roll, turn right positive yaw; SI units, angles in degrees "
                       "where a key ends in _deg; peaks from every integration step",
        "vom": vom_summary(rec, vcols),
        "comparison": comparison_summary(rec, ccols),
    }


def _step_control(rec: Record) -> dict:
    """Fixed steps, or an error-controlled run's step history (accepted and rejected steps,
    smallest, largest and median step in s) and how its rows were made uniform."""
    if rec.steps is None:
        return {"timestep": "fixed"}
    return {"timestep": "auto", **rec.steps.history.summary(),
            "rows": "the accepted steps resampled onto a uniform grid of timestep_s (cubic "
                    "Hermite with the recorded derivatives); peaks from that grid and every "
                    "accepted step, stop contacts from the grid"}


def _plain(obj):
    """JSON-safe copy (numpy scalars to floats)."""
    if isinstance(obj, dict):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    if isinstance(obj, (np.floating, np.integer)):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    return obj

