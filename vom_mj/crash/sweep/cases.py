"""One case: built (from the sweep's settings of its index), rolled out with mujoco.rollout
on this thread, checked (divergence, a forced coordinate off its prescription) and summarised
(summarize: head and neck peaks, per-law peak moments) into its table row (run_case). MuJoCo
warnings raised during a case go to its failure reason (_warning)."""

from __future__ import annotations

import contextlib
import threading

import mujoco
import numpy as np

from ...sim import adaptive, constraints
from ...sim.simulate import thread_rollout
from . import between, compiled, vehicle
from .scenarios import FULL, SENSOR_PREFIX, CaseSetup, full_states, scenario_object
from .spec import Sweep


class CaseFailed(RuntimeError):
    pass


MAX_SPEED = adaptive.VMAX  # the runaway bound of simulate.Simulation.run and the stepper


def _check_trajectory(m: mujoco.MjModel, states: np.ndarray) -> None:
    """Raise CaseFailed at the first recorded state (row k: time k h) that is non-finite or
    runs away."""
    qvel = states[:, 1 + m.nq:1 + m.nq + m.nv]
    bad_finite = ~np.all(np.isfinite(states), axis=1)
    bad_speed = np.any(np.abs(qvel) > MAX_SPEED, axis=1)
    bad = bad_finite | bad_speed
    if np.any(bad):
        k = int(np.argmax(bad))
        t = k * m.opt.timestep
        cause = ("non-finite acceleration or state" if bad_finite[k]
                 else f"a velocity exceeded {MAX_SPEED:g}")
        raise CaseFailed(f"simulation diverged at t = {t:.6g} s: {cause}")


def _check_forced(forcing, m: mujoco.MjModel, states: np.ndarray,
                  tol: float | None = None) -> None:
    """Raise CaseFailed when a forced coordinate left its prescription (vom_mj.sim.simulate.
    check_prescription, its tolerance unless `tol`) anywhere along the recorded states."""
    from ...sim.simulate import PrescriptionDeviation, check_prescription

    extra = {} if tol is None else {"tol": tol}
    try:
        check_prescription(forcing, m, states[:, 0], states[:, 1:1 + m.nq], **extra)
    except PrescriptionDeviation as exc:
        raise CaseFailed(str(exc)) from None


def _check_model(setup: CaseSetup, states: np.ndarray) -> None:
    """Raise CaseFailed where the case's own check (CaseSetup.check: a vehicle's contact
    depths) refuses the recorded states."""
    from ...sim.simulate import SimulationDiverged

    if setup.check is None:
        return
    try:
        setup.check(states)
    except SimulationDiverged as exc:
        raise CaseFailed(str(exc)) from None


def _sensor(m: mujoco.MjModel, sensors: np.ndarray, name: str) -> np.ndarray:
    sid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SENSOR, SENSOR_PREFIX + name)
    adr, dim = int(m.sensor_adr[sid]), int(m.sensor_dim[sid])
    return sensors[:, adr:adr + dim]


def _bowman_euler(quat: np.ndarray) -> np.ndarray:
    """Bowman yaw, pitch, roll (k, 3) from MuJoCo quaternions (k, 4; w first) of a body in a
    reference body's frame: the rotation C R C read as intrinsic z-y-x (kinematics.relative_euler)."""
    from scipy.spatial.transform import Rotation

    # C = diag(1, -1, -1) is a half turn about x: C R C turns R's axis (x, y, z) into
    # (x, -y, -z), so its quaternion is (w, x, -y, -z) (scipy wants the scalar last).
    w, x, y, z = quat.T
    return Rotation.from_quat(np.column_stack([x, -y, -z, w])).as_euler("ZYX")


def _peak(time: np.ndarray, values: np.ndarray) -> tuple[float, float]:
    k = int(np.argmax(values))
    return float(values[k]), float(time[k])


def channels(setup: CaseSetup, states: np.ndarray, sensors: np.ndarray,
             moments: str = "auto") -> dict[str, np.ndarray]:
    """Every quantity the summary reduces, one value per row of states and sensors: |omega|
    (head_omega), |alpha|, |beta|, |gamma| (head_omega_<roll|pitch|yaw>), |d omega/dt|
    (head_alpha), neck extension and compression (m from l_eq), head_rel_<yaw|pitch|roll> (rad,
    head w.r.t. the chest), |F| of each muscle (muscle_<element>) and |M| of each law and joint
    ('<joint>.M_<law>') where the path reports moments."""
    from ...laws.kinematics import C

    m = setup.model
    out: dict[str, np.ndarray] = {}
    omega = _sensor(m, sensors, "head_omega") @ C  # MuJoCo head frame -> Bowman body axes
    out["head_omega"] = np.linalg.norm(omega, axis=1)
    for k, axis in enumerate(("roll", "pitch", "yaw")):  # alpha, beta, gamma about i, j, k
        out[f"head_omega_{axis}"] = np.abs(omega[:, k])
    out["head_alpha"] = np.linalg.norm(_sensor(m, sensors, "head_alpha"), axis=1)
    ext = np.linalg.norm(_sensor(m, sensors, "neck_vector"), axis=1) - setup.l_eq
    out["neck_extension"], out["neck_compression"] = ext, -ext
    rel = _bowman_euler(_sensor(m, sensors, "head_rel_quat"))
    for k, axis in enumerate(("yaw", "pitch", "roll")):
        out[f"head_rel_{axis}"] = rel[:, k]
    if setup.muscles:
        act = states[:, 1 + m.nq + m.nv:1 + m.nq + m.nv + m.na]
        for k, name in enumerate(setup.muscles):
            out[f"muscle_{name}"] = np.abs(act[:, k])
    if moments == "auto":
        laws = plugin_channels(m, sensors)
        if not laws and setup.path == "reference":
            laws = reference_channels(setup, states)
    elif moments == "reference":
        laws = reference_channels(setup, states)
    else:
        laws = {}
    out.update({name: np.abs(values) for name, values in laws.items()})
    return out


# the channels whose peak time the summary reports (the others: the peak alone)
_TIMED = ("head_omega", "head_alpha", "neck_extension", "neck_compression")


def summarize(setup: CaseSetup, states: np.ndarray, sensors: np.ndarray,
              moments: str = "auto", times: np.ndarray | None = None) -> dict[str, float]:
    """Summary outputs of one case (SI, Bowman's axes and signs): the extremes of `channels`.

    states, sensors: one row per time k h, k = 0..nstep (the initial state first), or per
    row at `times` (s; error-controlled steps, with the rows between them that
    between.refined adds). Peaks are over every row, so none falls between output samples.
    Keys: head_omega_peak (|omega|, rad/s) and its time _t, head_omega_<roll|pitch|yaw>_peak
    (|alpha|, |beta|, |gamma|, head axes), head_alpha_peak (|d omega/dt|, rad/s^2) and _t,
    neck_extension_peak and neck_compression_peak (m from l_eq) and _t,
    head_rel_<yaw|pitch|roll>_<min|max> (rad, head w.r.t. the chest), muscle_<element>_peak
    (|F|, N m or N), and per joint and law '<joint>.M_<law>_peak' (|M|, N m; N for the neck
    length) where the path reports moments.
    """
    m = setup.model
    time = np.arange(sensors.shape[0]) * m.opt.timestep if times is None else np.asarray(times)
    out: dict[str, float] = {}
    for name, values in channels(setup, states, sensors, moments).items():
        if name.startswith("head_rel_"):
            out[f"{name}_min"], out[f"{name}_max"] = float(np.min(values)), float(np.max(values))
        elif name in _TIMED:
            out[f"{name}_peak"], out[f"{name}_peak_t"] = _peak(time, values)
        else:
            out[f"{name}_peak"] = float(np.max(values))
    return out


def reference_channels(setup: CaseSetup, states: np.ndarray) -> dict[str, np.ndarray]:
    """Per-joint, per-law moments '<joint>.M_<law>' of every recorded state, by the Python
    reference laws (slow: for the reference path and for checks)."""
    m, laws = setup.model, setup.laws
    d = mujoco.MjData(m)
    out: dict[str, list] = {}
    for row in states:
        mujoco.mj_setState(m, d, row, FULL)
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        for js in laws.evaluate(d).joints:
            for law, value in js.moments.items():
                out.setdefault(f"{js.name}.M_{law}", []).append(value)
    return {k: np.asarray(v) for k, v in out.items()}


def plugin_channels(m: mujoco.MjModel, sensors: np.ndarray) -> dict[str, np.ndarray]:
    """Per-law moments reported by the engine plugin's sensors, when the model has them."""
    try:
        from ...model.plugin import sensor_channels
    except ImportError:
        return {}
    return sensor_channels(m, sensors)


def _row_failed(sweep: Sweep, index: int, reason: str) -> dict:
    return {"case": index, "status": "failed", "reason": reason, **sweep.inputs(index)}


def _setup_case(sweep: Sweep, index: int, path: str) -> CaseSetup | str:
    """The case's setup, or the reason it cannot be built (a bad setting). On the plugin path
    with native forcing the model is this thread's compiled template of the case's structure
    (sweep.compiled); otherwise the case compiles its own."""
    build = compiled.setup_forced_once if compiled.enabled(path) else None
    adapter = scenario_object(sweep.scenario)
    own = {"own_model": vehicle.setup_case} if hasattr(adapter, "builds_own_model") else {}
    try:
        return adapter.setup(sweep.settings(index), path=path,
                             **({"build": build} if build else {}), **own)
    except (ValueError, RuntimeError, KeyError, TypeError) as exc:
        return f"bad parameter: {exc}"


def takes_auto_steps(sweep: Sweep) -> bool:
    """Whether the sweep's cases take error-controlled steps (timestep = "auto"), judged on the
    first of its first 8 cases whose settings are valid (a bad case fails in its row); from
    the settings alone, so engines that cannot take them refuse before anything is built."""
    adapter = scenario_object(sweep.scenario)
    return _first_valid(sweep, lambda s: adapter.tolerance(s) is not None)


def builds_own_model(sweep: Sweep) -> bool:
    """Whether the sweep's cases are of a scenario whose excitation builds its own model (the
    vehicle kind: sweep.vehicle's cases, the plugin path only), judged as takes_auto_steps
    judges, from the settings alone."""
    adapter = scenario_object(sweep.scenario)
    if not hasattr(adapter, "builds_own_model"):
        return False
    return _first_valid(sweep, lambda s: adapter.builds_own_model(adapter.load(s)))


def _first_valid(sweep: Sweep, ask) -> bool:
    """ask(settings) of the first of the sweep's first 8 cases whose settings are valid."""
    for index in range(min(sweep.size, 8)):
        try:
            return ask(sweep.settings(index))
        except (ValueError, RuntimeError, KeyError, TypeError):
            continue
    return False


_local = threading.local()
_HOOKS = threading.Lock()
# A divergence shows as NaN instead of a silent reset to qpos0; the occupant has no contacts,
# limits, equalities or friction loss, so skipping the constraint pipeline (sim.constraints)
# changes no number (checked: identical states) and saves ~5% per step.
_RUN_FLAGS = mujoco.mjtDisableBit.mjDSBL_AUTORESET | constraints.SKIP


def run_case(sweep: Sweep, index: int, path: str = "plugin") -> dict:
    """Build, run and summarise case `index`; its row (status failed with the reason when a
    setting is bad or the run diverges). The trajectory is dropped on return.

    Each case runs on an MjData made from its own model: the engine plugin reads its
    configuration (the laws' coefficients) into mjData when the data is made, so rollout's
    list-of-models form, which shares one MjData per thread across models, would run every
    case with the first model's laws.
    """
    setup = _setup_case(sweep, index, path)
    if isinstance(setup, str):
        return _row_failed(sweep, index, setup)
    m = setup.model
    m.opt.disableflags |= _RUN_FLAGS
    d = setup.data if setup.data is not None else mujoco.MjData(m)
    _local.warnings = []
    if setup.tolerance is not None:
        return _run_auto(sweep, index, setup, d)
    # Python callbacks (the reference laws, forcing through mjcb_control) are process-global
    # hooks bound to one case (run_chunk runs such sweeps one case at a time).
    with (_HOOKS if setup.callbacks is not None else contextlib.nullcontext()), \
            (setup.callbacks() if setup.callbacks is not None else contextlib.nullcontext()):
        # One step more than asked: the sensors of step k are those of time k h, so nstep + 1
        # steps give sensors at every time 0..nstep h.
        states, sensors = thread_rollout().rollout(m, d, setup.state[None],
                                                  nstep=setup.nstep + 1)
    traj = np.vstack([setup.state[None], states[0, :setup.nstep]])
    try:
        _check_trajectory(m, traj)
        if setup.forcing is not None:   # a forced coordinate off its prescription: failed
            _check_forced(setup.forcing, m, traj)
        _check_model(setup, traj)
        out = summarize(setup, traj, sensors[0], moments=sweep.moments)
    except CaseFailed as exc:
        return _row_failed_here(sweep, index, str(exc))
    return {"case": index, "status": "ok", "reason": "", **sweep.inputs(index), **out}


def _run_auto(sweep: Sweep, index: int, setup: CaseSetup, d: mujoco.MjData) -> dict:
    """run_case with error-controlled steps (timestep = "auto"): the C stepper from the case's
    start to its duration on this thread (it releases the GIL, so a thread pool runs cases
    side by side), the sensors recorded at every accepted step, and the summary's peaks taken
    over those steps and the rows between them that between.refined adds where the extremes
    are."""
    m = setup.model
    mujoco.mj_setState(m, d, setup.state, FULL)
    try:
        steps = adaptive.run_adaptive(m, d, setup.duration, setup.tolerance, sensors=True)
    except adaptive.StepFailure as exc:  # it also stops non-finite and runaway states
        return _row_failed_here(sweep, index,
                                f"simulation diverged at t = {exc.time:.6g} s: {exc.cause}")
    # rows in the layout of the fixed path's states (full physics), the start's other parts
    # (plugin state and the like) kept: summarize reads time, qpos, qvel and act
    traj = full_states(m, setup.state, steps.time, steps.qpos, steps.qvel, steps.act)
    try:
        if setup.forcing is not None:
            _check_forced(setup.forcing, m, traj)
        _check_model(setup, traj)
        # rows between the accepted steps where the extremes are (between.py), then the peaks
        times, traj, sensors = between.refined(
            m, d, steps, traj, steps.sensordata,
            channels(setup, traj, steps.sensordata, sweep.moments), thread_rollout())
        out = summarize(setup, traj, sensors, moments=sweep.moments, times=times)
    except CaseFailed as exc:
        return _row_failed_here(sweep, index, str(exc))
    return {"case": index, "status": "ok", "reason": "", **sweep.inputs(index), **out,
            "steps.accepted": steps.history.accepted, "steps.rejected": steps.history.rejections}


def _row_failed_here(sweep: Sweep, index: int, reason: str) -> dict:
    """_row_failed with the MuJoCo warnings this thread's case raised added to the reason."""
    said = "; ".join(dict.fromkeys(getattr(_local, "warnings", [])))
    return _row_failed(sweep, index, reason + (f" (MuJoCo: {said})" if said else ""))


def _warning(message: str) -> None:
    """MuJoCo warnings during a sweep go to the case's reason, not to MUJOCO_LOG.TXT."""
    getattr(_local, "warnings", []).append(str(message).strip())
