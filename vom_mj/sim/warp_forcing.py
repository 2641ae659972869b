"""Exact forced motion (SPEC §5) on MuJoCo Warp: the forcing of vom_mj.sim.forcing as a Warp
`Model.callback.control`, batched over worlds, each world with its own prescription.

At every evaluation (each RK4 stage) the callback writes to qfrc_applied the generalized force
lambda on the forced dofs F that makes their acceleration the prescribed a(t), as
Forcing.controller does on CPU MuJoCo and vom.forcing in C:

    qacc = M^-1 (f0 + P_F' lambda),   qacc[F] = a(t)
    =>  (M^-1)_FF lambda = a(t) - (M^-1 f0)[F],   f0 = qfrc_passive - qfrc_bias

MuJoCo Warp calls `control` after fwd_velocity (qfrc_passive, with the laws' callback, and
qfrc_bias are there) and before fwd_actuation (the laws' actuators have gain 0, so no actuator
force is missing from f0); M is computed but not yet factorized at that point, so the callback
factorizes it (smooth.factor_m; fwd_acceleration factorizes it again) and solves with
smooth.solve_m, one right-hand side per forced dof and one for f0, then solves each world's
k x k system (Gaussian elimination with partial pivoting, float64) in one kernel.

Stage times: MuJoCo Warp 4.0.0's RK4 leaves d.time at the step's start during all four
stages (C MuJoCo sets the stage time), so the callback cannot read the stage time from d.time.
The prescription is tabulated, per world, on the h/2 grid of the run's stage times (as the
CPU engines' sweep cases tabulate it: crash.sweep.stage_table.tabulated), and WarpBatch tells
the callback which node each evaluation is (2 n, 2 n + 1, 2 n + 1, 2 n + 2 for the stages of
step n). The forced qpos and qvel then follow the prescription as RK4 integrates the exact
accelerations, to MuJoCo Warp's float32 accuracy.

Refused (Unsupported): worlds forcing different coordinates, integrators other than RK4 (the
stage bookkeeping is RK4's). WarpBatch runs a forced model with the constraint pipeline
disabled: the occupant has no contacts, limits or equalities (run_case skips the pipeline
the same way), and a constraint force would come after the forcing.
"""

from __future__ import annotations

import mujoco
import numpy as np

from ..laws.warp_params import Unsupported

# the node (in h/2) of each of an RK4 step's four evaluations, after its start's 2 n
STAGE_NODES = (0, 1, 1, 2)


def _kernels():
    import warp as wp

    f64 = wp.float64

    @wp.kernel
    def rhs(dof: wp.array(dtype=wp.int32), passive: wp.array2d(dtype=float),
            bias: wp.array2d(dtype=float), applied: wp.array2d(dtype=float),
            y: wp.array3d(dtype=float)):
        # y[k] = f0 = passive - bias (y[r < k] = e_dof[r] are set once); the forced dofs'
        # applied force zeroed (it is this callback's output)
        w, j = wp.tid()
        k = dof.shape[0]
        y[k, w, j] = passive[w, j] - bias[w, j]
        for r in range(k):
            if dof[r] == j:
                applied[w, j] = 0.0

    @wp.kernel
    def solve(dof: wp.array(dtype=wp.int32), node: int, qacc: wp.array3d(dtype=wp.float64),
              x: wp.array3d(dtype=float), a: wp.array3d(dtype=wp.float64),
              b: wp.array2d(dtype=wp.float64), applied: wp.array2d(dtype=float)):
        # (M^-1)_FF lambda = a(t) - (M^-1 f0)_F in float64, partial pivoting; lambda to
        # qfrc_applied[F]
        w = wp.tid()
        k = dof.shape[0]
        for r in range(k):
            for c in range(k):
                a[w, r, c] = f64(x[c, w, dof[r]])
            b[w, r] = qacc[w, node, r] - f64(x[k, w, dof[r]])
        for col in range(k):
            piv = col
            for r in range(col + 1, k):
                if wp.abs(a[w, r, col]) > wp.abs(a[w, piv, col]):
                    piv = r
            if piv != col:
                for c in range(k):
                    tmp = a[w, col, c]
                    a[w, col, c] = a[w, piv, c]
                    a[w, piv, c] = tmp
                tmp = b[w, col]
                b[w, col] = b[w, piv]
                b[w, piv] = tmp
            for r in range(col + 1, k):
                f = a[w, r, col] / a[w, col, col]
                for c in range(col, k):
                    a[w, r, c] = a[w, r, c] - f * a[w, col, c]
                b[w, r] = b[w, r] - f * b[w, col]
        for i in range(k):
            r = k - 1 - i
            s = b[w, r]
            for c in range(r + 1, k):
                s = s - a[w, r, c] * b[w, c]
            b[w, r] = s / a[w, r, r]
        for r in range(k):
            applied[w, dof[r]] = float(b[w, r])

    return rhs, solve


def check_integrator(m: mujoco.MjModel) -> None:
    """Refuse a forced model whose integrator is not RK4 (the stage bookkeeping is RK4's)."""
    if m.opt.integrator != mujoco.mjtIntegrator.mjINT_RK4:
        name = mujoco.mjtIntegrator(m.opt.integrator).name
        raise Unsupported(f"integrator {name}: forced motion on the Warp path takes RK4 "
                          "steps (its stage times are RK4's)")


class WarpForcing:
    """The forcing of nworld worlds of one model m on `device`: forcings, one
    vom_mj.sim.forcing.Forcing per world (the same coordinates), tabulated for `nstep` RK4
    steps of m's timestep from t = 0."""

    def __init__(self, m: mujoco.MjModel, forcings: list, nstep: int, device: str = "cpu"):
        import warp as wp

        check_integrator(m)
        names = forcings[0].names
        for f in forcings[1:]:
            if f.names != names:
                raise Unsupported(f"worlds force different coordinates ({', '.join(names)} and "
                                  f"{', '.join(f.names)}): one batch forces the same ones")
        self.dofs = forcings[0].dofs(m)
        self.names, self.nstep, self.device, self.wp = names, nstep, device, wp
        half = float(m.opt.timestep) / 2.0
        times = np.arange(2 * nstep + 1) * half
        qacc = np.stack([f.table(times)[2] for f in forcings])   # (world, node, k)
        k, nworld = len(self.dofs), len(forcings)
        self.nworld = nworld
        units = np.zeros((k + 1, nworld, m.nv), dtype=np.float32)  # y[r < k] = e_dof[r]
        units[np.arange(k), :, [f.dof for f in self.dofs]] = 1.0
        with wp.ScopedDevice(device):
            self.dof = wp.array(np.array([f.dof for f in self.dofs], dtype=np.int32))
            self.qacc = wp.array(qacc, dtype=wp.float64)
            self.y = wp.array(units, dtype=float)
            self.x = wp.zeros((k + 1, nworld, m.nv), dtype=float)
            self.a = wp.zeros((nworld, k, k), dtype=wp.float64)
            self.b = wp.zeros((nworld, k), dtype=wp.float64)
        self._rhs, self._solve = _kernels()
        self.begin(0)

    def begin(self, step: int) -> None:
        """The next evaluations are those of RK4 step `step` (from t = step h): the first is
        at node 2 step (also what a lone forward evaluates)."""
        self.step, self.stage = step, 0

    def control(self, mw, dw) -> None:
        """Model.callback.control: lambda into qfrc_applied at this evaluation's node."""
        from mujoco_warp._src import smooth

        wp = self.wp
        node = 2 * self.step + STAGE_NODES[min(self.stage, 3)]
        self.stage += 1
        if not 0 <= node <= 2 * self.nstep:
            raise Unsupported(f"forcing evaluated at t = {node / 2:g} h, outside the "
                              f"{self.nstep} steps it was tabulated for")
        nv = dw.qvel.shape[1]
        wp.launch(self._rhs, dim=(self.nworld, nv), device=self.device,
                  inputs=[self.dof, dw.qfrc_passive, dw.qfrc_bias],
                  outputs=[dw.qfrc_applied, self.y])
        smooth.factor_m(mw, dw)
        for r in range(self.y.shape[0]):
            smooth.solve_m(mw, dw, self.x[r], self.y[r])
        wp.launch(self._solve, dim=self.nworld, device=self.device,
                  inputs=[self.dof, node, self.qacc, self.x],
                  outputs=[self.a, self.b, dw.qfrc_applied])
