"""Simulation: build, set the initial state, integrate, record every step.

`Simulation` holds a compiled model, its laws and its data; `run` integrates with MuJoCo's RK4
and records the full state (qpos, qvel, act) at every step so no peak between output samples is
lost; with a `tolerance` (timestep = "auto") the steps are error-controlled (`integrate_auto`,
vom_mj.sim.adaptive: plugins/stepper/) and the rows are the accepted steps, non-uniform in
time, with their step history. A run that diverges stops with SimulationDiverged naming the
time and the cause.
`check_prescription` compares a run's forced coordinates with their prescription afterwards
(PrescriptionDeviation, a SimulationDiverged, beyond PRESCRIPTION_TOL).
"""

from __future__ import annotations

import contextlib
import threading
from dataclasses import dataclass

import mujoco
import numpy as np

from ..laws.reference import Laws, References
from ..model import mjcf as model_stage
from ..occupant.parameters import Occupant
from . import adaptive, constraints, timers
from . import state as state_stage


class SimulationDiverged(RuntimeError):
    """Integration produced a non-finite or runaway state."""

    def __init__(self, time: float, cause: str):
        super().__init__(f"simulation diverged at t = {time:.6g} s: {cause}")
        self.time = time
        self.cause = cause

    def __reduce__(self):  # picklable (sweep workers send failures back)
        return type(self), (self.time, self.cause)


class PrescriptionDeviation(SimulationDiverged):
    """A forced coordinate left its prescription by more than the tolerance: the step could
    not follow the forcing (a subclass of SimulationDiverged, so whatever handles a failed run
    handles this one). Attributes: coordinate, time (s), deviation and tolerance (SI: m or
    rad), prescribed and recorded q."""

    def __init__(self, coordinate: str, time: float, deviation: float, tolerance: float,
                 prescribed: float, recorded: float, where: str = "",
                 peak: float | None = None, peak_time: float | None = None):
        unit = "rad" if coordinate.split("_")[-1] in ("yaw", "pitch", "roll") else "m"
        largest = (f"; largest {peak:.3g} {unit} at t = {peak_time:.6g} s"
                   if peak is not None and peak_time is not None and peak_time != time else "")
        cause = (f"forced coordinate {coordinate} left its prescription by {deviation:.3g} "
                 f"{unit} (recorded {recorded:.9g}, prescribed {prescribed:.9g} {unit}"
                 f"{largest}); "
                 f"tolerance {tolerance:.3g} {unit}: the step cannot follow the forcing (take "
                 "a smaller timestep, or give a table with consistent q, qdot, qacc)")
        RuntimeError.__init__(self, f"{where + ': ' if where else ''}at t = {time:.6g} s: {cause}")
        self.time = time
        self.cause = cause
        self.coordinate = coordinate
        self.deviation = deviation
        self.tolerance = tolerance
        self.prescribed = prescribed
        self.recorded = recorded
        self.where = where
        self.peak = peak
        self.peak_time = peak_time

    def __reduce__(self):
        return type(self), (self.coordinate, self.time, self.deviation, self.tolerance,
                            self.prescribed, self.recorded, self.where, self.peak,
                            self.peak_time)


# Default tolerance of check_prescription: absolute, SI (m for x, y, z and the neck components,
# rad for yaw, pitch, roll), plus the same number relative to the coordinate's largest |q|.
PRESCRIPTION_TOL = 1e-6


def check_prescription(forcing, m: mujoco.MjModel, times, qpos=None, *,
                       tol: float = PRESCRIPTION_TOL, where: str = "") -> dict[str, float]:
    """Compare the recorded forced coordinates with their prescription at the recorded times.

    forcing: a vom_mj.sim.forcing.Forcing (its `dofs(m)` and `table(times)`); m: the model the run
    used (for the qpos addresses of the forced coordinates); times: a Trajectory (its time and
    qpos) or an array of times (k,) with qpos an array (k, m.nq) -- a sweep's recorded rows.
    tol: the largest allowed |q_recorded - q_prescribed| per coordinate, in SI (m for x, y, z,
    neck_x..z; rad for yaw, pitch, roll), applied as tol * (1 + max |q_prescribed|) (absolute
    for small motions, relative for large ones). Default PRESCRIPTION_TOL = 1e-6: the exact
    forcing follows an analytic or spline prescription to ~1e-9 (RK4 at the shipped steps), so
    a larger deviation means the step cannot follow it or the table's q, qdot, qacc disagree.

    Returns {coordinate: largest deviation (SI)}; raises PrescriptionDeviation naming the
    coordinate, the time and the size of the first worst deviation. Cost: one evaluation of
    the prescription on the times (vectorized) and one subtraction."""
    if qpos is None:
        times, qpos = times.time, times.qpos
    t = np.asarray(times, dtype=float)
    qpos = np.asarray(qpos, dtype=float)
    if qpos.ndim != 2 or qpos.shape[0] != t.size:
        raise ValueError(f"check_prescription: qpos of shape {qpos.shape} for {t.size} times")
    dofs = forcing.dofs(m)
    if not dofs or t.size == 0:
        return {}
    q, _, _ = forcing.table(t)
    out = {}
    worst = None
    for k, f in enumerate(dofs):
        err = np.abs(qpos[:, f.qpos] - f.offset - q[:, k])
        i = int(np.argmax(err))
        out[f.name] = float(err[i])
        limit = tol * (1.0 + float(np.max(np.abs(q[:, k]))))
        if not err[i] <= limit:  # NaN fails too
            bad = np.flatnonzero(~(err <= limit))
            first = int(bad[0])
            if worst is None or t[first] < worst[1]:
                worst = (f.name, float(t[first]), float(err[first]), limit,
                         float(q[first, k]), float(qpos[first, f.qpos] - f.offset),
                         float(err[i]), float(t[i]))
    if worst is not None:
        name, time, first_err, limit, pres, rec, peak, peak_time = worst
        raise PrescriptionDeviation(name, time, first_err, limit, pres, rec,
                                    where or getattr(forcing, "where", ""), peak, peak_time)
    return out


@dataclass
class Trajectory:
    """Recorded states: time (s), qpos, qvel, act, one row per step (t = 0 first). An
    error-controlled run (integrate_auto) also has qacc and act_dot per row (the derivatives,
    for vom_mj.sim.adaptive.resample) and its step history (adaptive.StepHistory); its rows
    are then not evenly spaced (`uniform` False) unless `resampled` onto a uniform grid."""

    time: np.ndarray
    qpos: np.ndarray
    qvel: np.ndarray
    act: np.ndarray
    qacc: np.ndarray | None = None
    act_dot: np.ndarray | None = None
    history: adaptive.StepHistory | None = None
    resampled_rows: bool = False

    @property
    def uniform(self) -> bool:
        """Whether the rows are evenly spaced as a fixed-step run's (or resampled so)."""
        return self.history is None or self.resampled_rows

    def resampled(self, m: mujoco.MjModel, times) -> Trajectory:
        """This error-controlled run's state at `times` (s), by cubic Hermite interpolation
        (adaptive.resample); the history is kept, qacc and act_dot are not."""
        steps = adaptive.Steps(self.time, self.qpos, self.qvel, self.act, self.qacc,
                               self.act_dot, self.history)
        qpos, qvel, act = adaptive.resample(m, steps, times)
        return Trajectory(np.asarray(times, dtype=float).copy(), qpos, qvel, act,
                          history=self.history, resampled_rows=True)


PATHS = ("plugin", "reference")


class _PluginLaws(Laws):
    """The reference laws of a plugin-path simulation, kept for reporting (results evaluate
    per-law outputs with them). The engine plugin applies the forces, so `install` hooks
    nothing; the elastic references are plugin config, so new references rebuild the model."""

    def __init__(self, sim: Simulation, m: mujoco.MjModel, occ: Occupant, refs: References):
        super().__init__(m, occ, refs)
        self._sim = sim

    def set_references(self, d: mujoco.MjData) -> References:
        refs = References.of(self.m, d, self.layout)
        self._sim._use_plugin(refs, d)
        return refs

    @contextlib.contextmanager
    def install(self):
        yield self


# Steps per mujoco.rollout call in `integrate`: the divergence checks and progress run between
# calls (a run that diverges goes on at most this many steps before it stops)
ROLLOUT_CHUNK = 500
_HOOKS = ("control", "passive", "act_dyn", "act_gain", "act_bias", "sensor", "contactfilter")
_FULL = mujoco.mjtState.mjSTATE_FULLPHYSICS
_USER = mujoco.mjtState.mjSTATE_USER
_rollers = threading.local()


def thread_rollout():
    """This thread's mujoco.rollout.Rollout, made once per thread: it runs on the calling
    thread and releases the GIL, so a Python thread pool runs rollouts side by side (the fixed
    steps here, a sweep's cases, the sensors at added rows)."""
    from mujoco import rollout

    if not hasattr(_rollers, "roller"):
        _rollers.roller = rollout.Rollout(nthread=0)
    return _rollers.roller


def python_hooks() -> bool:
    """Whether a Python callback is installed in MuJoCo (the reference laws, the Python
    forcing): then `integrate` steps from Python, one mj_step at a time."""
    return any(getattr(mujoco, f"get_mjcb_{name}")() is not None for name in _HOOKS)


def integrate(m: mujoco.MjModel, d: mujoco.MjData, steps: int, progress=None,
              what: str = "") -> Trajectory:
    """Take `steps` RK4 steps from the state in d (callbacks already installed), recording the
    state before the first and after every step; stop with SimulationDiverged on a non-finite
    or runaway state. `what` names the model in that message.

    Without Python callbacks (the plugin path with native forcing) the steps run in C,
    ROLLOUT_CHUNK at a time, in mujoco.rollout: mj_step's own steps, so the same numbers to the
    bit as the loop (tests/test_simulate_rollout.py), at 2.2-2.6x its speed on the 200 ms side
    crash; MuJoCo's reset on a bad acceleration is off meanwhile, so a divergence shows as the
    first non-finite row."""
    t = np.empty(steps + 1)
    qpos = np.empty((steps + 1, m.nq))
    qvel = np.empty((steps + 1, m.nv))
    act = np.empty((steps + 1, m.na))
    suffix = f" ({what})" if what else ""
    mujoco.mj_forward(m, d)
    t[0], qpos[0], qvel[0], act[0] = d.time, d.qpos, d.qvel, d.act
    with timers.paused():
        if python_hooks():
            _step_loop(m, d, steps, (t, qpos, qvel, act), progress, suffix)
        else:
            _step_rollout(m, d, steps, (t, qpos, qvel, act), progress, suffix)
    return Trajectory(t, qpos, qvel, act)


def _step_loop(m, d, steps, rows, progress, suffix) -> None:
    t, qpos, qvel, act = rows
    for k in range(1, steps + 1):
        mujoco.mj_step(m, d)
        if d.warning[mujoco.mjtWarning.mjWARN_BADQACC].number or not (
                np.all(np.isfinite(d.qvel)) and np.all(np.isfinite(d.act))):
            raise SimulationDiverged(float(t[k - 1]), "non-finite acceleration or state" + suffix)
        if np.max(np.abs(d.qvel)) > adaptive.VMAX:
            raise SimulationDiverged(float(d.time), "a velocity exceeded 1e5" + suffix)
        t[k], qpos[k], qvel[k], act[k] = d.time, d.qpos, d.qvel, d.act
        if progress is not None:
            progress(1)


def _step_rollout(m, d, steps, rows, progress, suffix) -> None:
    roller = thread_rollout()
    t, qpos, qvel, act = rows
    nq, nv, na = m.nq, m.nv, m.na
    state = np.empty(mujoco.mj_stateSize(m, _FULL))
    # the inputs held through the run (ctrl, qfrc_applied, xfrc_applied, mocap, ...), which
    # rollout takes as its controls rather than from mjData
    inputs = np.empty(mujoco.mj_stateSize(m, _USER))
    mujoco.mj_getState(m, d, inputs, _USER)
    flags = m.opt.disableflags
    m.opt.disableflags = flags | mujoco.mjtDisableBit.mjDSBL_AUTORESET
    try:
        k = 0
        while k < steps:
            n = min(ROLLOUT_CHUNK, steps - k)
            mujoco.mj_getState(m, d, state, _FULL)
            out, _ = roller.rollout(m, d, state[None], inputs[None, None], control_spec=_USER,
                                    nstep=n, initial_warmstart=d.qacc_warmstart[None])
            out = out[0]  # (n, state): time, qpos, qvel, act, ... after each step
            v, a = out[:, 1 + nq:1 + nq + nv], out[:, 1 + nq + nv:1 + nq + nv + na]
            bad = ~(np.isfinite(v).all(axis=1) & np.isfinite(a).all(axis=1))
            fast = np.abs(np.where(bad[:, None], 0.0, v)).max(axis=1, initial=0.0) > adaptive.VMAX
            if bad.any() or fast.any():
                i = int(np.argmax(bad | fast))
                if bad[i]:
                    before = t[k] if i == 0 else out[i - 1, 0]
                    raise SimulationDiverged(float(before),
                                             "non-finite acceleration or state" + suffix)
                raise SimulationDiverged(float(out[i, 0]), "a velocity exceeded 1e5" + suffix)
            span = slice(k + 1, k + 1 + n)
            t[span], qpos[span], qvel[span], act[span] = out[:, 0], out[:, 1:1 + nq], v, a
            k += n
            if progress is not None:
                progress(n)
    finally:
        m.opt.disableflags = flags


def integrate_auto(m: mujoco.MjModel, d: mujoco.MjData, duration: float,
                   tolerance: float = adaptive.DEFAULT_TOLERANCE, progress=None,
                   what: str = "", **options) -> Trajectory:
    """Integrate for `duration` s from the state in d with error-controlled RK4 steps (C:
    plugins/stepper/stepper.c; the model's plugins and no Python callback), recording the
    start and every accepted step with qacc, act_dot and the step history. tolerance:
    dimensionless, adaptive.TOLERANCE_RANGE (ValueError outside it). options: those of
    adaptive.run_adaptive (h0, h_max, h_min, fixed, force_reject, max_steps). progress(k) gets
    the number of m.opt.timestep steps' worth of time covered. SimulationDiverged names the
    time when the step falls below h_min, a state turns non-finite or runs away."""
    if not duration > 0:
        raise ValueError(f"duration = {duration!r}: allowed range is > 0 s")
    h = m.opt.timestep
    tick = None if progress is None else (lambda seconds: progress(round(seconds / h)))
    try:
        s = adaptive.run_adaptive(m, d, d.time + duration, tolerance, progress=tick, **options)
    except adaptive.StepFailure as exc:
        raise SimulationDiverged(exc.time, exc.cause + (f" ({what})" if what else "")) from None
    return Trajectory(s.time, s.qpos, s.qvel, s.act, s.qacc, s.act_dot, s.history)


class Simulation:
    """One occupant on one compiled model, its laws and its data.

    path: "plugin" (default) applies the laws in the C engine plugin (vom_mj.model.plugin; the model
    is self-contained MJCF), "reference" with the Python reference (vom_mj.laws.reference callbacks).
    Both give the same motion; `laws` is a physics.Laws on either path for per-law reporting.
    On the plugin path the elastic references are part of the model: `laws.set_references(d)`
    rebuilds `m` and `d` (the state is kept).
    forcing: optional object with `install(sim)` returning a context manager (vom_mj.sim.forcing).
    forcing_path: how a vom_mj.sim.forcing.Forcing is imposed on the plugin path: "native" (default
    there) in the C plugin vom.forcing (vom_mj.model.plugin.add_forcing: the model carries the
    prescription and no Python callback runs; `forcing_outputs` are the actuator_force
    addresses of the forcing actuators), or "python" (mjcb_control, as on the reference path,
    which always uses it). forcing_horizon: time (s) up to which the native model tabulates
    the prescription; `run` rebuilds the model (state kept) when it goes further.
    tolerance: None (default) steps of `timestep`; a number: error-controlled steps
    (integrate_auto; timestep is then the first step tried and the step of the comparison
    and reports' grids), needing path "plugin" and native forcing (the stepper runs in C with
    no Python callback); a native forcing's prescriptions are then tabulated at
    adaptive.knot_spacing.
    """

    def __init__(self, occ: Occupant, posture: state_stage.Posture | None = None,
                 root: int = 1, root_joint: str = "free", timestep: float = 1e-4,
                 equilibrium: state_stage.Posture | None = None, forcing=None,
                 path: str = "plugin", forcing_path: str | None = None,
                 forcing_horizon: float = 0.0, tolerance: float | None = None):
        if path not in PATHS:
            raise ValueError(f"path = {path!r}: allowed values are {', '.join(PATHS)}")
        self.forcing_native = _native_forcing(path, forcing, forcing_path)
        if tolerance is not None:
            tolerance = adaptive.check_tolerance(tolerance)
            if path != "plugin" or (forcing is not None and not self.forcing_native):
                raise ValueError("tolerance (timestep = 'auto'): error-controlled steps run in C "
                                 "and need path = 'plugin' with native forcing (got path = "
                                 f"{path!r}, forcing_path = {forcing_path!r})")
        self.tolerance = tolerance
        self.forcing_outputs = None
        self._horizon = float(forcing_horizon)
        self.occ = occ
        self.path = path
        self._options = {"root": root, "root_joint": root_joint, "timestep": timestep}
        # The reference-path model; on the plugin path only to take the elastic references.
        self.m = model_stage.build_model(occ, drawn=False, **self._options)
        self.d = mujoco.MjData(self.m)
        self.laws = Laws(self.m, occ)
        self.forcing = forcing
        self.posture = posture or state_stage.Posture.upright(occ)
        if equilibrium is not None:
            state_stage.apply(self.m, self.d, occ, equilibrium)
            self.laws.refs = References.of(self.m, self.d, self.laws.layout)
        state_stage.apply(self.m, self.d, occ, self.posture)
        if equilibrium is None:
            self.laws.set_references(self.d)
        if path == "plugin":
            self._use_plugin(self.laws.refs, self.d)

    def _use_plugin(self, refs: References, src: mujoco.MjData) -> None:
        """Compile the plugin-path model for these references; carry the state of `src` over."""
        spec = self._spec("plugin", refs)
        if self.forcing_native:
            from ..model.plugin import add_forcing, forcing_outputs

            add_forcing(spec, self.forcing, self._horizon, model=self.m,
                        spacing=None if self.tolerance is None else adaptive.knot_spacing)
        m = spec.compile()
        if self.forcing_native:
            self.forcing_outputs = forcing_outputs(m)
        d = mujoco.MjData(m)
        d.qpos[:], d.qvel[:], d.act[:], d.time = src.qpos, src.qvel, src.act, src.time
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        self.m, self.d = m, d
        self.laws = _PluginLaws(self, m, self.occ, refs)

    def _install_laws(self):
        """The context that hooks the reference laws into MuJoCo (nothing on the plugin path:
        the model carries them); a subclass adds its own (vom_mj.sim.vehicle: the contacts)."""
        return self.laws.install()

    def _spec(self, forces: str, refs: References | None, drawn: bool = False) -> mujoco.MjSpec:
        """The MjSpec of this simulation's model (vom_mj.model.mjcf.build_spec with its options;
        drawn: with the cameras, light and neck tendon only pictures use, which the simulation
        leaves out); a subclass adds to it (vom_mj.sim.vehicle: the vehicle, belts, contacts)."""
        return model_stage.build_spec(self.occ, forces=forces, refs=refs, drawn=drawn,
                                      **self._options)

    def _cover(self, end: float) -> None:
        """Native forcing: make the model's tables reach time `end` (rebuild, state kept)."""
        if self.forcing_native and end > self._horizon + 1e-12:
            applied, xfrc = self.d.qfrc_applied.copy(), self.d.xfrc_applied.copy()
            self._horizon = float(end)
            self._use_plugin(self.laws.refs, self.d)
            self.d.qfrc_applied[:], self.d.xfrc_applied[:] = applied, xfrc

    @contextlib.contextmanager
    def installed(self):
        with contextlib.ExitStack() as stack:
            stack.enter_context(self._install_laws())
            if self.forcing is not None and self.forcing_native:
                # the model imposes it; only the start is checked here (the plugin would warn)
                self._cover(self.d.time)
                if self.d.time == 0.0:
                    self.forcing.check_initial(self.m, self.d)
            elif self.forcing is not None:
                stack.enter_context(self.forcing.install(self))
            yield

    def forward(self) -> None:
        with self.installed():
            mujoco.mj_forward(self.m, self.d)

    def run(self, duration: float, progress=None, **options) -> Trajectory:
        """Integrate for `duration` seconds from the current state; record every step (with a
        tolerance: every accepted step; options go to integrate_auto)."""
        if not duration > 0:
            raise ValueError(f"duration = {duration!r}: allowed range is > 0 s")
        if self.tolerance is not None:
            self._cover(self.d.time + duration)
            with self.installed(), constraints.skipped(self.m):
                return integrate_auto(self.m, self.d, duration, self.tolerance, progress,
                                      **options)
        self._cover(self.d.time + round(duration / self.m.opt.timestep) * self.m.opt.timestep)
        with self.installed(), constraints.skipped(self.m):
            return integrate(self.m, self.d, round(duration / self.m.opt.timestep), progress)

    def set_state(self, qpos, qvel, act, time=0.0) -> None:
        self.d.qpos[:], self.d.qvel[:], self.d.act[:] = qpos, qvel, act
        self.d.time = time


_SCRATCH = threading.local()


def kinematic_data(m: mujoco.MjModel) -> mujoco.MjData:
    """This thread's MjData of a kinematic_model (making one costs ~0.4 ms); every user sets
    the whole state it reads (state.apply resets it first)."""
    datas = getattr(_SCRATCH, "datas", None)
    if datas is None or len(datas) > 64:
        datas = _SCRATCH.datas = {}
    hit = datas.get(id(m))
    if hit is None or hit[0] is not m:
        hit = datas[id(m)] = (m, mujoco.MjData(m))
    return hit[1]


FORCING_PATHS = ("native", "python")


def _native_forcing(path: str, forcing, forcing_path: str | None) -> bool:
    """Whether the forcing runs in the C plugin vom.forcing (see Simulation)."""
    if forcing_path is not None and forcing_path not in FORCING_PATHS:
        raise ValueError(f"forcing_path = {forcing_path!r}: allowed values are "
                         f"{', '.join(FORCING_PATHS)}")
    can = forcing is not None and hasattr(forcing, "native_tables")
    if forcing_path == "native" and not (can and path == "plugin"):
        raise ValueError("forcing_path = 'native' needs path = 'plugin' and a "
                         "vom_mj.sim.forcing.Forcing (got path = "
                         f"{path!r}, forcing {type(forcing).__name__})")
    return can and path == "plugin" and forcing_path != "python"
