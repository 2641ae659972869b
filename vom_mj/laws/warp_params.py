"""Host side of the Warp laws (laws/warp_laws.py): the per-world parameter block built from
Occupant objects, the slot layout of a compiled model, and `WarpLaws`, the float64 evaluation
of a batch of states (each world its own occupant and elastic references).

All worlds share one compiled model, so what the model is built from must be the same in
every world: masses, inertias, lengths, offsets, head, hip, l_eq, neutral frames, gravity and
the set of active Maxwell elements (their act states). What varies per world: every law's
coefficients (stops and their angles and ramp, elastic, Kelvin, muscle levels and a1..a3),
the elastic references and the state. A batch that differs in model structure is refused
(`Unsupported`, naming the world and what differs).
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np

from ..occupant.parameters import Occupant
from . import kinematics as kin
from .reference import Layout, References

# The Joint fields only the laws read (everything else of an Occupant shapes the model).
LAW_FIELDS = ("stop_front", "stop_back", "stop_side", "stop_twist", "ramp", "stop_bending_k",
              "stop_bending_c", "stop_twist_k", "stop_twist_c", "elastic_bending_k",
              "elastic_bending_c", "elastic_twist_k", "elastic_twist_c")


class Unsupported(NotImplementedError):
    """A model, batch or run the Warp path does not support (MuJoCo Warp's refusal style)."""


def structure(occ: Occupant) -> Occupant:
    """The occupant with its law coefficients blanked: equal for two occupants exactly when
    they compile to the same model (muscles reduced to whether they are active)."""
    out = occ.copy()
    for block in out.joints + [out.nt, out.nh, out.ht]:
        for name in LAW_FIELDS:
            setattr(block, name, None)
        block.muscle_bending = block.muscle_bending.active
        block.muscle_twist = block.muscle_twist.active
    out.neck = dataclasses.replace(out.neck, k=None, c=None, muscle=out.neck.muscle.active)
    return out


def check_batch(occs: list[Occupant]) -> None:
    """Refuse a batch whose worlds would need different models."""
    if not occs:
        raise Unsupported("a Warp batch needs at least one world (occupant)")
    first = structure(occs[0])
    for w, occ in enumerate(occs[1:], 1):
        other = structure(occ)
        if other != first:
            diff = [f.name for f in dataclasses.fields(first)
                    if getattr(first, f.name) != getattr(other, f.name)]
            raise Unsupported(
                f"world {w}: its occupant differs from world 0 in what the model is built from "
                f"({', '.join(diff)}); MuJoCo Warp batches worlds of one model, so only law "
                f"coefficients, muscle levels, elastic references and states may vary per world")


def body_slots(layout: Layout) -> list[int]:
    """Body ids of the slots: elements 1..n, then the head."""
    return list(layout.elements) + [layout.head]


def dof_mask(m: mujoco.MjModel, bodies: list[int]) -> np.ndarray:
    """mask[s, j] = 1 where dof j moves body bodies[s] (its own dofs and its ancestors')."""
    mask = np.zeros((len(bodies), m.nv), dtype=np.int32)
    for s, b in enumerate(bodies):
        chain = set()
        while b > 0:
            chain.add(b)
            b = int(m.body_parentid[b])
        mask[s] = [int(m.dof_bodyid[j]) in chain for j in range(m.nv)]
    return mask


def _slots(occ: Occupant, layout: Layout) -> tuple[np.ndarray, int]:
    """Act address of each block's bending and twist element (-1: none) and of the neck's."""
    def adr(name):
        return layout.act_muscle + layout.muscles.index(name) if name in layout.muscles else -1
    nj = len(occ.joints)
    slot = np.full((nj + 3, 2), -1, dtype=np.int32)
    for i in range(nj):
        slot[i] = adr(f"joint{i + 1}_bending"), adr(f"joint{i + 1}_twist")
    slot[nj, 0], slot[nj + 1, 0], slot[nj + 2, 1] = adr("nt_bending"), adr("nh_bending"), adr("ht_twist")
    return slot, adr("neck_length")


def parameter_arrays(occs: list[Occupant], refs: list[References], layout: Layout) -> dict:
    """The Params fields as numpy arrays (float64, world first; see warp_laws.Params)."""
    nw, nj = len(occs), len(occs[0].joints)
    out = {
        "stop_angles": np.zeros((nw, nj + 3, 5)), "stop": np.zeros((nw, nj + 3, 4, 3)),
        "elastic": np.zeros((nw, nj + 3, 4, 3)), "muscle": np.zeros((nw, nj + 3, 2, 2)),
        "neutral": np.zeros((nw, nj, 3, 3)), "segment": np.zeros((nw, nj, 3)),
        "kelvin": np.zeros((nw, 2, 3)), "l_eq": np.zeros(nw), "neck_muscle": np.zeros((nw, 2)),
        "w0": np.zeros((nw, nj, 3)), "psi0": np.zeros((nw, nj)), "s0": np.zeros((nw, 3)),
        "c0": np.zeros((nw, 3)), "psih0": np.zeros(nw),
    }
    for w, (occ, ref) in enumerate(zip(occs, refs)):
        for b, block in enumerate(occ.joints + [occ.nt, occ.nh, occ.ht]):
            out["stop_angles"][w, b] = (block.stop_front, block.stop_back, block.stop_side,
                                        block.stop_twist, block.ramp)
            out["stop"][w, b] = (block.stop_bending_k, block.stop_bending_c, block.stop_twist_k,
                                 block.stop_twist_c)
            out["elastic"][w, b] = (block.elastic_bending_k, block.elastic_bending_c,
                                    block.elastic_twist_k, block.elastic_twist_c)
            for kind, mu in enumerate((block.muscle_bending, block.muscle_twist)):
                out["muscle"][w, b, kind] = (mu.k, mu.c)
        for i, j in enumerate(occ.joints):
            out["neutral"][w, i] = np.eye(3) if j.straight else kin.neutral_matrix(j.neutral)
            out["segment"][w, i] = (occ.elements[i].offset, occ.elements[i].length,
                                    occ.elements[i + 1].offset)
            out["w0"][w, i] = ref.w0[i]
            out["psi0"][w, i] = ref.psi0[i]
        out["kelvin"][w] = (occ.neck.k, occ.neck.c)
        out["l_eq"][w] = occ.neck.l_eq
        out["neck_muscle"][w] = (occ.neck.muscle.k, occ.neck.muscle.c)
        out["s0"][w], out["c0"][w], out["psih0"][w] = ref.s0, ref.c0, ref.psih0
    return out


class WarpLaws:
    """The Warp laws of a batch of worlds on one compiled model (forces="reference").

    occs, refs: one Occupant and one References per world. device: a Warp device ("cpu",
    "cuda:0"). `evaluate(datas)` runs the laws at MuJoCo (CPU, float64) states; the MuJoCo Warp
    path (sim/warp_path.py) fills the same work arrays on the device instead.
    """

    def __init__(self, m: mujoco.MjModel, occs: list[Occupant], refs: list[References],
                 device: str = "cpu"):
        import warp as wp

        from . import warp_laws as wl

        check_batch(occs)
        if len(refs) != len(occs):
            raise Unsupported(f"{len(occs)} occupants but {len(refs)} elastic references")
        self.wp, self.wl, self.m, self.device = wp, wl, m, device
        self.layout = Layout.of(m, occs[0])
        self.nworld, self.nj = len(occs), len(occs[0].joints)
        self.bodies = body_slots(self.layout)
        slot, neck_slot = _slots(occs[0], self.layout)
        arrays = parameter_arrays(occs, refs, self.layout)
        dtypes = {"stop": wp.vec3d, "elastic": wp.vec3d, "muscle": wp.vec2d, "neutral": wp.mat33d,
                  "segment": wp.vec3d, "kelvin": wp.vec3d, "neck_muscle": wp.vec2d,
                  "w0": wp.vec3d, "s0": wp.vec3d, "c0": wp.vec3d}
        p = wl.Params()
        for name, value in arrays.items():
            setattr(p, name, wp.array(value, dtype=dtypes.get(name, wp.float64), device=device))
        p.slot = wp.array(slot, dtype=wp.int32, device=device)
        p.neck_slot = int(neck_slot)
        self.params = p
        self.mask = wp.array(dof_mask(m, self.bodies), dtype=wp.int32, device=device)
        nw, ns = self.nworld, len(self.bodies)
        self.axes = wp.zeros((nw, ns), dtype=wp.mat33d, device=device)
        self.omega = wp.zeros((nw, ns), dtype=wp.vec3d, device=device)
        self.cdof = wp.zeros((nw, m.nv), dtype=wp.vec3d, device=device)
        self.sq = wp.zeros(nw, dtype=wp.vec3d, device=device)
        self.sv = wp.zeros(nw, dtype=wp.vec3d, device=device)
        self.act = wp.zeros((nw, m.na), dtype=wp.float64, device=device)
        self.torque = wp.zeros((nw, ns), dtype=wp.vec3d, device=device)
        self.qfrc = wp.zeros((nw, m.nv), dtype=wp.float64, device=device)
        self.rate = wp.zeros((nw, m.na), dtype=wp.float64, device=device)

    def launch(self) -> None:
        """Run the laws on the work arrays (axes ... act) into qfrc and rate."""
        lay = self.layout
        self.wp.launch(self.wl.occupant_laws, dim=self.nworld, device=self.device,
                       inputs=[self.nj, self.m.nv, lay.slide_dof, lay.act_dissipation,
                               self.params, self.axes, self.omega, self.cdof, self.mask,
                               self.sq, self.sv, self.act, self.torque],
                       outputs=[self.qfrc, self.rate])

    def evaluate(self, datas: list[mujoco.MjData]) -> tuple[np.ndarray, np.ndarray]:
        """Generalized forces (nworld, nv) and act rates (nworld, na) at MuJoCo states, one
        MjData per world with positions and velocities computed (mj_forward)."""
        if len(datas) != self.nworld:
            raise Unsupported(f"{len(datas)} states for {self.nworld} worlds")
        lay, wp = self.layout, self.wp
        axes = np.array([[kin.bowman_axes(d.xmat[b]) for b in self.bodies] for d in datas])
        omega = np.array([[d.cvel[b, :3] for b in self.bodies] for d in datas])
        neck = [lay.neck(d) for d in datas]
        host = {"axes": axes, "omega": omega, "cdof": np.array([d.cdof[:, :3] for d in datas]),
                "sq": np.array([s for s, _ in neck]), "sv": np.array([v for _, v in neck]),
                "act": np.array([d.act for d in datas]).reshape(self.nworld, self.m.na)}
        for name, value in host.items():
            target = getattr(self, name)
            target.assign(wp.array(value, dtype=target.dtype, device=self.device))
        self.launch()
        return self.qfrc.numpy().copy(), self.rate.numpy().copy()
