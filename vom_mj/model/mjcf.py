"""The occupant's MJCF, built with mujoco.MjSpec.

Bodies `element1..n` (1 = chest) and `head`; torso joints `joint1..joint(n-1)` are balls at
Bowman's off-centre joint points; the head hangs on three slides `neck_x, neck_y, neck_z`
(the N-T -> N-H vector in e_1, Bowman's axes) and a ball `nh` at N-H. Any element can be the
root, with a free joint or with slides plus yaw, pitch, roll hinges in Bowman's order
(`root_x .. root_roll`). Geoms are visual only; masses and inertias are explicit.

The reference configuration (qpos0) is the straight posture: every element aligned with the
inertial axes, element 1's mass centre at the origin when it is the root, the neck vertical at
l_eq. Postures are set through vom_mj.sim.state.

Torso joints with neutral frames (Joint.neutral): qpos0 is then the reference posture of
vom_mj.occupant.geometry, every joint in its neutral posture (element 1 upright, A_(i+1) =
N_i A_i), so a ball at zero rotation is the joint's neutral posture and every joint quantity
is 0 at qpos0. Each element's body frame is its reference orientation relative to its parent
(body quat = C A_p A_i^T C), placed so the two joint points coincide. The root body takes its
reference orientation with a free joint; with the bowman root joint it stays aligned with the
inertial axes (so its hinge angles are Bowman's inertial yaw, pitch, roll), which turns the
whole reference posture rigidly by A_root^T there. Straight joints: nothing changes.
"""

from __future__ import annotations

import mujoco
import numpy as np

from ..laws.kinematics import C
from ..laws.reference import Layout, References
from ..occupant.geometry import geometry, muscle_elements, structure
from ..occupant.kept import Kept, inputs_key
from ..occupant.parameters import Occupant
from .plugin import add_plugin

IN = 0.0254
ROOT_JOINTS = ("free", "bowman")
def parents(n: int, root: int) -> dict[int, int]:
    """Parent element (1-based) of every element for a chain rooted at `root`."""
    return {i: (i + 1 if i < root else i - 1) for i in range(1, n + 1) if i != root}


def _mj(v) -> list[float]:
    return (C @ np.asarray(v, dtype=float)).tolist()


def _mj_quat(a_parent: np.ndarray, a_child: np.ndarray) -> list[float] | None:
    """MuJoCo body quat of a child whose Bowman A matrix is a_child in a parent whose A matrix
    is a_parent (C a_parent a_child^T C); None when the two are aligned."""
    rel = a_parent @ a_child.T
    if not (rel != np.eye(3)).any():
        return None
    q = np.empty(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(C @ rel @ C).reshape(9))
    return q.tolist()


def _set_inertia(body, mass, inertia):
    body.mass = float(mass)
    body.inertia = [float(x) for x in inertia]
    body.ipos = [0.0, 0.0, 0.0]
    body.iquat = [1.0, 0.0, 0.0, 0.0]
    body.explicitinertial = True


def _visual(body, size, rgba, name):
    geom = body.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_ELLIPSOID, size=size, rgba=rgba)
    geom.contype = 0
    geom.conaffinity = 0
    geom.mass = 0.0
    return geom


def build_spec(occ: Occupant, root: int = 1, root_joint: str = "free",
               timestep: float = 1e-4, forces: str = "reference", refs=None,
               drawn: bool = True) -> mujoco.MjSpec:
    """The occupant as an MjSpec.

    root: element (1..n) at the top of the kinematic tree (forcing needs the forced element
    there). root_joint: "free" or "bowman" (x, y, z slides then yaw, pitch, roll hinges).
    forces: "reference" adds `user`-dynamics actuators whose act states are the Maxwell forces
    (the Python reference fills in forces and rates); "plugin" configures the engine plugin
    (vom_mj.model.plugin) from the occupant and the elastic references `refs` (physics.References;
    None: the references of the straight reference posture).
    drawn: with what only a picture uses, the light, the three cameras and the neck drawn as a
    tendon from N-T to N-H (the default: exported and viewed models). The simulations take
    drawn=False: MuJoCo computes those at every evaluation (camera and light poses, the
    tendon's length and Jacobian), 10% of a side crash's evaluation; the bodies, joints, sites
    and qpos layout are the same either way.
    """
    occ.validate()
    n = occ.n
    if not 1 <= root <= n:
        raise ValueError(f"root = {root!r}: allowed range is 1..{n} (torso elements)")
    if root_joint not in ROOT_JOINTS:
        raise ValueError(f"root_joint = {root_joint!r}: allowed values are {', '.join(ROOT_JOINTS)}")
    geo = geometry(occ)
    spec = mujoco.MjSpec()
    spec.modelname = f"vom_n{n}"
    spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
    spec.compiler.autolimits = True
    opt = spec.option
    opt.timestep = timestep
    opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    opt.gravity = [0.0, 0.0, -occ.gravity if occ.gravity_on else 0.0]
    opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    spec.visual.global_.offwidth = 1280
    spec.visual.global_.offheight = 720

    world = spec.worldbody
    if drawn:
        world.add_light(name="key", pos=[1.0, -2.0, 2.0], dir=[-0.4, 0.8, -0.6])
        world.add_camera(name="side", pos=[0.0, -2.2, -0.1], xyaxes=[1, 0, 0, 0, 0, 1])
        world.add_camera(name="front", pos=[2.2, 0.0, -0.1], xyaxes=[0, 1, 0, 0, 0, 1])
        world.add_camera(name="oblique", pos=[1.6, -1.6, 0.5],
                         xyaxes=[0.7071, 0.7071, 0, -0.15, 0.15, 0.977])

    bodies = {}
    par = parents(n, root)
    colors = [[0.55, 0.6, 0.75, 1], [0.6, 0.65, 0.8, 1], [0.5, 0.55, 0.7, 1],
              [0.45, 0.5, 0.65, 1], [0.4, 0.45, 0.6, 1]]
    order = [root] + sorted(par, key=lambda i: abs(i - root))
    for i in order:
        el = occ.elements[i - 1]
        if i == root:
            body = world.add_body(name=f"element{i}", pos=[0.0, 0.0, 0.0])
            if root_joint == "free":
                quat = _mj_quat(np.eye(3), geo.rotation[i - 1])
                if quat is not None:
                    body.quat = quat
                body.add_freejoint(name="root")
            else:
                for axis, name in zip(np.eye(3), ("root_x", "root_y", "root_z")):
                    body.add_joint(name=name, type=mujoco.mjtJoint.mjJNT_SLIDE, axis=_mj(axis))
                for axis, name in zip((2, 1, 0), ("root_yaw", "root_pitch", "root_roll")):
                    body.add_joint(name=name, type=mujoco.mjtJoint.mjJNT_HINGE,
                                   axis=_mj(np.eye(3)[axis]))
        else:
            p = par[i]
            rp = geo.rotation[p - 1]  # parent frame components of the mass-centre offset
            body = bodies[p].add_body(name=f"element{i}",
                                      pos=_mj(rp @ (geo.com[i - 1] - geo.com[p - 1])))
            quat = _mj_quat(rp, geo.rotation[i - 1])
            if quat is not None:
                body.quat = quat
            # Joint between elements min(i, p) (above) and max(i, p) (below).
            j = min(i, p)
            point = geo.joint_upper[j - 1] if i > p else geo.joint_lower[j - 1]
            body.add_joint(name=f"joint{j}", type=mujoco.mjtJoint.mjJNT_BALL, pos=_mj(point))
        _set_inertia(body, el.mass, el.inertia)
        wide = 6.5 * IN if i <= 3 else 2.5 * IN
        deep = 4.5 * IN if i <= 3 else 2.5 * IN
        _visual(body, [deep, wide, el.length / 2], colors[(i - 1) % len(colors)], f"element{i}_geom")
        if i < n:
            body.add_site(name=f"joint{i}_site", pos=_mj(geo.joint_lower[i - 1]), size=[0.01, 0, 0])
        body.add_site(name=f"element{i}_com", pos=[0, 0, 0], size=[0.012, 0, 0],
                      rgba=[0.9, 0.3, 0.2, 1])
        bodies[i] = body

    chest = bodies[1]
    chest.add_site(name="nt", pos=_mj(geo.nt), size=[0.012, 0, 0], rgba=[0.2, 0.7, 0.3, 1])
    head = chest.add_body(name="head", pos=_mj(geo.head))
    for axis, name in zip(np.eye(3), ("neck_x", "neck_y", "neck_z")):
        head.add_joint(name=name, type=mujoco.mjtJoint.mjJNT_SLIDE, axis=_mj(axis))
    head.add_joint(name="nh", type=mujoco.mjtJoint.mjJNT_BALL, pos=_mj(geo.nh))
    _set_inertia(head, occ.head.mass, occ.head.inertia)
    _visual(head, [4.25 * IN, 3.0 * IN, 6.0 * IN], [0.85, 0.7, 0.6, 1], "head_geom")
    head.add_site(name="nh_site", pos=_mj(geo.nh), size=[0.012, 0, 0], rgba=[0.2, 0.7, 0.3, 1])
    head.add_site(name="head_com", pos=[0, 0, 0], size=[0.012, 0, 0], rgba=[0.9, 0.3, 0.2, 1])
    if drawn:
        tendon = spec.add_tendon(name="neck", width=0.025, rgba=[0.8, 0.6, 0.5, 1])
        tendon.wrap_site("nt")
        tendon.wrap_site("nh_site")

    if forces == "plugin":
        add_plugin(spec, occ, refs if refs is not None else straight_references(occ))
    elif forces == "reference":
        for name, muscle in muscle_elements(occ):
            act = spec.add_actuator(name=f"muscle_{name}", target="neck_x")
            act.trntype = mujoco.mjtTrn.mjTRN_JOINT
            act.dyntype = mujoco.mjtDyn.mjDYN_USER
            act.gaintype = mujoco.mjtGain.mjGAIN_FIXED
            act.gainprm[0] = 0.0
            act.biastype = mujoco.mjtBias.mjBIAS_NONE
            if name == "neck_length":
                act.actlimited = True
                act.actrange = [-1e12, 0.0]
        acc = spec.add_actuator(name="dissipation", target="neck_x")
        acc.trntype = mujoco.mjtTrn.mjTRN_JOINT
        acc.dyntype = mujoco.mjtDyn.mjDYN_USER
        acc.gainprm[0] = 0.0
    else:
        raise ValueError(f"forces = {forces!r}: allowed values are reference, plugin")
    return spec


def straight_references(occ: Occupant):
    """Elastic references (vom_mj.laws.reference.References) of the reference posture (qpos0),
    the plugin's default: the straight posture, or with neutral frames the posture with every
    joint in its neutral posture (w0 = (0, 0, 1), psi0 = 0 there too, as measured from a')."""
    m = kinematic_model(occ)
    d = mujoco.MjData(m)
    return References.of(m, d, Layout.of(m, occ))


def build_model(occ: Occupant, **kwargs) -> mujoco.MjModel:
    """Compile the occupant's MjSpec (see build_spec for the options)."""
    return build_spec(occ, **kwargs).compile()


KINEMATIC = Kept(64)     # kinematic_model's compiled models by structure


def kinematic_model(occ: Occupant, root: int = 1, root_joint: str = "free") -> mujoco.MjModel:
    """The reference-path model of the occupant (build_model(occ, root, root_joint,
    forces="reference", drawn=False)), compiled once per process for each structure
    (occupant.geometry.structure: the tree, inertias, gravity, active Maxwell elements) and
    shared by every caller: for kinematics, postures, elastic references, impulses and the
    Python laws' statics (state.apply, References, Laws, mj_forward at rest), which never step
    or change it. Compiling costs 1-2 ms, and a scenario's set-up needs several. The first
    occupant of a structure is validated as it compiles (build_spec); occupants are validated
    where they are made (parameters.occupant_from_dict)."""
    return KINEMATIC.get(inputs_key(structure(occ), int(root), str(root_joint)),
                         lambda: build_model(occ, root=root, root_joint=root_joint,
                                             forces="reference", drawn=False))


def to_xml(occ: Occupant, **kwargs) -> str:
    """The occupant's MJCF text."""
    spec = build_spec(occ, **kwargs)
    spec.compile()
    return spec.to_xml()
