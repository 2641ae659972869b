"""The vehicle in the model: a body on six forced coordinates, its interior surfaces and the
belts through the occupant (issue 12).

`add_vehicle(spec, vehicle, occ, free_lengths)` adds to an occupant's MjSpec (built with a free
root joint):
- body `vehicle`, child of the world, on slides `vehicle_x, vehicle_y, vehicle_z` and hinges
  `vehicle_yaw, vehicle_pitch, vehicle_roll` (Bowman's axes and order, as the occupant's bowman
  root joints), so its coordinates are Bowman's position and Euler angles of the vehicle frame;
  vom_mj.sim.forcing prescribes them exactly (vom.forcing: every other force is passive, no
  constraint is active). Its mass is nominal: a forced body's mass changes only the force that
  holds it on its prescription.
- a thin box geom per interior surface (drawn; MuJoCo contact is off, the contact forces are
  the penalty law of vom_mj.laws.contact, see `contact_pairs`);
- a spatial tendon `belt_<name>` per belt through sites `belt_<name>_<k>` (anchors on the
  vehicle, body points on the occupant), tension only: MuJoCo's tendon spring with the dead band
  [0, free length] and stiffness EA / free length (N/m), so the webbing pulls only when
  stretched beyond its free length (the taut path at t = 0 plus the slack).
The free lengths are measured on the model at the initial posture (vom_mj.sim.vehicle) and
passed in; None leaves the springs out (the first build, to measure the path).
"""

from __future__ import annotations

import mujoco
import numpy as np

from ..occupant.vehicle import VEHICLE_BODY, Vehicle
from .mjcf import C

VEHICLE_JOINTS = ("vehicle_x", "vehicle_y", "vehicle_z", "vehicle_yaw", "vehicle_pitch",
                  "vehicle_roll")
# Nominal mass and inertia of the forced vehicle body (kg, kg m^2): any positive value gives
# the same motion of the occupant (the forcing solves for the force that holds it).
VEHICLE_MASS = 1000.0
VEHICLE_INERTIA = 1000.0
_SURFACE_THICKNESS = 0.004  # m, of the drawn boxes (behind the plane)


def _mj(v) -> list[float]:
    return (C @ np.asarray(v, dtype=float)).tolist()


def body_names(occ) -> dict[str, str]:
    """Vehicle-file body names -> model body names: each element's name (from the occupant
    file, e.g. 'pelvis') and its number ('element3'), 'head', and 'vehicle'."""
    out = {VEHICLE_BODY: "vehicle", "head": "head"}
    for i, e in enumerate(occ.elements, 1):
        out[f"element{i}"] = f"element{i}"
        if e.name:
            out[e.name] = f"element{i}"
    return out


def surface_frame(surface) -> np.ndarray:
    """Rows: the surface's in-plane axis, normal x axis, normal (vehicle frame, Bowman)."""
    n = np.asarray(surface.normal, dtype=float)
    a = np.asarray(surface.axis, dtype=float)
    return np.array([a, np.cross(n, a), n])


def add_vehicle(spec: mujoco.MjSpec, vehicle: Vehicle, occ,
                free_lengths: dict[str, float] | None = None) -> mujoco.MjsBody:
    """Add the vehicle body, its surfaces (drawn) and its belts to an occupant's spec (see the
    module docstring); returns the vehicle body. free_lengths: {belt name: free length (m)}
    for the belt springs; None: tendons without springs."""
    names = body_names(occ)
    vehicle.check_bodies(sorted(k for k in names if k != VEHICLE_BODY))
    body = spec.worldbody.add_body(name="vehicle", pos=[0.0, 0.0, 0.0])
    for axis, name in zip(np.eye(3), VEHICLE_JOINTS[:3]):
        body.add_joint(name=name, type=mujoco.mjtJoint.mjJNT_SLIDE, axis=_mj(axis))
    for axis, name in zip((2, 1, 0), VEHICLE_JOINTS[3:]):
        body.add_joint(name=name, type=mujoco.mjtJoint.mjJNT_HINGE, axis=_mj(np.eye(3)[axis]))
    body.mass = VEHICLE_MASS
    body.inertia = [VEHICLE_INERTIA] * 3
    body.ipos = [0.0, 0.0, 0.0]
    body.iquat = [1.0, 0.0, 0.0, 0.0]
    body.explicitinertial = True
    for s in vehicle.surfaces:
        rows = surface_frame(s)
        mat = (C @ rows.T)  # columns: the box axes in MuJoCo's frame (C is a proper rotation)
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, mat.ravel())
        centre = np.asarray(s.point) - rows[2] * _SURFACE_THICKNESS
        geom = body.add_geom(name=f"surface_{s.name}", type=mujoco.mjtGeom.mjGEOM_BOX,
                             size=[s.half_size[0], s.half_size[1], _SURFACE_THICKNESS],
                             pos=_mj(centre), quat=quat.tolist(), rgba=[0.5, 0.5, 0.45, 0.35])
        geom.contype = 0
        geom.conaffinity = 0
        geom.mass = 0.0
    bodies = {b.name: b for b in spec.bodies}
    for belt in vehicle.belts:
        tendon = spec.add_tendon(name=f"belt_{belt.name}", width=0.012,
                                 rgba=[0.15, 0.2, 0.6, 1.0])
        for k, p in enumerate(belt.path):
            site = f"belt_{belt.name}_{k}"
            bodies[names[p.body]].add_site(name=site, pos=_mj(p.position), size=[0.008, 0, 0],
                                           rgba=[0.15, 0.2, 0.6, 1.0])
            tendon.wrap_site(site)
        if free_lengths is not None:
            free = float(free_lengths[belt.name])
            tendon.springlength = [0.0, free]
            tendon.stiffness = [belt.ea / free, 0.0, 0.0]
    return body


def belt_ids(m: mujoco.MjModel, vehicle: Vehicle) -> dict[str, int]:
    """Tendon ids of the vehicle's belts in a compiled model."""
    return {b.name: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_TENDON, f"belt_{b.name}")
            for b in vehicle.belts}


def belt_tension(m: mujoco.MjModel, d: mujoco.MjData, tendon: int) -> float:
    """Webbing tension (N, >= 0) of a belt tendon at the state in d (after mj_tendon): the
    tendon spring's force, positive when it pulls."""
    free = float(m.tendon_lengthspring[tendon, 1])
    stretch = float(d.ten_length[tendon]) - free
    if stretch <= 0.0:
        return 0.0
    k = float(m.tendon_stiffness[tendon])
    return k * stretch


def vehicle_dofs(m: mujoco.MjModel) -> tuple[int, int]:
    """(first qpos address, first dof address) of the vehicle's six joints."""
    j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, VEHICLE_JOINTS[0])
    if j < 0:
        raise ValueError("the model has no vehicle (joint vehicle_x)")
    return int(m.jnt_qposadr[j]), int(m.jnt_dofadr[j])


def ellipsoid_semi_axes(occ, body: str) -> tuple[float, float, float]:
    """Semi-axes (m, along the body's i, j, k) of a body's contact ellipsoid: the element's
    `ellipsoid` from the occupant file when given, else the drawn one (torso elements 4.5 in
    deep and 6.5 in wide, legs 2.5 in, half the length along k; the head 4.25, 3.0, 6.0 in)."""
    from .mjcf import IN

    if body == "head":
        given = getattr(occ.head, "ellipsoid", None)
        return tuple(given) if given else (4.25 * IN, 3.0 * IN, 6.0 * IN)
    i = int(body[len("element"):])
    e = occ.elements[i - 1]
    given = getattr(e, "ellipsoid", None)
    if given:
        return tuple(given)
    wide = 6.5 * IN if i <= 3 else 2.5 * IN
    deep = 4.5 * IN if i <= 3 else 2.5 * IN
    return (deep, wide, e.length / 2)


def contact_pairs(vehicle: Vehicle, occ) -> list:
    """The contact pairs (vom_mj.laws.contact.ContactPair, in the bodies' MuJoCo frames) of
    every surface with every occupant body it touches: the body's ellipsoid at its mass centre
    against the surface's rectangle on the vehicle body."""
    from ..laws.contact import ContactPair

    names = body_names(occ)
    vehicle.check_bodies(sorted(k for k in names if k != VEHICLE_BODY))
    out = []
    for s in vehicle.surfaces:
        for b in s.touches:
            body = names[b]
            out.append(ContactPair(
                name=f"{s.name}|{b}".replace(" ", "_"), ellipsoid_body=body,
                plane_body="vehicle", semi_axes=ellipsoid_semi_axes(occ, body),
                stiffness=s.k, point=tuple(_mj(s.point)), normal=tuple(_mj(s.normal)),
                axis=tuple(_mj(s.axis)), extent=tuple(s.half_size), damping=s.c,
                friction=s.friction, slip_velocity=s.slip_velocity,
                set_fraction=s.permanent_set, unload_exponent=s.unloading_exponent,
                damping_ramp=s.damping_ramp))
    return out
