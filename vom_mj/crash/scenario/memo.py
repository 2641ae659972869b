"""Per-process memos of pure functions of a scenario's inputs, for sweeps that build the same
occupant and check the same initial angles for many of their cases.

Bounded and thread-safe (vom_mj.occupant.kept), each caller gets its own copy (pickled): the
occupant cache (`OCCUPANTS`, filled by vom_mj.crash.scenario.document.occupant_for), the
initial posture of an [initial] table (`_posture_from_spec`) and the initial stop check
(`check_inside_stops`).
"""

from __future__ import annotations

import dataclasses
import pickle

import numpy as np

from ...occupant.geometry import without_muscles
from ...occupant.kept import Kept, inputs_key
from ...sim import initial as initial_stage

# Per-process memos of pure functions of their inputs (bounded, least recently used out): a
# sweep builds the same occupant and checks the same initial angles for many of its cases.
OCCUPANTS = Kept(256)    # parameter document -> pickled Occupant (document.occupant_for)
POSTURES = Kept(256)     # occupant, [initial] table -> pickled Posture
STOP_CHECKS = Kept(256)  # occupant without muscles, initial angles -> "" or the refusal


def _posture_from_spec(occ, spec, where: str):
    """vom_mj.sim.initial.posture_from_spec, remembered per occupant and [initial] table (a copy
    each call)."""
    packed = POSTURES.get(inputs_key(occ, spec, where), lambda: pickle.dumps(
        initial_stage.posture_from_spec(occ, spec, where=where)))
    return pickle.loads(packed)


def check_inside_stops(occ, posture) -> None:
    """vom_mj.sim.initial.check_inside_stops, remembered per occupant and initial angles. The check
    reads the joint angles and the stops only, so it runs on the posture at rest (its rates
    zeroed) and is keyed without the Maxwell muscles: a sweep over speeds or muscle levels
    checks once per posture."""
    rest = dataclasses.replace(posture, euler_rates=np.zeros_like(posture.euler_rates),
                               velocity=np.zeros(3), neck_rates=np.zeros(3))

    def check() -> str:
        try:
            initial_stage.check_inside_stops(occ, rest)
            return ""
        except initial_stage.InitialConditionError as exc:
            return str(exc)

    said = STOP_CHECKS.get(inputs_key(without_muscles(occ), np.asarray(rest.euler, float),
                                      np.asarray(rest.position, float),
                                      np.asarray(rest.neck, float)), check)
    if said:
        raise initial_stage.InitialConditionError(said)
