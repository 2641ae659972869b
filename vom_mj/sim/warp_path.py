"""The occupant on MuJoCo Warp: many worlds of one model at once, the laws as Warp callbacks.

MuJoCo Warp (`mujoco_warp`) runs no C engine plugins, so the laws come from
vom_mj.laws.warp_laws: `Model.callback.passive` gathers each world's state into float64 work
arrays, runs the laws' kernel and adds the generalized force to `qfrc_passive`; `act_dyn`
writes the Maxwell force rates and the dissipated power to `act_dot` of the USER-dynamics
actuators that the reference model (model.mjcf, forces="reference") carries, so the Maxwell
forces and the dissipated energy are act states integrated by MuJoCo Warp's RK4, as on the
other paths. Each world has its own occupant law coefficients, elastic references and state
(laws.warp_params).

Precision: MuJoCo Warp 4.0.0 computes in float32 throughout (its kernels' `float` is
wp.float32); the laws are evaluated in float64 from float32 states and their forces are
rounded to float32. A MuJoCo Warp trajectory therefore agrees with the float64 CPU paths to
float32 accuracy, not 1e-8; the laws themselves are held to 1e-10 in float64 (laws.warp_params
.WarpLaws, and `install_cpu`, which drives CPU MuJoCo with the Warp kernel).

Forced motion (SPEC §5): `forcings`, one vom_mj.sim.forcing.Forcing per world, imposed
exactly by the control callback of sim.warp_forcing (the same coordinates in every world, each
world its own prescription).

Refused (`Unsupported`): C engine plugins (forces="plugin", vehicle contacts, vom.forcing),
actuators other than the laws' own, integrators other than RK4 and Euler (MuJoCo's implicit
integrators leave custom passive forces out of their damping derivative; forced batches take
RK4 only).
"""

from __future__ import annotations

import contextlib
import copy

import mujoco
import numpy as np

from ..laws.reference import Layout, References
from ..laws.warp_params import Unsupported, WarpLaws
from ..occupant.parameters import Occupant

INTEGRATORS = (mujoco.mjtIntegrator.mjINT_RK4, mujoco.mjtIntegrator.mjINT_EULER)


def check_model(m: mujoco.MjModel, occ: Occupant) -> None:
    """Refuse a model the Warp path cannot run, naming what it has."""
    if m.nplugin:
        raise Unsupported(f"the model uses {m.nplugin} C engine plugin instance(s) (vom.occupant, "
                          "vom.contact or vom.forcing); MuJoCo Warp runs no engine plugins: build "
                          "the occupant alone with forces='reference'")
    if m.opt.integrator not in INTEGRATORS:
        name = mujoco.mjtIntegrator(m.opt.integrator).name
        raise Unsupported(f"integrator {name}: the Warp path runs RK4 or Euler (MuJoCo's implicit "
                          "integrators leave custom passive forces out of their damping derivative)")
    lay = Layout.of(m, occ)
    ours = {f"muscle_{name}" for name in lay.muscles} | {"dissipation"}
    for a in range(m.nu):
        name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, a)
        if name not in ours or m.actuator_dyntype[a] != mujoco.mjtDyn.mjDYN_USER:
            raise Unsupported(f"actuator {name!r}: the Warp path runs only the laws' own "
                              "USER-dynamics actuators (muscles and the dissipation accumulator)")


def integrated_copy(m: mujoco.MjModel) -> mujoco.MjModel:
    """The model MuJoCo Warp gets: the laws' USER-dynamics actuators made INTEGRATOR ones.

    MuJoCo Warp 4.0.0 holds USER-dynamics act states constant (support.next_act returns the act
    unchanged for DynType.USER), where C MuJoCo integrates them with the act_dot of
    mjcb_act_dyn. An INTEGRATOR actuator is advanced as C MuJoCo advances a USER one (act +=
    act_dot h, clamped to actrange at the end of a step), and MuJoCo Warp calls the act_dyn
    callback after its own act_dot for every actuator, so the callback's rates are integrated.
    Gain 0 and no bias: the actuators still apply no force."""
    out = copy.copy(m)
    user = out.actuator_dyntype == mujoco.mjtDyn.mjDYN_USER
    out.actuator_dyntype[user] = mujoco.mjtDyn.mjDYN_INTEGRATOR
    return out


def _kernels():
    """The gather, scatter and act-rate kernels (built on first use: Warp imported lazily)."""
    import warp as wp

    f64 = wp.float64

    @wp.kernel
    def gather(bodies: wp.array(dtype=wp.int32), slide_qpos: int, slide_dof: int, s0: wp.vec3d,
               xmat: wp.array2d(dtype=wp.mat33), cvel: wp.array2d(dtype=wp.spatial_vector),
               cdof: wp.array2d(dtype=wp.spatial_vector), qpos: wp.array2d(dtype=float),
               qvel: wp.array2d(dtype=float), act: wp.array2d(dtype=float),
               axes: wp.array2d(dtype=wp.mat33d), omega: wp.array2d(dtype=wp.vec3d),
               cdof64: wp.array2d(dtype=wp.vec3d), sq: wp.array(dtype=wp.vec3d),
               sv: wp.array(dtype=wp.vec3d), act64: wp.array2d(dtype=wp.float64)):
        # Bowman axes from MuJoCo's xmat: rows i = r[:, 0], j = -r[:, 1], k = -r[:, 2]
        w = wp.tid()
        for s in range(bodies.shape[0]):
            r = xmat[w, bodies[s]]
            axes[w, s] = wp.mat33d(f64(r[0, 0]), f64(r[1, 0]), f64(r[2, 0]),
                                   -f64(r[0, 1]), -f64(r[1, 1]), -f64(r[2, 1]),
                                   -f64(r[0, 2]), -f64(r[1, 2]), -f64(r[2, 2]))
            c = cvel[w, bodies[s]]
            omega[w, s] = wp.vec3d(f64(c[0]), f64(c[1]), f64(c[2]))
        for j in range(cdof.shape[1]):
            c = cdof[w, j]
            cdof64[w, j] = wp.vec3d(f64(c[0]), f64(c[1]), f64(c[2]))
        sq[w] = s0 + wp.vec3d(f64(qpos[w, slide_qpos]), f64(qpos[w, slide_qpos + 1]),
                              f64(qpos[w, slide_qpos + 2]))
        sv[w] = wp.vec3d(f64(qvel[w, slide_dof]), f64(qvel[w, slide_dof + 1]),
                         f64(qvel[w, slide_dof + 2]))
        for a in range(act.shape[1]):
            act64[w, a] = f64(act[w, a])

    @wp.kernel
    def add_qfrc(qfrc64: wp.array2d(dtype=wp.float64), qfrc_passive: wp.array2d(dtype=float)):
        w, j = wp.tid()
        qfrc_passive[w, j] = qfrc_passive[w, j] + wp.float32(qfrc64[w, j])

    @wp.kernel
    def set_act_dot(rate64: wp.array2d(dtype=wp.float64), act_dot: wp.array2d(dtype=float)):
        w, a = wp.tid()
        act_dot[w, a] = wp.float32(rate64[w, a])

    return gather, add_qfrc, set_act_dot


class WarpBatch:
    """nworld occupants of one model on MuJoCo Warp (see the module docstring).

    m: the model (model.mjcf.build_model(occ, forces="reference")); occs, refs: one Occupant and
    one References per world; states: one MjData per world to start from (qpos, qvel, act,
    time); device: a Warp device ("cpu" runs anywhere, slowly; "cuda:0"). forcings: one
    vom_mj.sim.forcing.Forcing per world (None: free motion), tabulated for nstep steps from
    t = 0 (sim.warp_forcing).
    """

    def __init__(self, m: mujoco.MjModel, occs: list[Occupant], refs: list[References],
                 states: list[mujoco.MjData], device: str = "cpu", forcings=None,
                 nstep: int | None = None):
        check_model(m, occs[0])
        if forcings is not None and len(forcings) != len(occs):
            raise Unsupported(f"{len(occs)} occupants but {len(forcings)} forcings")
        if forcings is not None and nstep is None:
            raise Unsupported("a forced batch needs nstep (its prescription is tabulated)")
        if len(states) != len(occs):
            raise Unsupported(f"{len(occs)} occupants but {len(states)} initial states")
        import mujoco_warp as mjw
        import warp as wp

        self.wp, self.mjw, self.m, self.device = wp, mjw, m, device
        self.laws = WarpLaws(m, occs, refs, device=device)
        self.nworld = len(occs)
        self._gather, self._add, self._set = _kernels()
        self.forcing = None
        if forcings is not None:
            from .warp_forcing import WarpForcing

            self.forcing = WarpForcing(m, forcings, nstep, device=device)
        mc = integrated_copy(m)
        if self.forcing is not None:  # see warp_forcing: no constraint force after the forcing
            mc.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONSTRAINT
        with wp.ScopedDevice(device):
            self.mw = mjw.put_model(mc)
            self.dw = mjw.put_data(m, states[0], nworld=self.nworld)
        self.set_state(states)
        self._bodies = wp.array(np.array(self.laws.bodies, dtype=np.int32), device=device)
        self._s0 = wp.vec3d(*(float(x) for x in self.laws.layout.s0))
        self.mw.callback.passive = self._passive
        self.mw.callback.act_dyn = self._act_dyn
        if self.forcing is not None:
            self.mw.callback.control = self.forcing.control

    def set_state(self, states: list[mujoco.MjData]) -> None:
        """Each world's qpos, qvel, act and time from its MjData; the step count restarts."""
        wp, dw = self.wp, self.dw
        for name in ("qpos", "qvel", "act"):
            host = np.array([getattr(d, name) for d in states], dtype=np.float32)
            getattr(dw, name).assign(wp.array(host.reshape(getattr(dw, name).shape),
                                              dtype=float, device=self.device))
        dw.time.assign(wp.array(np.array([d.time for d in states], dtype=np.float32),
                                dtype=float, device=self.device))
        if self.forcing is not None and any(d.time != 0.0 for d in states):
            raise Unsupported("a forced batch starts at t = 0 (its prescription is tabulated "
                              "from there)")
        self.steps_done = 0

    # -- the callbacks (called at every RK4 stage) ---------------------------------------------
    def _passive(self, mw, dw) -> None:
        wp, lw, lay = self.wp, self.laws, self.laws.layout
        wp.launch(self._gather, dim=self.nworld, device=self.device,
                  inputs=[self._bodies, lay.slide_qpos, lay.slide_dof, self._s0, dw.xmat, dw.cvel,
                          dw.cdof, dw.qpos, dw.qvel, dw.act],
                  outputs=[lw.axes, lw.omega, lw.cdof, lw.sq, lw.sv, lw.act])
        lw.launch()
        wp.launch(self._add, dim=(self.nworld, self.m.nv), device=self.device,
                  inputs=[lw.qfrc], outputs=[dw.qfrc_passive])

    def _act_dyn(self, mw, dw) -> None:
        if self.m.na:
            self.wp.launch(self._set, dim=(self.nworld, self.m.na), device=self.device,
                           inputs=[self.laws.rate], outputs=[dw.act_dot])

    # -- running -------------------------------------------------------------------------------
    def forward(self) -> None:
        """mj_forward in every world (qfrc_passive, act_dot, qacc of the current states)."""
        if self.forcing is not None:
            self.forcing.begin(self.steps_done)
        with self.wp.ScopedDevice(self.device):
            self.mjw.forward(self.mw, self.dw)

    def run(self, steps: int, every: int = 1) -> dict[str, np.ndarray]:
        """Advance every world `steps` steps; returns time (k,), qpos (nworld, k, nq), qvel and
        act recorded every `every` steps (the initial state first)."""
        out = {"time": [], "qpos": [], "qvel": [], "act": []}

        def record():
            for name, values in out.items():
                values.append(getattr(self.dw, name).numpy().copy())

        record()
        with self.wp.ScopedDevice(self.device):
            for k in range(1, steps + 1):
                if self.forcing is not None:
                    self.forcing.begin(self.steps_done)
                self.mjw.step(self.mw, self.dw)
                self.steps_done += 1
                if k % every == 0:
                    record()
        res = {name: np.stack(v, axis=1) for name, v in out.items() if name != "time"}
        res["time"] = np.array(out["time"])[:, 0].astype(float)
        return res


@contextlib.contextmanager
def install_cpu(m: mujoco.MjModel, occ: Occupant, refs: References, device: str = "cpu"):
    """CPU MuJoCo (float64) driven by the Warp laws' kernel through mjcb_passive and
    mjcb_act_dyn, for one world: the Warp laws over a whole float64 trajectory."""
    laws = WarpLaws(m, [occ], [refs], device=device)
    rates = np.zeros(m.na)

    def passive(m_, d):
        q, r = laws.evaluate([d])
        d.qfrc_passive[:] += q[0]
        rates[:] = r[0]

    def act_dyn(m_, d, actuator):
        return float(rates[m_.actuator_actadr[actuator]])

    old_passive, old_dyn = mujoco.get_mjcb_passive(), mujoco.get_mjcb_act_dyn()
    mujoco.set_mjcb_passive(passive)
    mujoco.set_mjcb_act_dyn(act_dyn)
    try:
        yield laws
    finally:
        mujoco.set_mjcb_passive(old_passive)
        mujoco.set_mjcb_act_dyn(old_dyn)
