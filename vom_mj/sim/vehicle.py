"""The occupant in a vehicle: a free occupant on a seat, in belts, against the interior, moved by
the vehicle's forced coordinates alone (issue 12).

`VehicleSimulation(occ, vehicle, forcing=...)` is a vom_mj.sim.simulate.Simulation whose model
is the occupant (free root joint; root element the pelvis) plus the vehicle of
vom_mj.model.vehicle: its forcing prescribes vehicle_x .. vehicle_roll (vom_mj.sim.pulse makes
them from a crash pulse); nothing of the occupant is forced. Both force paths: on the plugin
path the occupant laws and the contacts are engine plugins, on the reference path Python
callbacks; the belts are MuJoCo tendon springs on both.

The initial posture is the seated one (`seated_posture`: torso and head at the seat's
recline, each joint at its neutral frame, the pelvis where the vehicle file puts it); the belts'
free lengths are their taut path lengths there plus their slack. `settle` then lets it sink
into the seat under gravity with the vehicle at rest, and its end state is kept (in this
process, by its inputs: the occupant, the vehicle, the posture, the step and duration) and
reused as the crash's start.
"""

from __future__ import annotations

import dataclasses
import warnings
from dataclasses import dataclass

import mujoco
import numpy as np

from ..laws import kinematics as kin
from ..laws.contact import ContactLaws
from ..laws.contact import install as install_contacts
from ..laws.reference import Laws
from ..model import mjcf as model_stage
from ..model import vehicle as vehicle_model
from ..model.contact import add_contacts
from ..occupant.geometry import neutral_matrix
from ..occupant.kept import Kept, inputs_key
from . import constraints, timers
from . import state as state_stage
from .simulate import Simulation, SimulationDiverged, Trajectory

PELVIS = 3  # the root element of a seated occupant


def _neutral_matrix(joint) -> np.ndarray:
    """N of a joint's neutral frame (identity for a straight joint)."""
    neutral = getattr(joint, "neutral", None)
    if neutral is None or not any(neutral):
        return np.eye(3)
    return neutral_matrix(neutral)


def seated_posture(occ, seat) -> state_stage.Posture:
    """The posture at t = 0 in the seat: elements 1 .. 3 and the head pitched by the seat's
    recline, every lower element at its joint's neutral frame from the one above (A_(i+1) =
    N_i A_i), neck straight at l_eq, at rest; element 1's position such that the pelvis mass
    centre is at seat.pelvis (Bowman inertial = vehicle frame at t = 0)."""
    n = occ.n
    mats = [kin.matrix_from_euler(0.0, seat.recline, 0.0)]
    for i in range(1, n):
        mats.append(_neutral_matrix(occ.joints[i - 1]) @ mats[-1])
    euler = np.zeros((n + 1, 3))
    with warnings.catch_warnings():
        # a thigh at 90 deg of pitch is the gimbal lock of Bowman's angles (yaw and roll then
        # share one axis; scipy sets roll to 0, which is exact for these postures)
        warnings.simplefilter("ignore", UserWarning)
        for k, a in enumerate(mats):
            euler[k] = kin.euler_from_matrix(a)
        euler[n] = kin.euler_from_matrix(mats[0])
    posture = state_stage.Posture(euler=euler, euler_rates=np.zeros((n + 1, 3)),
                                  neck=np.array([occ.neck.l_eq, 0.0, 0.0]))
    m, d = _occupant_model(occ)
    state_stage.apply(m, d, occ, posture)
    chest = kin.C @ d.xpos[_body(m, "element1")]
    pelvis = kin.C @ d.xpos[_body(m, f"element{PELVIS}")]
    posture.position = np.asarray(seat.pelvis, dtype=float) - (pelvis - chest)
    return posture


def _body(m, name: str) -> int:
    return mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name)


def _occupant_model(occ):
    """The occupant alone (free root at the pelvis, reference forces), for postures."""
    from ..model.mjcf import kinematic_model
    from .simulate import kinematic_data

    m = kinematic_model(occ, root=PELVIS, root_joint="free")
    return m, kinematic_data(m)


def copy_occupant_state(src_m, src_d, m, d) -> None:
    """Copy every joint's qpos and qvel of src (an occupant model) to the joint of the same
    name in m (the occupant with its vehicle)."""
    sizes = {mujoco.mjtJoint.mjJNT_FREE: (7, 6), mujoco.mjtJoint.mjJNT_BALL: (4, 3),
             mujoco.mjtJoint.mjJNT_SLIDE: (1, 1), mujoco.mjtJoint.mjJNT_HINGE: (1, 1)}
    for j in range(src_m.njnt):
        name = mujoco.mj_id2name(src_m, mujoco.mjtObj.mjOBJ_JOINT, j)
        k = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)
        if k < 0:
            raise ValueError(f"joint {name!r} of the occupant is not in the vehicle model")
        nq, nv = sizes[mujoco.mjtJoint(int(src_m.jnt_type[j]))]
        a, b = int(src_m.jnt_qposadr[j]), int(m.jnt_qposadr[k])
        d.qpos[b:b + nq] = src_d.qpos[a:a + nq]
        a, b = int(src_m.jnt_dofadr[j]), int(m.jnt_dofadr[k])
        d.qvel[b:b + nv] = src_d.qvel[a:a + nv]


class VehicleSimulation(Simulation):
    """An occupant in a vehicle (see the module docstring).

    occ: the Occupant; vehicle: a vom_mj.occupant.vehicle.Vehicle; posture: the occupant's
    posture at t = 0 (default `seated_posture`); forcing: a vom_mj.sim.forcing.Forcing of the
    vehicle's coordinates (None: the vehicle stays at rest); path, forcing_path,
    forcing_horizon, timestep, tolerance: as Simulation."""

    def __init__(self, occ, vehicle, posture: state_stage.Posture | None = None, forcing=None,
                 timestep: float = 1e-4, path: str = "plugin", forcing_path: str | None = None,
                 forcing_horizon: float = 0.0, tolerance: float | None = None):
        from .simulate import _native_forcing

        if path not in ("plugin", "reference"):
            raise ValueError(f"path = {path!r}: allowed values are plugin, reference")
        self.vehicle = vehicle
        self.tolerance = tolerance  # error-controlled steps (Simulation); None: fixed steps
        self.occ = occ
        self.path = path
        self.forcing = forcing
        self.forcing_native = _native_forcing(path, forcing, forcing_path)
        self.forcing_outputs = None
        self._horizon = float(forcing_horizon)
        self._options = {"root": PELVIS, "root_joint": "free", "timestep": timestep}
        self.posture = posture or seated_posture(occ, vehicle.seat)
        self.pairs = vehicle_model.contact_pairs(vehicle, occ)
        self.contacts = None  # the reference path's ContactLaws while installed
        # Belt free lengths: their taut path at the initial posture plus the slack.
        self._free = None
        m = self._spec("reference", None).compile()
        d = mujoco.MjData(m)
        self._set_posture(m, d)
        mujoco.mj_kinematics(m, d)
        mujoco.mj_tendon(m, d)
        ids = vehicle_model.belt_ids(m, vehicle)
        self._free = {b.name: float(d.ten_length[ids[b.name]]) + b.slack for b in vehicle.belts}
        self.m = self._spec("reference", None).compile()
        self.d = mujoco.MjData(self.m)
        self._set_posture(self.m, self.d)
        self._check_start()
        self.laws = Laws(self.m, occ)
        self.laws.set_references(self.d)
        if path == "plugin":
            self._use_plugin(self.laws.refs, self.d)

    def _check_start(self) -> None:
        """VehicleInputError unless the occupant starts outside every surface it touches and
        no belt anchor lies inside one of its contact ellipsoids (names the file, the key, the
        body and the depth)."""
        m, d = self.m, self.d
        where = self.vehicle.where
        if self.pairs:
            depths = ContactLaws(m, self.pairs).depths(d)
            for pair, depth in zip(self.pairs, depths):
                if depth > 0.0:
                    surface, body = pair.name.split("|")
                    raise VehicleInputError(
                        f"{where}: surface {surface.replace('_', ' ')!r}: the occupant starts "
                        f"inside it ({body} {depth * 1e3:.3g} mm deep at t = 0); move "
                        "seat.pelvis or the surface's point so that it starts clear")
        for k, belt in enumerate(self.vehicle.belts):
            for j, p in enumerate(belt.path):
                if p.body != "vehicle":
                    continue
                site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, f"belt_{belt.name}_{j}")
                x = d.site_xpos[site]
                for b in range(1, m.nbody):
                    name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b)
                    if name == "vehicle" or name is None:
                        continue
                    axes = np.asarray(vehicle_model.ellipsoid_semi_axes(self.occ, name))
                    local = d.xmat[b].reshape(3, 3).T @ (x - d.xpos[b])
                    if float(np.sum((local / axes) ** 2)) < 1.0:
                        raise VehicleInputError(
                            f"{where}: belt[{k}].path[{j}]: the anchor of belt {belt.name!r} "
                            f"lies inside the {name} at t = 0; an anchor is a point of the "
                            "vehicle outside the occupant")

    def run(self, duration: float, progress=None, **options) -> Trajectory:
        """As Simulation.run (options: those of integrate_auto, with a tolerance); then stops
        with SimulationDiverged naming the time, the pair and the depth if a contact went
        deeper than MAX_DEPTH_FRACTION of the ellipsoid's half thickness along the normal (the
        penalty law is a model of a shallow deflection)."""
        if self.path == "reference" and any(p.set_fraction > 0 for p in self.pairs):
            if not duration > 0:
                raise ValueError(f"duration = {duration!r}: allowed range is > 0 s")
            if self.tolerance is not None:
                raise ValueError("error-controlled steps with contact hysteresis on the "
                                 "reference path are not supported (use the plugin path)")
            traj = self._run_advancing(duration, progress)
        else:
            traj = super().run(duration, progress, **options)
        if self.pairs:
            check_depths(self.m, self.pairs, traj)
        return traj

    def _set_posture(self, m, d) -> None:
        om, od = _occupant_model(self.occ)
        state_stage.apply(om, od, self.occ, self.posture)
        mujoco.mj_resetData(m, d)
        copy_occupant_state(om, od, m, d)
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)

    def _spec(self, forces: str, refs, drawn: bool = False) -> mujoco.MjSpec:
        spec = model_stage.build_spec(self.occ, forces=forces, refs=refs, drawn=drawn,
                                      **self._options)
        spec.modelname = f"vom_n{self.occ.n}_vehicle"
        vehicle_model.add_vehicle(spec, self.vehicle, self.occ, self._free)
        if self.pairs:
            add_contacts(spec, self.pairs, forces=forces)
        return spec

    def _install_laws(self):
        if self.path == "reference" and self.pairs:
            # one ContactLaws per model: it holds the largest depths (hysteresis) across runs
            if self.contacts is None or self.contacts.m is not self.m:
                self.contacts = ContactLaws(self.m, self.pairs)
            return install_contacts(self.contacts, self.laws)
        return self.laws.install()

    def _run_advancing(self, duration: float, progress=None) -> Trajectory:
        """The reference path with hysteresis: the recorded RK4 loop of simulate.integrate
        with ContactLaws.advance after every step (the plugin's `advance` does it in C)."""
        m, d = self.m, self.d
        steps = round(duration / m.opt.timestep)
        rows = steps + 1
        t, qpos = np.empty(rows), np.empty((rows, m.nq))
        qvel, act = np.empty((rows, m.nv)), np.empty((rows, m.na))
        with self.installed(), constraints.skipped(m), timers.paused():
            mujoco.mj_forward(m, d)
            t[0], qpos[0], qvel[0], act[0] = d.time, d.qpos, d.qvel, d.act
            for k in range(1, rows):
                mujoco.mj_step(m, d)
                self.contacts.advance(d)
                if not (np.all(np.isfinite(d.qvel)) and np.all(np.isfinite(d.act))):
                    raise SimulationDiverged(float(t[k - 1]), "non-finite state (vehicle)")
                if np.max(np.abs(d.qvel)) > 1e5:
                    raise SimulationDiverged(float(d.time), "a velocity exceeded 1e5 (vehicle)")
                t[k], qpos[k], qvel[k], act[k] = d.time, d.qpos, d.qvel, d.act
                if progress is not None:
                    progress(1)
        return Trajectory(t, qpos, qvel, act)

    def drawing_xml(self) -> str:
        """MJCF of this simulation's tree for drawing (the video): the reference-force form,
        which needs no engine plugin; the same bodies, joints and qpos layout as self.m, the
        interior surfaces and belts included."""
        spec = self._spec("reference", None, drawn=True)
        spec.compile()
        return spec.to_xml()

    # -- outputs -------------------------------------------------------------------------------
    def belt_history(self, traj: Trajectory) -> dict[str, dict[str, np.ndarray]]:
        """Per belt: tension (N) and payout (m: webbing length minus its length at t = 0) at
        every recorded step."""
        m, d = self.m, mujoco.MjData(self.m)
        ids = vehicle_model.belt_ids(m, self.vehicle)
        out = {name: {"tension": np.empty(traj.time.size), "payout": np.empty(traj.time.size)}
               for name in ids}
        for r in range(traj.time.size):
            d.qpos[:] = traj.qpos[r]
            mujoco.mj_kinematics(m, d)
            mujoco.mj_tendon(m, d)
            for name, t in ids.items():
                out[name]["tension"][r] = vehicle_model.belt_tension(m, d, t)
                out[name]["payout"][r] = d.ten_length[t]
        for name in ids:
            out[name]["payout"] -= out[name]["payout"][0]
        return out


class VehicleInputError(ValueError):
    """A vehicle that cannot start: the occupant inside a surface, an anchor inside it."""


# A contact deeper than this fraction of its ellipsoid's smallest semi-axis stops the run.
MAX_DEPTH_FRACTION = 0.5


def contact_depths(m, pairs, qpos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Depth (0 outside the rectangle) and ellipsoid half thickness along the normal, sqrt(n'
    M n), of every pair at every row of qpos (rows, nq): (rows, pairs) arrays in m. The same
    geometry as vom_mj.laws.contact (support point, depth, inside), vectorized over rows: one
    mj_kinematics per row, the rest in numpy."""
    laws = ContactLaws(m, pairs)
    d = mujoco.MjData(m)
    bodies = sorted({b for ids in laws.bodies for b in ids})
    rows = qpos.shape[0]
    xpos = np.empty((rows, m.nbody, 3))
    xmat = np.empty((rows, m.nbody, 3, 3))
    for r in range(rows):
        d.qpos[:] = qpos[r]
        mujoco.mj_kinematics(m, d)
        xpos[r, bodies] = d.xpos[bodies]
        xmat[r, bodies] = d.xmat[bodies].reshape(-1, 3, 3)
    depths = np.zeros((rows, len(pairs)))
    thick = np.zeros((rows, len(pairs)))
    for i, (pair, (be, bp), (e, n, u, v)) in enumerate(zip(laws.pairs, laws.bodies, laws.frames)):
        re, rp = xmat[:, be], xmat[:, bp]
        centre = xpos[:, be] + re @ np.asarray(pair.center)
        nw, uw, vw = rp @ n, rp @ u, rp @ v
        axes = re @ e                                          # (rows, 3, 3)
        mm = axes @ np.diag(np.asarray(pair.semi_axes) ** 2) @ np.swapaxes(axes, 1, 2)
        mn = np.einsum("rij,rj->ri", mm, nw)
        h = np.sqrt(np.einsum("ri,ri->r", nw, mn))
        x = centre - mn / h[:, None]
        p = xpos[:, bp] + rp @ np.asarray(pair.point)
        delta = np.einsum("ri,ri->r", p - x, nw)
        eu, ev = pair.extent
        inside = ((np.abs(np.einsum("ri,ri->r", x - p, uw)) <= eu)
                  & (np.abs(np.einsum("ri,ri->r", x - p, vw)) <= ev))
        depths[:, i] = np.where(inside & (delta > 0), delta, 0.0)
        thick[:, i] = h
    return depths, thick


def check_depths(m, pairs, traj) -> np.ndarray:
    """The largest depth per pair over a trajectory (m); SimulationDiverged at the first row
    where one is deeper than MAX_DEPTH_FRACTION of its ellipsoid's half thickness along the
    plane's normal."""
    depths, thick = contact_depths(m, pairs, traj.qpos)
    over = depths > MAX_DEPTH_FRACTION * thick
    if np.any(over):
        r = int(np.flatnonzero(over.any(axis=1))[0])
        k = int(np.flatnonzero(over[r])[0])
        limit = MAX_DEPTH_FRACTION * thick[r, k]
        raise SimulationDiverged(float(traj.time[r]), (
            f"contact {pairs[k].name.replace('|', ' / ').replace('_', ' ')} is "
            f"{depths[r, k] * 1e3:.3g} mm deep, beyond the contact model's "
            f"{limit * 1e3:.3g} mm ({MAX_DEPTH_FRACTION:g} of the ellipsoid's half "
            "thickness along the surface's normal): the surface is too soft for this "
            "crash"))
    return depths.max(axis=0)


# -- the vehicle's forcing and the settling -----------------------------------------------------

def vehicle_forcing(prescriptions: dict | None = None, where: str = "pulse"):
    """A Forcing of all six vehicle coordinates: those given ({name: Prescription}, names
    vehicle_x .. vehicle_roll) and the others held at 0 (an unforced vehicle coordinate would
    fall or drift: the vehicle body is free otherwise)."""
    from .forcing import Forcing
    from .prescription import VEHICLE_COORDINATES, Constant

    coords = {name: Constant(0.0) for name in VEHICLE_COORDINATES}
    for name, p in (prescriptions or {}).items():
        if name not in coords:
            raise ValueError(f"{where}: {name!r} is not a vehicle coordinate; allowed: "
                             f"{', '.join(VEHICLE_COORDINATES)}")
        coords[name] = p
    return Forcing(coords, where=where)


@dataclass(frozen=True)
class Settled:
    """The end of a settling run: every joint's qpos by name (occupant joints), the act states
    by actuator name, the largest root-dof |qvel| at the end (m/s, rad/s), the settling time
    (s), whether it was reused from an earlier call."""

    qpos: dict
    act: dict
    speed: float
    duration: float
    reused: bool = False


# Settled states by their inputs (settle's arguments and the damping times): a sweep over
# the pulse settles once; bounded, so a sweep over the occupant does not grow with its cases.
SETTLED = Kept(64)


# Settling: the occupant sinks into the seat as it is positioned, its joints held, as crash
# codes pre-simulate a dummy with locked joints. Its root dofs get a damping of time constant
# SETTLE_DAMPING_TIME (s) and every joint dof one of SETTLE_JOINT_TIME, so short that the
# joints barely creep (measured on nbdl-sled: ~0.05 rad/s at the torso joints): the thesis's
# torso joints have no elastic stiffness and its muscles no static force, so a relaxed torso
# left free would slump onto its stops over a second or two (measured: chest 34 deg forward,
# the head on its N-H stop), which is not how a volunteer or a dummy starts a crash. Damping
# changes no equilibrium of the root, only how fast it is reached. The crash then starts
# from rest with the joints released.
SETTLE_DAMPING_TIME = 0.02
SETTLE_JOINT_TIME = 2e-4


def _damp(m, d, tau: float = SETTLE_DAMPING_TIME, tau_joint: float = SETTLE_JOINT_TIME) -> None:
    """Give the occupant's root dofs a damping of 1 / ((M^-1)_ii tau) and its joint dofs
    1 / ((M^-1)_ii tau_joint) (N s/m or N m s/rad) in the compiled model m, so each dof alone
    relaxes with that time constant (M_ii would overdamp the coupled ones by far); the
    vehicle's dofs stay undamped: they are forced."""
    mujoco.mj_forward(m, d)
    full = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, full)
    _, vdof = vehicle_model.vehicle_dofs(m)
    root = int(m.jnt_dofadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "root")])
    scale = np.full(m.nv, 1.0 / tau_joint)
    scale[root:root + 6] = 1.0 / tau
    scale[vdof:vdof + 6] = 0.0
    m.dof_damping[:] = scale / np.diag(np.linalg.inv(full))


def settle(occ, vehicle, posture: state_stage.Posture | None = None, path: str = "plugin",
           timestep: float = 1e-4, duration: float = 0.5, tolerance: float = 0.1) -> Settled:
    """Let the occupant sink into the seat under gravity, the vehicle held at rest, for
    `duration` (s), its joints held (SETTLE_JOINT_TIME); SimulationDiverged unless the
    pelvis's largest |qvel| at the end is below `tolerance` (m/s or rad/s; the default, 0.1, is
    1.5 % of a 15 mph crash: the held torso still rocks the pelvis on the seat at a few cm/s
    on nbdl-sled, measured, because the held joints creep under gravity). The end state is kept per model and starting state and reused
    by later calls in this process (Settled.reused), without building its simulation again."""
    key = inputs_key(occ, vehicle, posture, str(path), float(timestep), float(duration),
                     float(tolerance), SETTLE_DAMPING_TIME, SETTLE_JOINT_TIME)
    settled_here = []

    def make() -> Settled:
        settled_here.append(True)
        return _settle(occ, vehicle, posture, path, timestep, duration, tolerance)

    out = SETTLED.get(key, make)
    return out if settled_here else dataclasses.replace(out, reused=True)


def _settle(occ, vehicle, posture, path: str, timestep: float, duration: float,
            tolerance: float) -> Settled:
    """settle's run (see there)."""
    sim = VehicleSimulation(occ, vehicle, posture, forcing=vehicle_forcing(where="settling"),
                            timestep=timestep, path=path, forcing_horizon=duration)
    _damp(sim.m, sim.d)
    traj = sim.run(duration)
    m, d = sim.m, sim.d
    root = int(m.jnt_dofadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "root")])
    speed = float(np.max(np.abs(d.qvel[root:root + 6])))
    if not speed <= tolerance:
        raise SimulationDiverged(float(traj.time[-1]), (
            f"the occupant did not settle in the seat: its pelvis still moves at {speed:.3g} "
            f"m/s or rad/s after {duration:.3g} s (allowed {tolerance:.3g}; settle longer, or "
            "check that a surface is under it)"))
    qpos = {}
    for j in range(m.njnt):
        name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j)
        if name in vehicle_model.VEHICLE_JOINTS:
            continue
        nq = {mujoco.mjtJoint.mjJNT_FREE: 7, mujoco.mjtJoint.mjJNT_BALL: 4}.get(
            mujoco.mjtJoint(int(m.jnt_type[j])), 1)
        a = int(m.jnt_qposadr[j])
        qpos[name] = d.qpos[a:a + nq].copy()
    act = {}
    for k in range(m.nu):
        if m.actuator_actnum[k]:
            a = int(m.actuator_actadr[k])
            act[mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, k)] = \
                d.act[a:a + int(m.actuator_actnum[k])].copy()
    return Settled(qpos, act, speed, duration)


def start_settled(sim: VehicleSimulation, settled: Settled) -> None:
    """Start `sim` (time 0, vehicle at rest) from a settled state: the occupant joints' qpos,
    every velocity 0, the Maxwell forces kept, the dissipated-energy accumulator 0."""
    m, d = sim.m, sim.d
    d.qvel[:] = 0.0
    for name, q in settled.qpos.items():
        j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)
        a = int(m.jnt_qposadr[j])
        d.qpos[a:a + q.size] = q
    for name, value in settled.act.items():
        k = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, name)
        if k >= 0:
            a = int(m.actuator_actadr[k])
            d.act[a:a + value.size] = value
    if sim.laws.layout.act_dissipation >= 0:
        d.act[sim.laws.layout.act_dissipation] = 0.0
    d.time = 0.0
    mujoco.mj_kinematics(m, d)
    mujoco.mj_comPos(m, d)
