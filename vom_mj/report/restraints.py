"""What a run in a vehicle adds to the outputs (vom_mj.sim.vehicle): the vehicle's motion, each
belt's tension and payout, each contact pair's depth and forces, and the occupant's head and
chest (element 1) in the vehicle frame, at every step; `vehicle.csv` and the summary's
`vehicle` block (peaks with their times, contact intervals).

Frames and units: Bowman's (the vehicle frame x forward, y right, z down, fixed in the vehicle;
equal to the inertial frame at t = 0), SI; the CSV's column names carry their units.
"""

from __future__ import annotations

import csv
from pathlib import Path

import mujoco
import numpy as np

from ..laws import kinematics as kin
from ..laws.contact import ContactLaws
from ..model import vehicle as vehicle_model


def vehicle_columns(sim, traj) -> dict[str, np.ndarray]:
    """Every step's vehicle columns (name with unit -> values) of a VehicleSimulation run."""
    m = sim.m
    d = mujoco.MjData(m)
    n = traj.time.size
    qadr, _ = vehicle_model.vehicle_dofs(m)
    cols: dict[str, np.ndarray] = {"time (s)": traj.time.copy()}
    for k, name in enumerate(vehicle_model.VEHICLE_JOINTS):
        unit = "deg" if k >= 3 else "m"
        scale = 180.0 / np.pi if k >= 3 else 1.0
        cols[f"{name} ({unit})"] = traj.qpos[:, qadr + k] * scale
    belts = vehicle_model.belt_ids(m, sim.vehicle)
    laws = ContactLaws(m, sim.pairs) if sim.pairs else None
    vid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "vehicle")
    bodies = {"head": mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "head"),
              "element1": mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "element1")}
    out = {f"belt.{b}.{q}": np.zeros(n) for b in belts for q in ("tension (N)", "payout (m)")}
    for p in sim.pairs:
        label = p.name.replace("|", ".")
        for q in ("depth (m)", "normal_force (N)", "friction_force (N)"):
            out[f"contact.{label}.{q}"] = np.zeros(n)
    for b in bodies:
        for axis in "xyz":
            out[f"{b}_{axis}_vehicle (m)"] = np.zeros(n)
    for r in range(n):
        d.qpos[:], d.qvel[:] = traj.qpos[r], traj.qvel[r]
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_tendon(m, d)
        for b, t in belts.items():
            out[f"belt.{b}.tension (N)"][r] = vehicle_model.belt_tension(m, d, t)
            out[f"belt.{b}.payout (m)"][r] = d.ten_length[t]
        if laws is not None:
            for p, st in zip(sim.pairs, laws.evaluate(d).pairs):
                label = p.name.replace("|", ".")
                out[f"contact.{label}.depth (m)"][r] = st.depth
                out[f"contact.{label}.normal_force (N)"][r] = st.normal_force
                out[f"contact.{label}.friction_force (N)"][r] = float(np.linalg.norm(st.friction))
        rv = d.xmat[vid].reshape(3, 3)
        for b, bid in bodies.items():
            rel = kin.C @ (rv.T @ (d.xpos[bid] - d.xpos[vid]))
            for k, axis in enumerate("xyz"):
                out[f"{b}_{axis}_vehicle (m)"][r] = rel[k]
    for b in belts:
        key = f"belt.{b}.payout (m)"
        out[key] -= out[key][0]
    cols.update(out)
    return cols


def _intervals(t: np.ndarray, on: np.ndarray) -> list[tuple[float, float]]:
    """(start, end) times (s) of the runs where `on` holds."""
    out = []
    start = None
    for k, flag in enumerate(on):
        if flag and start is None:
            start = float(t[k])
        if not flag and start is not None:
            out.append((start, float(t[k - 1])))
            start = None
    if start is not None:
        out.append((start, float(t[-1])))
    return out


def vehicle_summary(cols: dict[str, np.ndarray]) -> dict:
    """Peaks (value and time) of every belt tension and payout and contact normal force, the
    largest depth per pair, and each pair's contact intervals."""
    t = cols["time (s)"]
    out: dict = {"belts": {}, "contacts": {}}
    for key, values in cols.items():
        if not key.startswith(("belt.", "contact.")):
            continue
        kind, rest = key.split(".", 1)
        name, quantity = rest.rsplit(".", 1)
        k = int(np.argmax(values))
        entry = out["belts" if kind == "belt" else "contacts"].setdefault(name, {})
        entry[f"peak_{quantity.split(' ')[0]}"] = {"value": float(values[k]), "t_s": float(t[k]),
                                                   "unit": quantity.split("(")[1].rstrip(")")}
        if quantity.startswith("depth"):
            entry["intervals_s"] = _intervals(t, values > 0)
    return out


def write_vehicle(sim, traj, out: Path) -> tuple[list[str], dict]:
    """vehicle.csv (every step) in `out`; returns the file names and the summary block."""
    cols = vehicle_columns(sim, traj)
    path = Path(out) / "vehicle.csv"
    with path.open("w", newline="", encoding="utf-8") as fh:
        writer = csv.writer(fh)
        writer.writerow(list(cols))
        for row in np.column_stack(list(cols.values())):
            writer.writerow([f"{v:.9g}" for v in row])
    return ["vehicle.csv"], vehicle_summary(cols)


def interior_lines(sim, d, view_normal: int | None = None) -> list[np.ndarray]:
    """Outlines (Bowman inertial coordinates, m; closed polygons of 5 points) of every interior
    surface of a VehicleSimulation at the positions in d (after mj_kinematics), and each belt's
    path through its sites; for the stick figures. view_normal: the axis (0, 1, 2) the view
    looks along; surfaces facing it (a door in a side view) are left out, they would hide the
    occupant."""
    m = sim.m
    vid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "vehicle")
    o, rv = d.xpos[vid], d.xmat[vid].reshape(3, 3)
    out = []
    for s in sim.vehicle.surfaces:
        if view_normal is not None and abs(s.normal[view_normal]) > 0.7:
            continue
        frame = vehicle_model.surface_frame(s)
        a, b = frame[0] * s.half_size[0], frame[1] * s.half_size[1]
        corners = [s.point + sa * a + sb * b for sa, sb in ((1, 1), (-1, 1), (-1, -1), (1, -1),
                                                            (1, 1))]
        out.append(np.array([kin.C @ (o + rv @ (kin.C @ c)) for c in corners]))
    for belt in sim.vehicle.belts:
        sites = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, f"belt_{belt.name}_{k}")
                 for k in range(len(belt.path))]
        out.append(np.array([kin.C @ d.site_xpos[s] for s in sites]))
    return out
