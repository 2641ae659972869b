"""The record of one run: what every report reads, and the angle helpers it is made with.

Holds `Record` (the scenario, both models' simulations and trajectories, and their
full-resolution histories in SI, from results.histories and the comparison model's), the head
kinematics it adds (`body_omega`, `head_kinematics`: angular velocity and acceleration, Euler
rates), the angle helpers (`continuous_euler`: Euler histories made continuous across the
+-90 deg pitch branch and 2 pi wraps; `body_euler`: a body's from qpos rows; `euler_rates`;
`direction`: a heading in words), and the report constants (DEG, IN, EULER, OMEGA). The
tables (tables.py) and plots (plots.py) read it.

Every report assumes evenly spaced rows (CSV rows every output interval, finite-difference
rates, CFC filters, ISO-MME channels). An error-controlled run (timestep = "auto") records
uneven accepted steps; `Record.of` resamples them onto the uniform grid of the scenario's
(nominal) timestep by cubic Hermite interpolation (vom_mj.sim.adaptive.resample) and keeps the
accepted steps in `steps` (the forcing deviation and the summary's step_control use them).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import mujoco
import numpy as np

from ..laws import kinematics as kin
from ..sim import comparison as cmp
from . import results

DEG = 180.0 / math.pi
IN = 0.0254
EULER = ("yaw", "pitch", "roll")
OMEGA = ("alpha", "beta", "gamma")


# ---------------------------------------------------------------------------------------------
# Angle helpers

def continuous_euler(e: np.ndarray) -> np.ndarray:
    """Yaw, pitch, roll histories (k, 3) made continuous: each sample takes whichever of the
    two equivalent ZYX triples (psi, theta, phi), (psi + pi, pi - theta, phi + pi), with 2 pi
    added where it helps, is nearest the previous sample."""
    e = np.asarray(e, dtype=float)
    out = e.copy()
    two_pi = 2 * math.pi
    for k in range(1, len(e)):
        prev = out[k - 1]
        best, dist = None, math.inf
        for cand in (e[k], np.array([e[k, 0] + math.pi, math.pi - e[k, 1], e[k, 2] + math.pi])):
            c = cand + two_pi * np.round((prev - cand) / two_pi)
            dd = float(np.sum((c - prev) ** 2))
            if dd < dist:
                best, dist = c, dd
        out[k] = best
    return out


def body_euler(m: mujoco.MjModel, qpos: np.ndarray, body: str = "head") -> np.ndarray:
    """Inertial yaw, pitch, roll (rad, Bowman: SPEC §2) of `body` at every row of qpos, made
    continuous (positions only: mj_kinematics on a scratch MjData)."""
    bid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, body)
    if bid < 0:
        raise ValueError(f"body = {body!r}: the model has no such body")
    d = mujoco.MjData(m)
    out = np.empty((len(qpos), 3))
    for k, q in enumerate(qpos):
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        out[k] = kin.euler_from_matrix(kin.bowman_matrix(d.xmat[bid]))
    return continuous_euler(out)


def euler_rates(euler: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """Euler-angle rates (psidot, thetadot, phidot) from body-frame angular velocity
    (alpha, beta, gamma): the inverse of kinematics.euler_rates_to_omega."""
    out = np.zeros_like(omega)
    for k, (ang, w) in enumerate(zip(euler, omega)):
        basis = np.column_stack([kin.euler_rates_to_omega(ang, u) for u in np.eye(3)])
        out[k] = np.linalg.solve(basis, w)
    return out


def direction(theta: float) -> str:
    """Bowman heading (rad; 0 front, +90 deg right) in words."""
    names = ["front", "front-right", "right", "back-right", "back", "back-left", "left",
             "front-left"]
    return names[int(((math.degrees(theta) + 22.5) % 360) // 45)]


# ---------------------------------------------------------------------------------------------
# The record of one run

@dataclass
class Record:
    """Everything a report needs: scenario, both models' simulations, trajectories and
    full-resolution histories (SI)."""

    scenario: object
    drive: object
    sim: object
    traj: object
    res: dict
    extra: dict
    deviation: dict
    csim: object = None
    ctraj: object = None
    cres: dict = field(default_factory=dict)
    cextra: dict = field(default_factory=dict)
    cols: dict = field(default_factory=dict)     # output columns, filled by write_all
    ccols: dict = field(default_factory=dict)
    steps: object = None    # an error-controlled run's accepted steps (traj: resampled)

    @classmethod
    def of(cls, prep, traj, ctraj=None) -> Record:
        steps = None
        if not traj.uniform:
            steps = traj
            traj = traj.resampled(prep.sim.m, uniform_grid(traj.time[0], traj.time[-1],
                                                           prep.scenario.timestep))
        res = results.histories(prep.sim, traj, every=1)
        extra = head_kinematics(res["time"], continuous_euler(res["euler"][:, -1]),
                                body_omega(prep.sim.m, traj, prep.sim.laws.layout.head))
        rec = cls(prep.scenario, prep.drive, prep.sim, traj, res, extra,
                  prep.forcing.deviation(prep.sim.m, steps if steps is not None else traj),
                  steps=steps)
        if ctraj is not None:
            rec.csim, rec.ctraj = prep.comparison, ctraj
            rec.cres = cmp.histories(prep.comparison, ctraj)
            rec.cextra = head_kinematics(rec.cres["time"], continuous_euler(rec.cres["head_euler"]),
                                         rec.cres["head_omega"])
        return rec


def uniform_grid(start: float, end: float, step: float) -> np.ndarray:
    """Times start, start + step, ... up to end (s), the last exactly end (a remainder
    shorter than step / 1000 joins the last interval)."""
    count = max(1, math.ceil((end - start) / step - 1e-3))
    grid = start + np.arange(count + 1) * step
    grid[-1] = end
    return grid


def body_omega(m: mujoco.MjModel, traj, body: int) -> np.ndarray:
    """Body-frame angular velocity (alpha, beta, gamma; rad/s) of a body at every step."""
    d = mujoco.MjData(m)
    jr = np.zeros((3, m.nv))
    out = np.zeros((len(traj.time), 3))
    for k in range(len(traj.time)):
        d.qpos[:] = traj.qpos[k]
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_jacBody(m, d, None, jr, body)
        out[k] = kin.bowman_axes(d.xmat[body]) @ (jr @ traj.qvel[k])
    return out


def head_kinematics(time, euler, omega) -> dict:
    """Head angular velocity and acceleration: body-frame components (alpha, beta, gamma) and
    their rates (the body-frame components of the angular acceleration, exactly, since
    w x w = 0), Euler-angle rates and accelerations. Rates of recorded quantities are
    second-order central differences over every integration step."""
    omega = np.asarray(omega)
    rates = euler_rates(euler, omega)
    return {
        "omega": omega,
        "omega_dot": np.gradient(omega, time, axis=0),
        "euler_rate": rates,
        "euler_acc": np.gradient(rates, time, axis=0),
    }


def _joint_names(res: dict) -> list[str]:
    """The joints named in a results dictionary ('joint1', 'nt', ..., 'length'), in order."""
    names = []
    for key in res:
        if "." in key and not key.startswith("neck."):
            j = key.split(".")[0]
            if j not in names:
                names.append(j)
    return names
