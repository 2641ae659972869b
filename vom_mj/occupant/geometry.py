"""The occupant's geometry in its reference configuration, and its Maxwell elements.

Derived from the parameters alone (SPEC §3): the mass centres and orientations of the reference
posture, the joint points in each element's frame, N-T and N-H, the reference neck vector, and
the active muscle elements in the order of their act states.

The reference posture is the straight posture when every torso joint is straight (the default).
A torso joint with a neutral frame (Joint.neutral, the lower body's orientation relative to the
upper one) is in it there: element 1 is upright, element i+1's axes are N_i times element i's
(A_(i+1) = N_i A_i) and each element hangs from its upper joint point, so the reference posture
is the posture in which every joint quantity is 0, the model's qpos0. Every stage that needs them (the laws, the model
and its plugin config, postures, reports) takes them from here, so they are computed one way.
Units: m; Bowman's axes (x forward, y right, z down).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np

from .parameters import Occupant

# Muscle elements in a fixed order: (name, joint block attribute, muscle attribute).
NECK_MUSCLES = (("nt_bending", "nt", "muscle_bending"), ("nh_bending", "nh", "muscle_bending"),
                ("ht_twist", "ht", "muscle_twist"))


@dataclass(frozen=True)
class Geometry:
    """Reference-configuration geometry in Bowman's axes (m)."""

    com: np.ndarray          # (n, 3) element mass centres, element 1 at the origin
    rotation: np.ndarray     # (n, 3, 3) element A matrices (rows i, j, k), element 1 upright
    neutral: np.ndarray      # (n-1, 3, 3) N of each torso joint (identity: straight)
    joint_upper: np.ndarray  # (n-1, 3) joint i's point in e_(i+1) (the lower element)
    joint_lower: np.ndarray  # (n-1, 3) joint i's point in e_i (the upper element)
    nt: np.ndarray           # N-T in e_1
    nh: np.ndarray           # N-H in e_h
    s0: np.ndarray           # neck vector of the reference configuration (0, 0, -l_eq)
    head: np.ndarray         # head mass centre


def neutral_matrix(angles) -> np.ndarray:
    """N of a neutral frame: the A matrix (SPEC §2: rows i, j, k) of Bowman yaw, pitch, roll
    (rad) by SPEC §2's closed form, the product plugins/occupant/occupant.c computes too. For
    a joint: the lower body's axes relative to the upper one in the neutral posture, b = N a
    (vom_mj.laws.kinematics re-exports it)."""
    psi, theta, phi = (float(x) for x in angles)
    cps, sps, cth, sth = np.cos(psi), np.sin(psi), np.cos(theta), np.sin(theta)
    cph, sph = np.cos(phi), np.sin(phi)
    return np.array([
        [cps * cth, sps * cth, -sth],
        [cps * sth * sph - sps * cph, sps * sth * sph + cps * cph, cth * sph],
        [cps * sth * cph + sps * sph, sps * sth * cph - cps * sph, cth * cph],
    ])


def geometry(occ: Occupant) -> Geometry:
    """Joint points, reference orientations and mass-centre positions (SPEC §3), m.

    Orientations: A_1 = I, A_(i+1) = N_i A_i (N_i = I for a straight joint, so the straight
    posture is unchanged). Mass centres: element i+1's hangs from joint i, com_(i+1) = com_i +
    A_i^T p_lower - A_(i+1)^T p_upper with p the joint points in each element's own frame."""
    n = occ.n
    el = occ.elements
    com = np.zeros((n, 3))
    rot = np.tile(np.eye(3), (n, 1, 1))
    neutral = np.tile(np.eye(3), (max(n - 1, 0), 1, 1))
    upper = np.zeros((max(n - 1, 0), 3))
    lower = np.zeros((max(n - 1, 0), 3))
    for i in range(n - 1):
        a, b = el[i], el[i + 1]
        lower[i] = (-a.offset, 0.0, a.length / 2)
        if i == 2 and occ.hip is not None:
            lower[i] = (occ.hip[0], 0.0, occ.hip[1])
        upper[i] = (-b.offset, 0.0, -b.length / 2)
        if occ.joints[i].straight and not (rot[i] != np.eye(3)).any():
            com[i + 1] = com[i] + lower[i] - upper[i]  # the straight posture, as always
            continue
        if not occ.joints[i].straight:
            neutral[i] = neutral_matrix(occ.joints[i].neutral)
        rot[i + 1] = neutral[i] @ rot[i]
        com[i + 1] = com[i] + rot[i].T @ lower[i] - rot[i + 1].T @ upper[i]
    nt = np.array([-occ.t0, 0.0, -el[0].length / 2])
    nh = np.array([-occ.head.d, 0.0, occ.head.r])
    s0 = neck_rest(occ)
    return Geometry(com, rot, neutral, upper, lower, nt, nh, s0, nt + s0 - nh)


def neck_rest(occ: Occupant) -> np.ndarray:
    """s0: the neck vector of the reference configuration, (0, 0, -l_eq) in e_1 (m)."""
    return np.array([0.0, 0.0, -occ.neck.l_eq])


def neutral_frames(occ: Occupant) -> list[np.ndarray | None]:
    """N of every torso joint, None where the joint is straight (the laws skip the product)."""
    return [None if j.straight else neutral_matrix(j.neutral) for j in occ.joints]


def muscle_elements(occ: Occupant) -> list[tuple[str, object]]:
    """Active Maxwell elements (name, Muscle) in the order of their act states."""
    out = []
    for i, j in enumerate(occ.joints, 1):
        for kind in ("bending", "twist"):
            m = getattr(j, f"muscle_{kind}")
            if m.active:
                out.append((f"joint{i}_{kind}", m))
    for name, block, attr in NECK_MUSCLES:
        m = getattr(getattr(occ, block), attr)
        if m.active:
            out.append((name, m))
    if occ.neck.muscle.active:
        out.append(("neck_length", occ.neck.muscle))
    return out


# Joint-block and neck fields that enter only the laws (the plugin's config, the Python
# reference), never a compiled model's tree, inertias or options.
BLOCK_LAWS = ("stop_front", "stop_back", "stop_side", "stop_twist", "ramp",
              "stop_bending_k", "stop_bending_c", "stop_twist_k", "stop_twist_c",
              "elastic_bending_k", "elastic_bending_c", "elastic_twist_k", "elastic_twist_c",
              "muscle_bending", "muscle_twist")
NECK_LAWS = ("k", "c", "muscle")


def _blanked(occ: Occupant, block_fields: tuple, neck_fields: tuple) -> Occupant:
    """A shallow copy of the occupant with `block_fields` of every joint block (torso joints,
    N-T, N-H, H-T) and `neck_fields` of the neck length set to None: a memo key's occupant."""
    def blank(obj, fields):
        out = copy.copy(obj)
        for f in fields:
            setattr(out, f, None)
        return out

    bare = copy.copy(occ)
    bare.joints = [blank(j, block_fields) for j in occ.joints]
    bare.nt, bare.nh, bare.ht = (blank(b, block_fields) for b in (occ.nt, occ.nh, occ.ht))
    bare.neck = blank(occ.neck, neck_fields)
    return bare


def structure(occ: Occupant, actuators: bool = True) -> tuple:
    """What a compiled model of the occupant depends on: the occupant with every law-only
    field (BLOCK_LAWS, NECK_LAWS) blanked, and the names of its active Maxwell elements (their
    actuators). Any other field, known or added later, stays in: equal structures compile to
    the same model. Picklable (the model caches key on its pickle). actuators=False leaves
    the Maxwell elements out: what kinematics alone depend on (the memos of centres and
    start rates)."""
    bare = _blanked(occ, BLOCK_LAWS, NECK_LAWS)
    return bare, (tuple(name for name, _ in muscle_elements(occ)) if actuators else None)


def without_muscles(occ: Occupant) -> Occupant:
    """A shallow copy of the occupant with its Maxwell elements' fields set to None, for the
    keys of memos whose values do not depend on them (statics: the muscles start at zero force
    and load nothing at rest). Not an occupant to build or run."""
    return _blanked(occ, ("muscle_bending", "muscle_twist"), ("muscle",))
