"""The constraint pipeline skipped where a model can form no constraint.

An occupant model has no MuJoCo contacts (contact is disabled in the MJCF: the vehicle's are
the vom.contact plugin's forces), joint or tendon limits, equalities or friction loss. MuJoCo
still runs the constraint stages at every evaluation (collision broad phase, making the
constraints, the solver's set-up), and they find nothing. Disabling them changes no number
(tests/test_constraints.py: the same trajectory to the bit) and saves about 4% of an
evaluation (measured: the 200 ms `side` crash on auto steps, 48.1 against 50.1 ms).

`SKIP` is the set of disable flags; `constraint_free(m)` says whether a model qualifies;
`skipped(m)` sets the flags for a block where it does and puts the model's own back after.
A sweep case sets them unconditionally (crash/sweep/cases.py: the occupant built there never
has a constraint).
"""

from __future__ import annotations

import contextlib

import mujoco
import numpy as np

_B = mujoco.mjtDisableBit
SKIP = (_B.mjDSBL_CONSTRAINT | _B.mjDSBL_LIMIT | _B.mjDSBL_EQUALITY | _B.mjDSBL_FRICTIONLOSS
        | _B.mjDSBL_MIDPHASE | _B.mjDSBL_WARMSTART)


def constraint_free(m: mujoco.MjModel) -> bool:
    """Whether `m` can form no constraint: no contact (disabled, or no geom whose contype
    meets any conaffinity, and no explicit pair), no limited joint or tendon, no equality,
    no friction loss on a dof or tendon, no flex."""
    contacts = not (m.opt.disableflags & _B.mjDSBL_CONTACT) and (
        m.npair > 0 or (m.ngeom > 0 and bool(np.bitwise_or.reduce(m.geom_contype)
                                             & np.bitwise_or.reduce(m.geom_conaffinity))))
    return not (contacts or m.neq or m.nflex or np.any(m.jnt_limited)
                or np.any(m.tendon_limited) or np.any(m.dof_frictionloss)
                or np.any(m.tendon_frictionloss))


@contextlib.contextmanager
def skipped(m: mujoco.MjModel):
    """The block runs with the constraint stages disabled if `m` is constraint_free."""
    own = int(m.opt.disableflags)
    if constraint_free(m):
        m.opt.disableflags = own | SKIP
    try:
        yield
    finally:
        m.opt.disableflags = own
