"""Error-controlled steps: the ctypes binding of the C stepper and its Python side.

`run_adaptive` integrates a compiled model (its plugins loaded: vom.occupant, vom.forcing)
from the state in its mjData with an embedded pair of plugins/stepper/stepper.c (Dormand-Prince
5(4) by default, or RK4 with a third-order FSAL estimate; each step chosen from an error
estimate, rejected steps retried; the stages are MuJoCo's mj_forwardSkip and mj_integratePos;
forced coordinates put back on their prescription after each step), returning every accepted
step (`Steps`: time, qpos, qvel,
act and their derivatives qacc, act_dot, the step history). `resample` puts such rows onto any
times by cubic Hermite interpolation with the recorded derivatives (ball and free joint
quaternions by a rotation vector relative to each interval's start), for reports that assume
uniform rows. `check_tolerance` refuses tolerances outside TOLERANCE_RANGE, naming the key.

Units: times and steps in s; the tolerance is dimensionless (stepper.c: each component's local
error at most tol (1 + |value|) in SI, positions absolute; by default the root mean square of
these ratios is held to 1). The C function releases the GIL (ctypes), so Python threads may run
several such integrations side by side, one MjData each.
"""

from __future__ import annotations

import ctypes
import math
import threading
import time
from dataclasses import dataclass

import mujoco
import numpy as np

from ..model.registration import library_path, load
from . import timers

# Chosen with scripts/step_accuracy.py: every library scenario's head angles within 0.01 deg of
# a fixed h = 0.025 ms run (README, "timestep = auto"). `frontal`, the most sensitive, sets it:
# 0.0096 deg at 3e-7, 0.005-0.018 deg at 1e-7 (by small changes of the step control), 0.0058 at
# 5e-8 and 0.0059 at 3e-8 (the 25 us run itself is 0.0037 deg from a 12.5 us one)
DEFAULT_TOLERANCE = 5e-8
# Allowed tolerances: below 1e-12 round-off in the estimate dominates (steps collapse to h_min);
# above 1e-2 the estimate no longer describes the error (a stop entry can be stepped over).
TOLERANCE_RANGE = (1e-12, 1e-2)
H_MAX = 2e-3        # s: largest step (a 2 ms step still resolves the 80 ms pulses' rise)
H_MIN = 1e-9        # s: below this the run stops (SimulationDiverged naming the time)
SAFETY, GROW, SHRINK = 0.9, 5.0, 0.2
VMAX = 1e5          # runaway velocity (m/s, rad/s), as vom_mj.sim.simulate.integrate
CHUNK = 4096        # rows per call into C; the arrays grow by this many
MAX_STEPS = 10_000_000  # accepted steps a run may record (as the scenarios' MAX_STEPS)
# Knot spacing (s) at which vom_mj.model.plugin.add_forcing samples prescriptions for variable
# steps (`knot_spacing`): the C forcing interpolates qacc linearly between knots, which steps
# that fall between knots see.
# FORCING_SPACING, for measured motion (smoothing splines of sled data), the vehicle pulses
# (corners: sled-30mph's head angles 0.0088 deg off h = 6.25 us at 10 us knots, 0.013 at 25 us)
# and any prescription not marked smooth: measured with scripts/step_accuracy.py --spacing on
# nbdl-12g (the roughest prescription) at the default tolerance: 25 us took 6,200 steps (the
# estimate fought the interpolation), 10 us 2,000, 5 us 1,700 at twice the table size;
# check_prescription's deviation 7e-12, 1e-13, 9e-15 (the stepper puts forced coordinates back
# on the prescription after each step; without that it drifted to 2.6e-5 at 25 us).
# ANALYTIC_SPACING, for functions marked smooth (sim.prescription.Function(smooth=True): the
# library's side, frontal and oblique excitations, oscillator responses and rolls): each of
# those scenarios' head angles within 0.0030 deg of h = 25 us at 25 us knots (0.0042 at 10 us:
# frontal; at 50 us frontal reached 0.0080), with the same steps, and the tables 2.5x smaller
# (their sampling was 40% of a side sweep case's set-up)
FORCING_SPACING = 1e-5
ANALYTIC_SPACING = 2.5e-5


def knot_spacing(prescription) -> float:
    """The knot spacing (s) of a sampled prescription for variable steps (see above)."""
    from .prescription import Function

    smooth = isinstance(prescription, Function) and prescription.smooth
    return ANALYTIC_SPACING if smooth else FORCING_SPACING

# The error ratio over the components: largest, or root mean square (the default: at equal
# head-angle accuracy it took ~30% fewer steps than the largest on `side` with rk43)
NORMS = ("max", "rms")
DEFAULT_NORM = 1
# The embedded pairs (stepper.h VOM_METHOD_*): RK4 with a third-order FSAL estimate, and
# Dormand-Prince 5(4), the default: at 0.01 deg it needed about half the evaluations of rk43 on
# `side` and a third on `frontal` (rk43 at 1e-8: 3,100 steps and still 0.02 deg off), and its
# estimate sees the forcing's time dependence (rk43's cannot: stepper.c)
METHODS = ("rk43", "dp54")
DEFAULT_METHOD = "dp54"
EVALUATIONS = {"rk43": 4, "dp54": 6}  # mj_forwardSkip calls per try (FSAL)
DONE, FULL, TOO_SMALL, NONFINITE, RUNAWAY, BADARGS = range(6)


class StepFailure(RuntimeError):
    """The stepper stopped before the end: time (s) and cause (vom_mj.sim.simulate turns it
    into SimulationDiverged)."""

    def __init__(self, time: float, cause: str):
        super().__init__(f"t = {time:.6g} s: {cause}")
        self.time = time
        self.cause = cause


class _Stepper(ctypes.Structure):
    """Mirror of VomStepper (plugins/stepper/stepper.h); its size is checked against C's."""

    _fields_ = [("t_end", ctypes.c_double), ("tol", ctypes.c_double),
                ("h_min", ctypes.c_double), ("h_max", ctypes.c_double),
                ("safety", ctypes.c_double), ("grow", ctypes.c_double),
                ("shrink", ctypes.c_double), ("vmax", ctypes.c_double),
                ("capacity", ctypes.c_int), ("fixed", ctypes.c_int),
                ("force_reject", ctypes.c_int), ("norm", ctypes.c_int),
                ("method", ctypes.c_int), ("pi", ctypes.c_int),
                ("h", ctypes.c_double),
                ("rows", ctypes.c_int), ("rejected", ctypes.c_int),
                ("status", ctypes.c_int), ("err_index", ctypes.c_int),
                ("fail_time", ctypes.c_double), ("err_last", ctypes.c_double),
                ("err_prev", ctypes.c_double)]


_LIB = None
_LIB_LOCK = threading.Lock()
_P = ctypes.POINTER(ctypes.c_double)


def _library():
    """The plugin library's stepper entry (loaded once; the plugins registered first)."""
    global _LIB
    with _LIB_LOCK:
        if _LIB is None:
            load()
            lib = ctypes.CDLL(str(library_path()))
            fn = lib.vom_step_adaptive
            fn.restype = ctypes.c_int
            fn.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.POINTER(_Stepper),
                           _P, _P, _P, _P, _P, _P, _P, ctypes.POINTER(ctypes.c_int), _P]
            if lib.vom_stepper_size() != ctypes.sizeof(_Stepper):
                raise RuntimeError("plugins/stepper/stepper.h and vom_mj/sim/adaptive.py "
                                   "disagree on VomStepper's layout; rebuild (make install)")
            _LIB = fn
        return _LIB


def check_tolerance(value, key: str = "tolerance", where: str = "") -> float:
    """The tolerance as a float; ValueError naming `key` (and `where`) and TOLERANCE_RANGE
    unless it is a number inside it."""
    lo, hi = TOLERANCE_RANGE
    ok = (not isinstance(value, bool) and isinstance(value, (int, float))
          and math.isfinite(float(value)) and lo <= float(value) <= hi)
    if not ok:
        prefix = f"{where}: " if where else ""
        raise ValueError(f"{prefix}{key} = {value!r}: allowed range is [{lo:g}, {hi:g}] (the "
                         "error-controlled step's relative tolerance, a number)")
    return float(value)


@dataclass
class StepHistory:
    """Per accepted step: the step taken h (s) and the rejected tries before it; totals."""

    h: np.ndarray
    rejected: np.ndarray
    tolerance: float

    @property
    def accepted(self) -> int:
        return int(self.h.size)

    @property
    def rejections(self) -> int:
        return int(self.rejected.sum())

    def summary(self) -> dict:
        """JSON-ready totals: accepted and rejected steps, smallest/largest/median step (s)."""
        h = self.h if self.h.size else np.zeros(1)
        return {"tolerance": self.tolerance, "accepted_steps": self.accepted,
                "rejected_steps": self.rejections, "h_min_s": float(h.min()),
                "h_max_s": float(h.max()), "h_median_s": float(np.median(h))}


@dataclass
class Steps:
    """Accepted steps, the start first: time (k,) s, qpos (k, nq), qvel and qacc (k, nv),
    act and act_dot (k, na); history (k - 1 steps); c_seconds: wall time spent inside the C
    stepper (s; the rest of run_adaptive is Python: arrays, chunks, concatenation);
    sensordata (k, nsensordata): the model's sensors at each row, when asked for."""

    time: np.ndarray
    qpos: np.ndarray
    qvel: np.ndarray
    act: np.ndarray
    qacc: np.ndarray
    act_dot: np.ndarray
    history: StepHistory
    c_seconds: float = 0.0
    sensordata: np.ndarray | None = None


def run_adaptive(m: mujoco.MjModel, d: mujoco.MjData, t_end: float,
                 tolerance: float = DEFAULT_TOLERANCE, *, h0: float | None = None,
                 h_max: float = H_MAX, h_min: float = H_MIN, fixed: bool = False,
                 force_reject: int = -1, max_steps: int = MAX_STEPS, norm: str = NORMS[DEFAULT_NORM],
                 method: str = DEFAULT_METHOD, pi: bool = False, progress=None,
                 sensors: bool = False) -> Steps:
    """Integrate from the state in d to t_end (s) with error-controlled RK4 steps (fixed=True:
    steps of h0 with the same stages and no control). h0: the first step to try (default
    m.opt.timestep). sensors: also record the model's sensors at every row (Steps.sensordata;
    computed in C after each accepted step, so peaks can be taken from every step).
    force_reject: tests only, reject accepted step number k once (retried with the same
    step). progress(seconds) gets the simulated time covered by each chunk. Raises
    StepFailure (time, cause) when the step falls below h_min, a state turns non-finite or a
    velocity passes VMAX, and when more than max_steps steps are needed. On return d holds
    the end state, its forward dynamics computed (sensors skipped)."""
    check_tolerance(tolerance)
    fn = _library()
    nq, nv, na = m.nq, m.nv, m.na
    h = float(h0 if h0 is not None else m.opt.timestep)
    s = _Stepper(t_end=float(t_end), tol=float(tolerance), h_min=float(h_min),
                 h_max=float(h_max), safety=SAFETY, grow=GROW, shrink=SHRINK, vmax=VMAX,
                 capacity=0, fixed=int(bool(fixed)), force_reject=int(force_reject),
                 norm=NORMS.index(norm), method=METHODS.index(method), pi=int(bool(pi)),
                 h=h)
    mujoco.mj_forward(m, d)
    first = (np.array([d.time]), d.qpos[None].copy(), d.qvel[None].copy(), d.act[None].copy(),
             d.qacc[None].copy(), d.act_dot[None].copy())
    parts = [first]
    ns = m.nsensordata if sensors else 0
    sensed = [d.sensordata[None].copy()] if sensors else []
    hs, rej = [], []
    total, c_seconds = 0, 0.0
    while True:
        cap = min(CHUNK if total < 8 * CHUNK else 4 * CHUNK, max_steps - total)
        if cap <= 0:
            raise StepFailure(float(d.time), f"more than {max_steps} accepted steps needed "
                                             f"(tolerance {tolerance:g}); raise the tolerance "
                                             "or shorten the run")
        arrays = (np.empty(cap), np.empty((cap, nq)), np.empty((cap, nv)), np.empty((cap, na)),
                  np.empty((cap, nv)), np.empty((cap, na)))
        hist_h, hist_r = np.empty(cap), np.empty(cap, dtype=np.intc)
        rows_s = np.empty((cap, ns)) if sensors else None
        s.capacity = cap
        t_start = float(d.time)
        pointers = [a.ctypes.data_as(_P) for a in arrays]
        rows_h, rows_r = hist_h.ctypes.data_as(_P), hist_r.ctypes.data_as(ctypes.POINTER(ctypes.c_int))
        clock = time.perf_counter()
        with timers.paused():
            status = fn(m._address, d._address, ctypes.byref(s), *pointers, rows_h, rows_r,
                        rows_s.ctypes.data_as(_P) if ns else None)
        c_seconds += time.perf_counter() - clock
        k = s.rows
        parts.append(tuple(a[:k] for a in arrays))
        hs.append(hist_h[:k])
        rej.append(hist_r[:k])
        if sensors:
            sensed.append(rows_s[:k])
        total += k
        if s.force_reject >= 0:
            s.force_reject = -1 if k > s.force_reject else s.force_reject - k
        if progress is not None:
            progress(float(d.time) - t_start)
        if status == DONE:
            break
        if status == FULL:
            continue
        cause = {TOO_SMALL: f"the error-controlled step fell below {h_min:g} s (error "
                            f"{s.err_last:.3g} of the tolerance {tolerance:g} at the smallest "
                            "step): the motion is not smooth here",
                 NONFINITE: "non-finite acceleration or state at the smallest step",
                 RUNAWAY: f"a velocity exceeded {VMAX:g}",
                 BADARGS: "bad stepper options"}.get(status, f"stepper status {status}")
        raise StepFailure(float(s.fail_time), cause)
    cols = [np.concatenate([p[i] for p in parts]) for i in range(6)]
    history = StepHistory(np.concatenate(hs), np.concatenate(rej).astype(int), float(tolerance))
    return Steps(*cols, history=history, c_seconds=c_seconds,
                 sensordata=np.concatenate(sensed) if sensors else None)


# ---------------------------------------------------------------------------------------------
# Resampling: cubic Hermite with the recorded derivatives

def _quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack([aw * bw - ax * bx - ay * by - az * bz,
                     aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw], axis=-1)


def _quat_log(q: np.ndarray) -> np.ndarray:
    """Rotation vector (rad) of unit quaternions (w, x, y, z), the shorter way round."""
    q = np.where(q[..., :1] < 0, -q, q)
    v = q[..., 1:]
    s = np.linalg.norm(v, axis=-1)
    angle = 2.0 * np.arctan2(s, q[..., 0])
    scale = np.where(s > 1e-300, angle / np.where(s > 1e-300, s, 1.0), 2.0)
    return v * scale[..., None]


def _quat_exp(r: np.ndarray) -> np.ndarray:
    a = np.linalg.norm(r, axis=-1)
    half = 0.5 * a
    k = np.where(a > 1e-300, np.sin(half) / np.where(a > 1e-300, a, 1.0), 0.5)
    return np.concatenate([np.cos(half)[..., None], r * k[..., None]], axis=-1)


def _jr_inv(theta: np.ndarray, w: np.ndarray) -> np.ndarray:
    """d theta / dt for q = q0 exp(theta) turning at body angular velocity w: the inverse right
    Jacobian of SO(3), J_r^-1(theta) w = w + theta x w / 2 + c theta x (theta x w)."""
    a = np.linalg.norm(theta, axis=-1)
    small = a < 1e-4
    safe = np.where(small, 1.0, a)
    c = np.where(small, 1.0 / 12.0 + a * a / 720.0,
                 1.0 / safe**2 - (1.0 + np.cos(safe)) / (2.0 * safe * np.sin(safe)))
    tw = np.cross(theta, w)
    return w + 0.5 * tw + c[..., None] * np.cross(theta, tw)


def _hermite(s, h, y0, d0, y1, d1):
    s = s[:, None]
    h = h[:, None]
    s2, s3 = s * s, s * s * s
    return ((2 * s3 - 3 * s2 + 1) * y0 + (s3 - 2 * s2 + s) * h * d0
            + (-2 * s3 + 3 * s2) * y1 + (s3 - s2) * h * d1)


def _coordinates(m: mujoco.MjModel) -> tuple[np.ndarray, ...]:
    """(qpos, dof) addresses of the coordinates resample interpolates with their rate (hinges,
    slides, free joints' positions) and the (qpos, dof) starts of the quaternions (ball and
    free joints: 4 qpos, 3 dofs each)."""
    free, ball = int(mujoco.mjtJoint.mjJNT_FREE), int(mujoco.mjtJoint.mjJNT_BALL)
    lin_q, lin_v, quat_q, quat_v = [], [], [], []
    for j in range(m.njnt):
        kind, qa, va = int(m.jnt_type[j]), int(m.jnt_qposadr[j]), int(m.jnt_dofadr[j])
        if kind == free:
            lin_q += range(qa, qa + 3)
            lin_v += range(va, va + 3)
            qa, va = qa + 3, va + 3
        if kind in (free, ball):
            quat_q.append(qa)
            quat_v.append(va)
        else:
            lin_q.append(qa)
            lin_v.append(va)
    return tuple(np.array(a, dtype=int) for a in (lin_q, lin_v, quat_q, quat_v))


def resample(m: mujoco.MjModel, steps: Steps, times) -> tuple[np.ndarray, ...]:
    """(qpos, qvel, act) of accepted steps at `times` (s, inside [time[0], time[-1]]): cubic
    Hermite per interval from the values and the derivatives at its ends (qpos with qvel,
    qvel with qacc, act with act_dot, clamped to actrange where limited); a ball or free
    joint's quaternion as q0 exp(theta(t)), theta Hermite from 0 to log(q0^-1 q1) with the
    body angular velocities mapped by the inverse right Jacobian. Exact at the steps'
    times; error O(h^4) in between for smooth motion."""
    t = np.asarray(steps.time, dtype=float)
    x = np.asarray(times, dtype=float)
    if t.size < 2:
        return steps.qpos[:1].repeat(x.size, 0), steps.qvel[:1].repeat(x.size, 0), \
            steps.act[:1].repeat(x.size, 0)
    if x.size and (x.min() < t[0] - 1e-12 or x.max() > t[-1] + 1e-12):
        raise ValueError(f"resample: times [{x.min():.6g}, {x.max():.6g}] s outside the "
                         f"steps' [{t[0]:.6g}, {t[-1]:.6g}] s")
    i = np.clip(np.searchsorted(t, x, side="right") - 1, 0, t.size - 2)
    h = t[i + 1] - t[i]
    s = np.clip((x - t[i]) / h, 0.0, 1.0)
    qv, qa = steps.qvel, steps.qacc
    qvel = _hermite(s, h, qv[i], qa[i], qv[i + 1], qa[i + 1])
    act = _hermite(s, h, steps.act[i], steps.act_dot[i], steps.act[i + 1], steps.act_dot[i + 1])
    for a in range(m.nu):
        adr, num = int(m.actuator_actadr[a]), int(m.actuator_actnum[a])
        if adr >= 0 and m.actuator_actlimited[a]:
            lo, hi = m.actuator_actrange[a]
            act[:, adr:adr + num] = np.clip(act[:, adr:adr + num], lo, hi)
    qpos = np.empty((x.size, m.nq))
    q0, q1 = steps.qpos[i], steps.qpos[i + 1]
    # every joint of a kind at once (the same numbers as joint by joint: element-wise)
    lin_q, lin_v, quat_q, quat_v = _coordinates(m)
    if lin_q.size:       # hinges, slides and free joints' positions: Hermite with qvel
        qpos[:, lin_q] = _hermite(s, h, q0[:, lin_q], qv[i][:, lin_v], q1[:, lin_q],
                                  qv[i + 1][:, lin_v])
    if quat_q.size:      # ball and free joints' quaternions: q0 exp(theta(t))
        cols, dofs = quat_q[:, None] + np.arange(4), quat_v[:, None] + np.arange(3)
        a0, a1 = q0[:, cols], q1[:, cols]                    # (k, joints, 4)
        a0 = a0 / np.linalg.norm(a0, axis=-1)[..., None]
        conj = a0 * np.array([1.0, -1.0, -1.0, -1.0])
        theta1 = _quat_log(_quat_mul(conj, a1 / np.linalg.norm(a1, axis=-1)[..., None]))
        w0, w1 = qv[i][:, dofs], qv[i + 1][:, dofs]           # (k, joints, 3)
        flat = (theta1.shape[0], 3 * theta1.shape[1])     # _hermite takes (k, columns)
        theta = _hermite(s, h, np.zeros(flat), w0.reshape(flat), theta1.reshape(flat),
                         _jr_inv(theta1, w1).reshape(flat)).reshape(theta1.shape)
        qpos[:, cols] = _quat_mul(a0, _quat_exp(theta))
    return qpos, qvel, act
