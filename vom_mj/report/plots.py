"""Plots of one run: the thesis's figure set as PNG files, VOM beside the comparison model.

Holds the figures (`plot_head`: inertial and relative head and torso angles; `plot_joint_paths`:
R-Theta paths inside the stop ellipses; `plot_moments`: moments per law; `plot_neck`: neck
length and force; `plot_head_kinematics`; `plot_sticks`: the stick-figure time history, thesis
Fig. 23) and the stick figures it draws (`vom_sticks`, `comparison_sticks`, the head outline
from `HEAD_SEMI_AXES`). Each plot reads a `Record` whose columns write_all has filled and returns
the names of the files it wrote. matplotlib (Agg) is imported only when a plot is drawn.
"""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np

from ..laws import elements as laws
from ..laws import kinematics as kin
from .record import DEG, EULER, IN, OMEGA, Record, _joint_names

JOINT_TITLES = {"nt": "neck-torso joint N-T", "nh": "neck-head joint N-H",
                "ht": "head-torso twist H-T", "length": "neck length"}


# ---------------------------------------------------------------------------------------------
# Plots

def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _title(rec: Record, what: str) -> str:
    return f"{what}\n{rec.scenario.title}"


def _save(fig, rec: Record, what: str, path: Path) -> list[str]:
    """Title the figure (what it shows, then the scenario's title), write it to `path` and
    close it; the file name in a list (what the plot functions return)."""
    plt = _plt()
    fig.suptitle(_title(rec, what), fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return [Path(path).name]


def _three(rec, path, vom_keys, cmp_keys, ylabel, what, vom_label="VOM", cmp_label="comparison"):
    plt = _plt()
    t = rec.res["time"] * 1e3
    fig, axes = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    for ax, ang, vk, ck in zip(axes, EULER, vom_keys, cmp_keys):
        for key, label in vk:
            ax.plot(t, rec.cols[key], label=label)
        for key, label in ck:
            if key in rec.ccols:
                ax.plot(rec.cres["time"] * 1e3, rec.ccols[key], "--", label=label)
        ax.set_ylabel(f"{ang} ({ylabel})")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="best")
    axes[-1].set_xlabel("time (ms)")
    return _save(fig, rec, what, path)


def plot_head(rec, out: Path) -> list[str]:
    _three(rec, out / "head_angles.png",
           [[(f"head_{a}_deg", "VOM head")] for a in EULER],
           [[(f"cmp_head_{a}_deg", "comparison head")] for a in EULER], "deg",
           "Inertial head yaw, pitch, roll (Bowman signs)")
    _three(rec, out / "head_relative.png",
           [[(f"head_rel_{a}_deg", "VOM head w.r.t. chest")] for a in EULER],
           [[(f"cmp_head_rel_{a}_deg", "comparison head w.r.t. torso")] for a in EULER], "deg",
           "Head yaw, pitch, roll relative to the torso")
    n = rec.sim.occ.n
    _three(rec, out / "torso_angles.png",
           [[(f"element{i}_{a}_deg", f"VOM element {i}") for i in range(1, n + 1)] for a in EULER],
           [[(f"cmp_torso_{a}_deg", "comparison torso")] for a in EULER], "deg",
           "Inertial torso yaw, pitch, roll (element 1 = chest)")
    return ["head_angles.png", "head_relative.png", "torso_angles.png"]


def _cone_curve(j):
    th = np.linspace(-math.pi, math.pi, 721)
    f = np.array([laws.cone(x, j.stop_front, j.stop_back, j.stop_side)[0] for x in th])
    return th, f


def plot_joint_paths(rec, out: Path) -> list[str]:
    """R-Theta path of every bending joint inside its stop ellipse (polar: angle = heading
    Theta, 0 = front at the top, +90 deg = right; radius = R in degrees)."""
    plt = _plt()
    occ, res = rec.sim.occ, rec.res
    blocks = [(f"joint{i}", f"torso joint {i}", j) for i, j in enumerate(occ.joints, 1)]
    blocks += [("nt", "N-T (R, Theta)", occ.nt), ("nh", "N-H (R', Theta')", occ.nh)]
    ncol = min(len(blocks), 2)
    nrow = math.ceil(len(blocks) / ncol)
    fig = plt.figure(figsize=(5 * ncol, 4.8 * nrow))
    for k, (name, title, j) in enumerate(blocks, 1):
        ax = fig.add_subplot(nrow, ncol, k, projection="polar")
        ax.set_theta_zero_location("N")
        ax.set_theta_direction(-1)
        th, f = _cone_curve(j)
        ax.plot(th, f * DEG, "k-", lw=1.2, label="stop ellipse f(Theta)")
        r, t = res[f"{name}.R"] * DEG, res[f"{name}.Theta"]
        ax.plot(t, r, "-", lw=0.9, label="path")
        if f"{name}.M_stop" in res:
            hit = res[f"{name}.M_stop"] != 0
            ax.plot(t[hit], r[hit], "r.", ms=2, label="stop deformed")
        ax.plot(t[0], r[0], "go", ms=5, label="t = 0")
        ax.plot(t[-1], r[-1], "ks", ms=4, label="end")
        ax.set_title(f"{title}: R (deg) vs heading", fontsize=9)
        ax.set_xticks(np.radians([0, 90, 180, 270]), ["front", "right", "back", "left"])
        if k == 1:
            ax.legend(fontsize=7, loc="lower left", bbox_to_anchor=(-0.25, -0.2))
    return _save(fig, rec, "Joint bending paths inside their stop ellipses",
                 out / "joint_paths.png")


def plot_moments(rec, out: Path) -> list[str]:
    plt = _plt()
    res = rec.res
    joints = [j for j in _joint_names(res) if j != "length"]
    panels = joints + (["cmp"] if rec.cres else [])
    fig, axes = plt.subplots(len(panels), 1, figsize=(8, 2.2 * len(panels)), sharex=True)
    axes = np.atleast_1d(axes)
    t = res["time"] * 1e3
    for ax, j in zip(axes, panels):
        if j == "cmp":
            for law in ("stop", "elastic"):
                for ang in EULER:
                    v = rec.cres[f"neck.M_{law}_{ang}"]
                    if np.any(v != 0):
                        ax.plot(rec.cres["time"] * 1e3, v, "--", label=f"{law} {ang}")
            ax.set_title("comparison model neck (relative Euler angles)", fontsize=9)
        else:
            for key in res:
                if key.startswith(f"{j}.M_"):
                    ax.plot(t, res[key], label=key.split(".M_")[1])
            ax.set_title(JOINT_TITLES.get(j, j.replace("joint", "torso joint ")), fontsize=9)
        ax.set_ylabel("N m")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="best")
    axes[-1].set_xlabel("time (ms)")
    return _save(fig, rec, "Joint moments per law (peaks from every step)",
                 out / "moments.png")


def plot_neck(rec, out: Path) -> list[str]:
    plt = _plt()
    c, t = rec.cols, rec.res["time"] * 1e3
    fig, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    axes[0].plot(t, c["neck_extension_m"] / IN, label="l - l_eq")
    axes[0].set_ylabel("neck extension (in)")
    axes[0].axhline(0, color="k", lw=0.5)
    axes[1].plot(t, c["neck_force_N"], label="F (positive: compression)")
    for ax_name in "xyz":
        axes[1].plot(t, c[f"neck_force_{ax_name}_N"], lw=0.8, label=f"F_{ax_name} in e_1")
    axes[1].set_ylabel("neck force (N)")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    axes[1].set_xlabel("time (ms)")
    return _save(fig, rec, "Neck length and force (the comparison neck does not stretch)",
                 out / "neck.png")


def plot_head_kinematics(rec, out: Path) -> list[str]:
    plt = _plt()
    t = rec.res["time"] * 1e3
    fig, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for k, w in enumerate(OMEGA):
        axes[0].plot(t, rec.extra["omega"][:, k], label=f"VOM {w}")
        axes[1].plot(t, rec.extra["omega_dot"][:, k], label=f"VOM d{w}/dt")
    if rec.cres:
        tc = rec.cres["time"] * 1e3
        axes[0].plot(tc, np.linalg.norm(rec.cextra["omega"], axis=1), "k--", lw=0.8,
                     label="comparison |omega|")
        axes[1].plot(tc, np.linalg.norm(rec.cextra["omega_dot"], axis=1), "k--", lw=0.8,
                     label="comparison |omega dot|")
    axes[0].set_ylabel("rad/s")
    axes[1].set_ylabel("rad/s^2")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    axes[1].set_xlabel("time (ms)")
    return _save(fig, rec, "Head angular velocity and acceleration (body axes i, j, k)",
                 out / "head_kinematics.png")


def _plane(camera: str) -> tuple[int, int, str, str]:
    """Bowman axes shown by the stick figure: (horizontal, vertical(-z up), labels)."""
    if camera == "front":
        return 1, 2, "y (right)", "view from behind"
    if camera in ("top", "oblique"):
        return 0, 1, "x (forward)", "top view (y right)"
    return 0, 2, "x (forward)", "side view"


def vom_sticks(sim, qpos: np.ndarray, plane: int = 1) -> list[np.ndarray]:
    """Polylines (Bowman inertial points, m) of the VOM occupant at one qpos: the torso
    spine through the joint points, lines to the mass centres, neck, head outline (the head
    ellipse in its body plane normal to Bowman axis `plane`: 1 side view, 0 front, 2 top)."""
    from ..occupant.geometry import geometry

    m, occ = sim.m, sim.occ
    d = mujoco.MjData(m)
    d.qpos[:] = qpos
    mujoco.mj_kinematics(m, d)
    geo = geometry(occ)
    lay = sim.laws.layout

    def world(body, p):
        return kin.C @ (d.xpos[body] + d.xmat[body].reshape(3, 3) @ (kin.C @ np.asarray(p)))

    lines = []
    for i, b in enumerate(lay.elements):
        top = geo.nt if i == 0 else geo.joint_upper[i - 1]
        el = occ.elements[i]
        bottom = geo.joint_lower[i] if i < occ.n - 1 else np.array([-el.offset, 0, el.length / 2])
        lines.append(np.array([world(b, top), world(b, bottom)]))
        lines.append(np.array([world(b, top), world(b, [0, 0, 0]), world(b, bottom)]))
    nh = world(lay.head, geo.nh)
    lines.append(np.array([world(lay.elements[0], geo.nt), nh]))
    lines.append(np.array([nh, world(lay.head, [0, 0, 0])]))
    lines.append(_ellipse(lambda p: world(lay.head, p), plane))
    return lines


HEAD_SEMI_AXES = (4.25 * IN, 3.0 * IN, 6.0 * IN)  # the §8.1.1 ellipsoid (i, j, k)


def _ellipse(to_world, plane: int = 1):
    """Outline of the head ellipsoid's section normal to body axis `plane` (0 i, 1 j, 2 k)."""
    axes = [k for k in range(3) if k != plane]
    out = []
    for u in np.linspace(0, 2 * math.pi, 41):
        p = np.zeros(3)
        p[axes[0]] = HEAD_SEMI_AXES[axes[0]] * math.cos(u)
        p[axes[1]] = HEAD_SEMI_AXES[axes[1]] * math.sin(u)
        out.append(to_world(p))
    return np.array(out)


def comparison_sticks(csim, qpos: np.ndarray, plane: int = 1) -> list[np.ndarray]:
    m, p = csim.m, csim.p
    d = mujoco.MjData(m)
    d.qpos[:] = qpos
    mujoco.mj_kinematics(m, d)
    lay = csim.laws.layout

    def world(body, q):
        return kin.C @ (d.xpos[body] + d.xmat[body].reshape(3, 3) @ (kin.C @ np.asarray(q)))

    pivot = world(lay.torso, [0, 0, -p.neck_height])
    bottom = world(lay.torso, [0, 0, p.neck_height])
    return [np.array([bottom, world(lay.torso, [0, 0, 0]), pivot]),
            np.array([pivot, world(lay.head, [0, 0, 0])]),
            _ellipse(lambda q: world(lay.head, q), plane)]


def plot_sticks(rec, out: Path, frames: int = 11) -> list[str]:
    """Stick-figure time history (thesis Fig. 23): the occupant at equal time steps, drawn
    side by side, each relative to its forced element's mass centre (rigid translation of the
    vehicle removed, rotations kept)."""
    plt = _plt()
    h, v, hlabel, view = _plane(rec.scenario.camera)
    normal = 3 - h - v
    idx = np.linspace(0, len(rec.traj.time) - 1, frames).round().astype(int)
    rows = [("VOM", rec.sim, rec.traj, vom_sticks, rec.drive.element, "C0")]
    if rec.cres:
        rows.append(("comparison", rec.csim, rec.ctraj, comparison_sticks, 1, "C1"))
    drawn = []
    interiors = []
    for label, sim, traj, sticks, element, color in rows:
        # an occupant in a vehicle is drawn relative to the vehicle's origin, with its interior
        # and belts (grey); otherwise relative to the forced element
        in_vehicle = getattr(sim, "vehicle", None) is not None
        name = "vehicle" if in_vehicle else f"element{element}"
        body = mujoco.mj_name2id(sim.m, mujoco.mjtObj.mjOBJ_BODY, name)
        d = mujoco.MjData(sim.m)
        frames_pts = []
        interior = []
        for k in idx:
            d.qpos[:] = traj.qpos[k]
            mujoco.mj_kinematics(sim.m, d)
            ref = kin.C @ d.xpos[body]
            frames_pts.append([line - ref for line in sticks(sim, traj.qpos[k], normal)])
            if in_vehicle:
                from .restraints import interior_lines

                interior.append([line - ref for line in interior_lines(sim, d, normal)])
        drawn.append((label, traj, frames_pts, color))
        interiors.append(interior)
    width = max(np.ptp(np.concatenate([ln[:, h] for ln in f])) for _, _, fp, _ in drawn
                for f in fp)
    spacing = width + 0.1
    up = (lambda p: -p) if v == 2 else (lambda p: p)  # z is down in Bowman's frame
    fig, axes = plt.subplots(len(drawn), 1, figsize=(min(2 + spacing * frames * 3.2, 22),
                                                      3.4 * len(drawn)), squeeze=False)
    for ax, (label, traj, frames_pts, color), interior in zip(axes[:, 0], drawn, interiors):
        top = max(up(ln[:, v]).max() for f in frames_pts for ln in f)
        for n, lines in enumerate(frames_pts):
            x0 = n * spacing - np.mean([ln[:, h].mean() for ln in lines])
            for ln in lines:
                ax.plot(ln[:, h] + x0, up(ln[:, v]), "-", color=color, lw=1.0)
            for ln in (interior[n] if interior else []):
                ax.plot(ln[:, h] + x0, up(ln[:, v]), "-", color="0.55", lw=0.7)
            ax.text(n * spacing, top + 0.05, f"{traj.time[idx[n]] * 1e3:.0f} ms", ha="center",
                    fontsize=7)
        ax.set_aspect("equal")
        ax.set_ylim(top=top + 0.15)
        ax.set_title(f"{label}: {view}, frames every "
                     f"{(traj.time[idx[1]] - traj.time[idx[0]]) * 1e3:.0f} ms", fontsize=9)
        ax.set_xlabel(f"{hlabel}; frames placed side by side (m)")
        ax.set_ylabel("up (m)" if v == 2 else "y right (m)")
        ax.grid(alpha=0.2)
    relative = ("the vehicle's origin; interior and belts in grey"
                if getattr(rec.sim, "vehicle", None) is not None
                else "the forced element's mass centre")
    return _save(fig, rec, f"Stick-figure time history (positions relative to {relative})",
                 out / "stick_figure.png")

