"""The Python forcing's stage-time table: sweep cases whose forcing runs through the Python
mjcb_control hook (no vom.forcing, or the reference path) read their targets from a table of
every RK4 stage time instead of evaluating the analytic surrogates at each stage."""

from __future__ import annotations

import copy

import numpy as np


def tabulated(forcing, h: float, nstep: int):
    """The same forcing, sampled once at every RK4 stage time (multiples of h/2) of nstep
    steps (vom_mj.sim.forcing's `Forcing.table`): the same values at the stages, and far cheaper
    at every stage than evaluating the analytic surrogates (scipy dense output)."""
    return _StageTable(forcing, h, nstep)


class _StageTable:
    """A Forcing whose targets come from a table on the h/2 grid: a stage time falls on a
    node (to round-off) and reads its row; any other time interpolates linearly."""

    def __init__(self, forcing, h: float, nstep: int):
        self.forcing = copy.copy(forcing)
        self.half = h / 2
        self.times = np.arange(2 * nstep + 2) * self.half
        self.q, self.qd, self.qa = forcing.table(self.times)
        self.forcing.targets = self.targets  # Forcing.control reads its targets here

    def targets(self, t: float):
        k = round(t / self.half)
        if abs(t - k * self.half) <= 1e-9 * self.half and 0 <= k < len(self.times):
            return self.q[k], self.qd[k], self.qa[k]
        return tuple(np.array([np.interp(t, self.times, col) for col in a.T])
                     for a in (self.q, self.qd, self.qa))

    def install(self, sim):
        return self.forcing.install(sim)
