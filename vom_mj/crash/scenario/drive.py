"""What an excitation kind makes of a scenario (`Drive`): the forced coordinates of VOM and of
the comparison torso, both initial postures, the description and notes, and (kinds with a
model of their own) how to build the simulation."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

from ...sim import comparison as cmp


@dataclass
class Drive:
    """What an excitation makes of a scenario: forced coordinates of VOM's `element` and of
    the comparison torso, VOM's initial posture, the comparison's initial posture, notes;
    references: the posture whose elastic references the simulation takes (Simulation's
    `equilibrium`), None for the initial posture's own (a start at rest sets it)."""

    element: int
    vom: dict
    comparison: dict
    posture: object
    comparison_posture: cmp.ComparisonPosture | None
    description: str
    notes: dict = field(default_factory=dict)
    references: object = None
    # build(forcing, timestep, horizon, path) -> a Simulation: kinds whose model is not the
    # occupant's alone (vehicle) build their own; None: forcing.simulation builds it.
    build: Callable | None = None
