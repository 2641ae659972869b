"""Exact forced motion (SPEC §5, thesis §7): prescribed coordinates as functions of time.

The coordinates that may be prescribed (x, y, z, yaw, pitch, roll of the root element; neck_x,
neck_y, neck_z) and the prescription kinds (Function, Constant, Table, SplineTable) are in
vom_mj.sim.prescription; this module imposes a set of them on a model (`Forcing`: its solve,
its installation as MuJoCo's control callback, its initial state, check_initial). The root
coordinates need a model built with root_joint="bowman" and the forced element at the root
(`root=element`); pass `Forcing(..., element=k)` to have that checked.

How it is exact: at every RK4 stage MuJoCo calls `mjcb_control` (d.time is the stage time); the
callback finds the generalized force lambda on the forced dofs F that makes their acceleration
the prescribed one, qacc_F = (M^-1 (f0 + P_F^T lambda))_F = a_F(t), with f0 the smooth force
(passive - bias + actuator + other applied forces), by one mj_solveM, and writes it to
qfrc_applied. The free coordinates then obey the reduced equations of 7.1.1-7.1.4 with the
forced coordinates' q and qdot taken from the integrated state, which equals the prescription
to integration accuracy when q, qdot, qacc are consistent (an analytic function or a smoothing
spline; a table of separately interpolated q, qdot, qacc follows the integral of its qacc:
see `Forcing.deviation`). qpos/qvel are never written inside the callback.

Use:
    f = Forcing({"pitch": Table(t, q, qdot, qacc), "y": 0.0}, element=2)
    sim = f.simulation(occ, posture)            # root = 2, bowman root joint, q(0), qdot(0) applied
    traj = sim.run(0.2)
    loads = f.force_history(sim, traj)           # generalized forces needed (N, N m)
or from a scenario dictionary: `Forcing.from_spec({"element": 2, "pitch": {"t": [...],
"q": [...], "qdot": [...], "qacc": [...], "unit": "deg"}})`.
"""

from __future__ import annotations

import contextlib
import copy
import math
from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np

from ..laws import kinematics as kin
from . import state as state_stage
from .prescription import (
    ALL_COORDINATES,
    ANGLES,
    JOINTS,
    NECK_COORDINATES,
    ROOT_COORDINATES,
    Constant,
    ForcingError,
    # re-exported for crash/sweep and verify until they import from vom_mj.sim.prescription
    Function,  # noqa: F401
    Prescription,
    SplineTable,
    Table,
    as_prescription,
    canonical,
)

# ---------------------------------------------------------------------------------------------
# The forcing of a model

@dataclass(frozen=True)
class ForcedDof:
    """Where a forced coordinate lives in a model: qpos = q + offset, qvel = qdot."""

    name: str
    joint: str
    dof: int
    qpos: int
    offset: float


def root_element(m: mujoco.MjModel) -> int:
    """Element number (1..n) at the root of the model's tree."""
    for b in range(1, m.nbody):
        if m.body_parentid[b] == 0:
            name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b)
            if name and name.startswith("element"):
                return int(name[len("element"):])
    raise ForcingError("the model has no element body at the root of its tree")


class Forcing:
    """A set of prescribed coordinates, imposed exactly (see the module docstring).

    coords: {name: Prescription | number (constant) | dict (see from_spec)}.
    element: the element the root coordinates belong to (checked against the model's root);
    None: whichever element is the root.
    """

    def __init__(self, coords: dict, element: int | None = None, where: str = "forcing"):
        if not isinstance(coords, dict) or not coords:
            raise ForcingError(f"{where}: a non-empty mapping of coordinate name -> "
                               f"prescription is required; allowed names: {', '.join(ALL_COORDINATES)}")
        presc: dict[str, Prescription] = {}
        for key, value in coords.items():
            name = canonical(key, where)
            if name in presc:
                raise ForcingError(f"{where}.{key}: coordinate {name!r} is given twice")
            presc[name] = as_prescription(value, name, f"{where}.{key}")
        self.prescriptions = {n: presc[n] for n in ALL_COORDINATES if n in presc}
        if element is not None and (not isinstance(element, (int, np.integer)) or element < 1):
            raise ForcingError(f"{where}.element = {element!r}: an element number >= 1 is required")
        self.element = None if element is None else int(element)
        self.where = where
        # the key of the inputs a memo made this forcing from (vom_mj.crash.scenario.running's
        # batch path), so what is derived from it (a sweep's forcing tables) can be kept by it
        self.inputs_key: bytes | None = None

    # -- construction from scenario data -------------------------------------------------------
    @classmethod
    def from_spec(cls, spec: dict, where: str = "forcing") -> Forcing:
        """From a scenario mapping: optional "element" (int), then coordinate names mapped to a
        number (constant), a Prescription, or a mapping: {"value": v} (constant); t, q, qdot,
        qacc (table, linear interpolation); or t, q [, lam] (q alone, smoothing spline; lam in
        the table's units, penalty lam * integral of q''^2 dt); each with optional unit (of q,
        e.g. "deg", "in"; default rad or m; rates in unit/time_unit) and time_unit ("s")."""
        if not isinstance(spec, dict):
            raise ForcingError(f"{where}: a mapping is required, got {type(spec).__name__}")
        spec = dict(spec)
        element = spec.pop("element", None)
        return cls(spec, element=element, where=where)

    # -- model -----------------------------------------------------------------------------------
    @property
    def names(self) -> list[str]:
        """Forced coordinates in model order (the column order of `table`)."""
        return list(self.prescriptions)

    def dofs(self, m: mujoco.MjModel) -> list[ForcedDof]:
        """The forced coordinates' dofs in model m; ForcingError if m cannot be forced so."""
        out = []
        forces_root = any(n in ROOT_COORDINATES for n in self.names)
        # a model without an occupant (a vehicle test rig) may be forced in its own joints
        root = root_element(m) if forces_root else None
        if self.element is not None and forces_root and root != self.element:
            raise ForcingError(f"{self.where}: element {self.element}'s coordinates are forced "
                               f"but the model's root is element {root}; build it with "
                               f"root={self.element}")
        for name in self.names:
            joint = JOINTS[name]
            jid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, joint)
            if jid < 0:
                hint = (" (build the model with root_joint='bowman': this model's root joint is "
                        "free)" if name in ROOT_COORDINATES else "")
                raise ForcingError(f"{self.where}.{name}: the model has no joint {joint!r} to "
                                   f"force{hint}")
            offset = 0.0
            if name in NECK_COORDINATES:
                # qpos of the neck slides is s - s0 with s0 = (0, 0, -l_eq).
                offset = -_neck_reference(m)[NECK_COORDINATES.index(name)]
            out.append(ForcedDof(name, joint, int(m.jnt_dofadr[jid]), int(m.jnt_qposadr[jid]),
                                 offset))
        return out

    # -- prescription values ---------------------------------------------------------------------
    def targets(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """q, qdot, qacc of every forced coordinate at time t (SI, order of `names`)."""
        vals = np.array([p(t) for p in self.prescriptions.values()], dtype=float)
        return vals[:, 0], vals[:, 1], vals[:, 2]

    def table(self, times) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """q, qdot, qacc sampled on `times`: three arrays (len(times), len(names)), Bowman
        coordinates in SI (add ForcedDof.offset for qpos). For engines that take tables."""
        t = np.asarray(times, dtype=float)
        cols = [p.sample(t) for p in self.prescriptions.values()]
        return tuple(np.column_stack([c[k] for c in cols]) for k in range(3))

    def native_tables(self, horizon: float, timestep: float,
                      spacing=None) -> list[tuple[np.ndarray, ...]]:
        """What the C forcing carries (vom.forcing; vom_mj.model.plugin.add_forcing): per forced
        coordinate, in the order of `names`, a table (t, q, qdot, qacc) in SI covering
        [0, horizon] s. A Constant is one row (constant for all t); a Table keeps its own
        knots (the C code interpolates as Table.__call__ does); any other prescription (Function,
        SplineTable) is sampled at t = k h/2, k = 0..K with K h/2 >= horizon: the stage times
        of RK4 steps of h from t = 0, so the C forcing equals it at every stage to round-off;
        spacing: sampled every `spacing` s instead (variable steps), or every spacing(p) s for
        prescription p (sim.adaptive.knot_spacing: by kind). ForcingError if a table does not
        cover [0, horizon]."""
        def step_of(p) -> float:  # twice the knot spacing (the grid holds the half steps)
            h = float(timestep) if spacing is None else 2.0 * float(
                spacing(p) if callable(spacing) else spacing)
            if not (math.isfinite(h) and h > 0):
                raise ForcingError(f"{self.where}: timestep = {timestep!r}: allowed range is "
                                   "> 0 s")
            return h

        if not callable(spacing):
            step_of(None)  # one spacing for all: refused before anything, as for any table
        if not (math.isfinite(horizon) and horizon >= 0):
            raise ForcingError(f"{self.where}: horizon = {horizon!r}: allowed range is >= 0 s")
        grids: dict[float, np.ndarray] = {}

        def grid(p) -> np.ndarray:  # one grid per spacing, shared (the surrogates' memo)
            h = step_of(p)
            if h not in grids:
                grids[h] = np.arange(max(1, math.ceil(2.0 * horizon / h - 1e-6)) + 1) * (h / 2)
            return grids[h]

        out = []
        for p in self.prescriptions.values():
            if isinstance(p, Constant):
                out.append((np.zeros(1), np.array([p.value]), np.zeros(1), np.zeros(1)))
            elif isinstance(p, Table):
                p._check_range(np.array([0.0, float(horizon)]), p.where)
                out.append((p.t, p.q, p.qdot, p.qacc))
            else:
                g = grid(p)
                out.append((g, *(np.asarray(c, dtype=float) for c in p.sample(g))))
        return out

    def describe(self) -> dict[str, str]:
        return {name: p.describe() for name, p in self.prescriptions.items()}

    def check_timestep(self, timestep: float, horizon: float = math.inf,
                       min_steps: float = 1.0) -> None:
        """ForcingError if a table has knots closer than `min_steps` timesteps inside [0,
        horizon] s: RK4 samples a forcing at t, t + h/2, t + h, so a feature between knots
        closer than a step would be skipped or aliased, not followed. Names the coordinate,
        the two knot times and the minimum spacing. Cheap (one diff per table)."""
        h = float(timestep)
        for name, p in self.prescriptions.items():
            t = getattr(p, "t", None)
            if not isinstance(p, (Table, SplineTable)) or t is None:
                continue
            inside = t[t <= horizon + h] if math.isfinite(horizon) else t
            if inside.size < 2:
                continue
            gaps = np.diff(inside)
            k = int(np.argmin(gaps))
            if gaps[k] < min_steps * h * (1 - 1e-9):
                raise ForcingError(
                    f"{p.where}.t: knots {inside[k]:.6g} s and {inside[k + 1]:.6g} s are "
                    f"{gaps[k]:.3g} s apart, closer than the timestep ({h:.6g} s) can follow; "
                    f"allowed knot spacing is >= {min_steps * h:.6g} s (take a smaller timestep "
                    f"or a coarser table for {name})")

    # -- initial conditions ----------------------------------------------------------------------
    def check_initial(self, m: mujoco.MjModel, d: mujoco.MjData, tol: float = 1e-9) -> None:
        """ForcingError unless the forced q, qdot in d equal the prescription at d.time."""
        dofs = self.dofs(m)
        q, qd, _ = self.targets(d.time)
        bad = []
        for k, f in enumerate(dofs):
            have_q = d.qpos[f.qpos] - f.offset
            have_v = d.qvel[f.dof]
            if abs(have_q - q[k]) > tol * (1 + abs(q[k])):
                bad.append(f"{f.name} = {have_q:.9g} but the prescription gives {q[k]:.9g}")
            if abs(have_v - qd[k]) > tol * (1 + abs(qd[k])):
                bad.append(f"{f.name} rate = {have_v:.9g} but the prescription gives {qd[k]:.9g}")
        if bad:
            raise ForcingError(f"{self.where}: initial state inconsistent with the forcing at "
                               f"t = {d.time:.6g} s: " + "; ".join(bad)
                               + " (use Forcing.initial_posture or apply_initial)")

    def initial_posture(self, occ, posture, root: int | None = None,
                        model: mujoco.MjModel | None = None,
                        data: mujoco.MjData | None = None) -> state_stage.Posture:
        """`posture` with the forced coordinates set to their prescribed q(0), qdot(0).

        Root angles replace the root element's Euler angles and rates (the other elements keep
        their inertial angles, as in Bowman's coordinates); root x, y, z and their rates
        translate the whole occupant; neck components replace those of the neck vector.
        model: a compiled model of this occupant's geometry with `root` and the bowman root
        joint, used for its kinematics only (e.g. vom_mj.model.mjcf.kinematic_model's); None
        compiles one. data: an MjData of `model` to work in (its state is overwritten)."""
        from ..model import mjcf as model_stage

        root = root if root is not None else (self.element or 1)
        m = model if model is not None else model_stage.build_model(occ, root=root,
                                                                    root_joint="bowman")
        d = data if data is not None and model is not None else mujoco.MjData(m)
        p = copy.deepcopy(posture)
        p.euler = np.array(p.euler, dtype=float)
        p.euler_rates = np.array(p.euler_rates, dtype=float)
        q, qd, _ = self.targets(0.0)
        values = dict(zip(self.names, zip(q, qd)))
        for k, name in enumerate(ANGLES):
            if name in values:
                p.euler[root - 1, k], p.euler_rates[root - 1, k] = values[name]
        state_stage.apply(m, d, occ, p)
        for f in self.dofs(m):
            if f.name in ANGLES:
                continue
            d.qpos[f.qpos] = values[f.name][0] + f.offset
            d.qvel[f.dof] = values[f.name][1]
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        return _read_posture(m, d, occ, p)

    def apply_initial(self, sim, reset_references: bool = True) -> None:
        """Make sim's state start on the prescription (see initial_posture); by default the
        elastic references are retaken from the new state (the posture at t = 0)."""
        posture = self.initial_posture(sim.occ, sim.posture, root=root_element(sim.m))
        state_stage.apply(sim.m, sim.d, sim.occ, posture)
        sim.posture = posture
        if reset_references:
            sim.laws.set_references(sim.d)
        self.check_initial(sim.m, sim.d)

    def model_options(self) -> dict:
        """The tree this forcing needs: {"root": the forced element (if given), "root_joint":
        "bowman" when root coordinates are forced} (build_spec / Simulation keywords)."""
        out = {}
        if self.element is not None:
            out["root"] = self.element
        if any(n in ROOT_COORDINATES for n in self.names):
            out["root_joint"] = "bowman"
        return out

    def simulation(self, occ, posture=None, **kwargs):
        """A Simulation with this forcing: root = element (if given), bowman root joint when
        root coordinates are forced, initial state on the prescription."""
        from .simulate import Simulation

        for key, value in self.model_options().items():
            kwargs.setdefault(key, value)
        posture = posture or state_stage.Posture.upright(occ)
        posture = self.initial_posture(occ, posture, root=kwargs.get("root", 1))
        return Simulation(occ, posture, forcing=self, **kwargs)

    # -- imposing it -----------------------------------------------------------------------------
    def controller(self, m: mujoco.MjModel) -> Callable[[mujoco.MjModel, mujoco.MjData], None]:
        """The mjcb_control callback for model m: at every call (each RK4 stage) it writes to
        qfrc_applied the generalized force on the forced dofs that gives the prescribed qacc."""
        idx = np.array([f.dof for f in self.dofs(m)], dtype=int)
        unit = np.zeros((idx.size, m.nv))
        unit[np.arange(idx.size), idx] = 1.0
        minv = np.zeros_like(unit)

        def control(m: mujoco.MjModel, d: mujoco.MjData) -> None:
            d.qfrc_applied[idx] = 0.0
            if d.nefc:
                raise ForcingError(f"{self.where}: the model has {d.nefc} active constraints at "
                                   f"t = {d.time:.6g} s; exact forcing assumes none")
            # Smooth acceleration without our force, then (M^-1)_FF lambda = a_F - that.
            mujoco.mj_fwdActuation(m, d)
            mujoco.mj_fwdAcceleration(m, d)
            _, _, acc = self.targets(d.time)
            mujoco.mj_solveM(m, d, minv, unit)
            d.qfrc_applied[idx] = np.linalg.solve(minv[:, idx], acc - d.qacc_smooth[idx])

        control.dofs = idx
        return control

    @contextlib.contextmanager
    def install(self, sim):
        """Hook the forcing into MuJoCo (global mjcb_control) for the block. At t = 0 the
        state must already be on the prescription."""
        m, d = sim.m, sim.d
        if d.time == 0.0:
            self.check_initial(m, d)
        control = self.controller(m)
        old = mujoco.get_mjcb_control()
        mujoco.set_mjcb_control(control)
        try:
            yield self
        finally:
            mujoco.set_mjcb_control(old)
            d.qfrc_applied[control.dofs] = 0.0

    # -- results ---------------------------------------------------------------------------------
    def deviation(self, m: mujoco.MjModel, traj) -> dict[str, tuple[float, float]]:
        """Largest |q - q_prescribed| and |qdot - qdot_prescribed| over a trajectory, per
        coordinate (SI)."""
        q, qd, _ = self.table(traj.time)
        out = {}
        for k, f in enumerate(self.dofs(m)):
            out[f.name] = (float(np.max(np.abs(traj.qpos[:, f.qpos] - f.offset - q[:, k]))),
                           float(np.max(np.abs(traj.qvel[:, f.dof] - qd[:, k]))))
        return out

    def force_history(self, sim, traj, every: int = 1) -> dict[str, np.ndarray]:
        """The generalized force the forcing applies, at every `every`-th recorded step.

        Keys: time; Q_<name> per forced coordinate: N along a Bowman axis for x, y, z (the
        external force on the root element that produces the prescribed motion, its weight
        included) and for neck components; N m about the Euler axis for yaw (inertial k),
        pitch (once-rotated j), roll (body i). When all three root angles are forced also
        moment (k, 3), the moment vector about the root mass centre, Bowman inertial axes;
        when x, y, z are all forced, force (k, 3)."""
        m, d = sim.m, sim.d
        dofs = self.dofs(m)
        idx = [f.dof for f in dofs]
        rows = range(0, len(traj.time), every)
        q_out = np.zeros((len(rows), len(dofs)))
        moments = []
        hinge = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, JOINTS[a]) for a in ANGLES]
        all_angles = all(a in self.names for a in ANGLES)
        saved = (d.qpos.copy(), d.qvel.copy(), d.act.copy(), d.time)
        try:
            with sim.installed():
                for r, k in enumerate(rows):
                    sim.set_state(traj.qpos[k], traj.qvel[k], traj.act[k], traj.time[k])
                    mujoco.mj_forward(m, d)
                    q_out[r] = _applied_force(sim, d, idx)
                    if all_angles:
                        # Q_j = M . axis_j for the three hinge axes: solve for M.
                        axes = np.array([kin.C @ d.xaxis[j] for j in hinge])
                        tau = [q_out[r, self.names.index(a)] for a in ANGLES]
                        moments.append(np.linalg.solve(axes, tau))
        finally:
            sim.set_state(*saved)
            mujoco.mj_forward(m, d)
        out = {"time": np.asarray(traj.time)[list(rows)]}
        for k, f in enumerate(dofs):
            out[f"Q_{f.name}"] = q_out[:, k]
        if all_angles:
            out["moment"] = np.array(moments)
        if all(c in self.names for c in ("x", "y", "z")):
            out["force"] = np.column_stack([out["Q_x"], out["Q_y"], out["Q_z"]])
        return out


def check_prescription(forcing: Forcing, m: mujoco.MjModel, times, qpos=None, **kwargs):
    """vom_mj.sim.simulate.check_prescription (the recorded forced coordinates against their
    prescription; PrescriptionDeviation beyond the tolerance, default 1e-6 SI relative to
    1 + max |q|); here for callers that hold a Forcing."""
    from .simulate import check_prescription as check

    return check(forcing, m, times, qpos, **kwargs)


# ---------------------------------------------------------------------------------------------
# Helpers

def _applied_force(sim, d: mujoco.MjData, idx) -> np.ndarray:
    """The forcing's generalized force on the forced dofs after mj_forward: the forces of the
    native forcing's actuators (simulate.Simulation with the C forcing sets
    `forcing_outputs`, their actuator_force addresses) or qfrc_applied (mjcb_control)."""
    outputs = getattr(sim, "forcing_outputs", None)
    if outputs is not None:
        return d.actuator_force[outputs]
    return d.qfrc_applied[idx]


def _neck_reference(m: mujoco.MjModel) -> np.ndarray:
    """s0 = (0, 0, -l_eq) from the compiled model: the head's N-H site sits at N-T + s0 at qpos0."""
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    chest = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "element1")
    nt = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "nt")
    nh = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "nh_site")
    rot = d.xmat[chest].reshape(3, 3)
    return kin.C @ (rot.T @ (d.site_xpos[nh] - d.site_xpos[nt]))


def _read_posture(m, d, occ, like) -> state_stage.Posture:
    """The Posture of the state in d (Euler angles and rates kept from `like`)."""
    from ..laws.reference import Layout
    from .initial import neck_coordinates

    lay = Layout.of(m, occ)
    jp = np.zeros((3, m.nv))
    mujoco.mj_jacBody(m, d, jp, None, lay.elements[0])
    s, sdot = lay.neck(d)
    neck, neck_rates = neck_coordinates(s, sdot)
    p = copy.deepcopy(like)
    p.position = kin.C @ d.xpos[lay.elements[0]]
    p.velocity = kin.C @ (jp @ d.qvel)
    p.neck, p.neck_rates = neck, neck_rates
    return p
