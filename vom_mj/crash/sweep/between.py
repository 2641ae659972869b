"""Extremes between accepted steps: the rows an error-controlled sweep case adds around its
peaks before it is summarised.

An error-controlled case records its sensors at the accepted steps only, and in quiet phases
the steps reach 2 ms, so a smooth extreme can fall between two of them: `side` on its own
tolerance (1e-6) had its head-to-chest pitch minimum 0.012 deg short of an h = 25 us run
that way (in one case; where the steps land depends on round-off), where its head angles
themselves agree to 0.0017 deg; at 1e-5, four side impacts' extremes were 0.0026-0.0045 deg
short of their own motion between the steps, and 0.0001-0.0002 deg with the rows added here.
So `refined` takes the two step intervals beside the row where each summarised channel
(cases.channels) has its largest and its smallest value, puts POINTS states inside each by
the accepted steps' own cubic Hermite interpolant (vom_mj.sim.adaptive.resample: error
O(h^4), the steps' own accuracy), evaluates the model's sensors there and merges those rows
with the steps'. The summary then reduces over both, so its extremes and their times come
from a grid POINTS + 1 times finer where they are (tests/test_sweep_auto.py). An extreme at a row whose neighbours are not its
rivals (a second local extreme within the same value, far away) is not refined: only the
largest and smallest row of each channel are.

The sensors come from one mujoco.rollout call of one explicit Euler step from every added
state (scenarios.sensors_at, as the warp engine reads its worlds' sensors).
"""

from __future__ import annotations

import mujoco
import numpy as np

POINTS = 3  # states added inside each refined step interval (7 found the same extremes)


def intervals(values: dict[str, np.ndarray], rows: int) -> list[tuple[int, int]]:
    """The step intervals (i, i + 1) beside the rows of each channel's largest and smallest
    value, sorted, each once."""
    found = set()
    for v in values.values():
        for k in (int(np.argmax(v)), int(np.argmin(v))):
            if k > 0:
                found.add((k - 1, k))
            if k + 1 < rows:
                found.add((k, k + 1))
    return sorted(found)


def refined(m: mujoco.MjModel, d: mujoco.MjData, steps, traj: np.ndarray,
            sensors: np.ndarray, values: dict[str, np.ndarray], roller):
    """(times, states, sensors) of the accepted steps (`steps`: adaptive.Steps; traj, sensors:
    their full-physics states and sensors; values: the summary's channels at them) with
    POINTS rows added inside each step interval beside each channel's extremes, in time
    order. d: scratch data of m (overwritten); roller: a mujoco.rollout.Rollout."""
    from ...sim import adaptive
    from .scenarios import full_states, sensors_at

    times = np.asarray(steps.time, dtype=float)
    spans = intervals(values, times.size)
    if not spans:
        return times, traj, sensors
    s = np.arange(1, POINTS + 1) / (POINTS + 1)
    extra_t = np.concatenate([times[a] + s * (times[b] - times[a]) for a, b in spans])
    # the start's other parts, as the steps have them
    extra = full_states(m, traj[0], extra_t, *adaptive.resample(m, steps, extra_t))
    extra_sensors = sensors_at(m, d, extra, roller)
    order = np.argsort(np.concatenate([times, extra_t]), kind="stable")
    return (np.concatenate([times, extra_t])[order], np.vstack([traj, extra])[order],
            np.vstack([sensors, extra_sensors])[order])
