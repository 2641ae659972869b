"""Scenario files and `vom run`: a crash exercise in, kinematics, loads, plots and video out.

A scenario is a TOML file (the six exercises of thesis Chapter 10 ship in vom_mj/crash/scenarios/):

    name, title, section, source    what it is and where its excitation comes from (text)
    occupant = "default"            "default" (§8.1), "legs" (n = 5), "nbdl" (fitted to NBDL 8 g:
                                    vom calibrate), "seated" (n = 5, hip and knee at
                                    their seated neutral frames) or a parameter file path
                                    (relative to the scenario file)
    duration = "150 ms"             > 0; a number means seconds; at most MAX_STEPS steps
    timestep = "0.1 ms"             RK4 step; a number means seconds; "auto": error-controlled
                                    steps (vom_mj.sim.adaptive, in C), the rows then resampled
                                    onto a 0.1 ms grid for the reports
    tolerance = 5e-8                with timestep = "auto" only: the steps' relative error
                                    tolerance, a number in [1e-12, 0.01] (default: the
                                    scenario's auto_tolerance, else 5e-8)
    auto_tolerance = 1e-6           the scenario's own tolerance for timestep = "auto", chosen
                                    for its crash (every library scenario's head angles within
                                    0.01 deg of h = 25 us: tests/test_step_accuracy.py); allowed
                                    with a fixed step, where it does nothing
    output_interval = "1 ms"        row spacing of timeseries.csv (peaks use every step): a
                                    whole number of steps, at least one, at most the duration
    camera = "front"                video view: side, front, oblique, top
    comparison = true               also run the HSRI-like comparison model (vom_mj.sim.comparison)
    video = true
    [parameters]                    changes to the occupant file in its own (thesis) units, by
                                    dotted key: "element[3].mass" = "795 slug",
                                    "neck.nt.stop_bending_k" = ["94.5 ft*lbf/deg"]
    [initial]                       Bowman initial conditions (vom_mj.sim.initial.posture_from_spec):
                                    angle_unit, length_unit, time_unit, euler.<body>,
                                    euler_rates.<body>, position, velocity, neck, neck_rates;
                                    rest = true: start at rest under gravity (no rates given;
                                    the forced element held in all six coordinates): the neck
                                    length and the elastic references are solved so the posture
                                    is static (vom_mj.sim.equilibrium; the solved values are in
                                    the summary's excitation_notes.rest)
    [excitation]                    what drives the occupant: kind = pitch_rebound (§10.1),
                                    lateral_pulse (§10.2-4), car_yaw (§10.5-6), table or
                                    measured, the forced `element` (made the root of the tree)
                                    and the kind's own keys (see EXCITATIONS)

kind = "measured" (vom_mj.sim.measured): the forced element follows the recorded motion of one
of its points, read from a CSV file whose header names the columns:

    file = "nbdl-8g-frontal-mean"   a built-in data name (vom_mj/validate/data/<name>.csv:
                                    nbdl-8g-frontal-mean, nbdl-12g-frontal-mean) or a CSV path
                                    relative to the scenario file
    axes = "nbdl-lab"               the file's axes: "bowman" (x fwd, y right, z down),
                                    "sae-j211" (the same), "nbdl-lab" (x fwd, y left, z up:
                                    y, z, pitch and yaw change sign)
    point = "nt"                    the measured point: "nt" (N-T, on the chest: T1), "com",
                                    or [x, y, z] in the element's body axes from its mass centre
    time_offset = "45 ms"           the data time of the run's t = 0 (default 0)
    smoothing = "none"              angles and displacements: "none" (interpolating cubic
                                    spline), "gcv" or a penalty (smoothing spline)
    [excitation.columns]            input = { column = "<header name>", unit = "<unit>" }:
                                    t (time); ax, ay, az (acceleration; "g" = 9.80665 m/s**2)
                                    or x, y, z (displacement); roll, pitch, yaw (an angle, an
                                    angular velocity or acceleration: the unit says which).
                                    Accelerations are integrated exactly from rest at t = 0;
                                    an input not given is held; the motion applied is the
                                    change from t = 0 on top of the initial posture.

`--set key=value` changes any of these from the command line: a key whose first part is a
scenario key (duration, excitation.delta_v, initial.neck.R, ...) sets it; any other key is an
occupant parameter (neck.nt.muscle_bending.level="16 ft*lbf"). Values are read as TOML when
they parse (0.1, true, [1, 2]) and as text otherwise ("16 ft*lbf").

Values with units: a number means the SI unit (seconds, metres, m/s), except where the unit
has an angle (deg, rad/s, rad/s**2): those need their unit written ("-20 deg", "14 rad/s"), and
the written unit must carry the same power of angle (vom_mj.occupant.units.convert).

Which file `vom run NAME` runs (`resolve`): a bare NAME, without '.toml' and without a path
separator, is a built-in scenario first (a file or folder `side` in the current directory does
not shadow the built-in `side`); a bare name that is no built-in may name a file in the current
directory. A file is given as a path (`./side`, `dir/x.toml`) or with the '.toml' suffix
(`side.toml`): then it is that file, even when a built-in of the same stem exists.

Errors name the file that holds the bad value (the scenario file, the occupant file, or the
`--set` item), the key, the value as written and what is allowed (ScenarioError). Forcing that
the step cannot follow (a pulse or a table feature shorter than a few steps) is refused before
the run (`check_resolvable`); after it, `vom_mj.sim.simulate.check_prescription` compares the
forced coordinates with their prescription.

The package, by concern (each module imports only those above it):

    values.py       ScenarioError, values with units, the shortest feature a step can follow
    settings.py     built-in scenarios, `resolve`, the top-level keys, --set items
    memo.py         per-process memos (occupant, initial posture, initial stop check)
    responses.py    the surrogate time histories (haversine pulse and its response, car yaw)
    excitations.py  the excitation kinds (EXCITATIONS) and what they make (Drive)
    document.py     Scenario, occupant_for, from_dict, load
    running.py      prepare, simulate, estimate, run, `vom run` (run_command)

This module re-exports their public names (and the response helpers the tests check).
"""

from __future__ import annotations

from .document import BYTES_PER_STEP, MAX_STEPS, Scenario, from_dict, load, occupant_for
from .excitations import (
    EXCITATIONS,
    OWN_MODEL,
    Drive,
    Function,
    comparison_hip_impact,
    excite_car_yaw,
    excite_lateral_pulse,
    excite_pitch_rebound,
    excite_table,
)
from .memo import check_inside_stops

# the private response helpers: for tests/test_scenario.py and tests/test_scenario_kept.py
from .responses import _haversine, _pulse_response, _segments, car_yaw  # noqa: F401
from .running import Prepared, RunResult, estimate, prepare, run, run_command, simulate
from .settings import (
    CAMERAS,
    SCENARIO_DIR,
    TOP_KEYS,
    apply_sets,
    builtin_names,
    parse_value,
    resolve,
)
from .values import MIN_FEATURE_STEPS, ScenarioError, check_resolvable

__all__ = [
    "BYTES_PER_STEP", "CAMERAS", "EXCITATIONS", "MAX_STEPS", "MIN_FEATURE_STEPS", "OWN_MODEL",
    "SCENARIO_DIR", "TOP_KEYS", "Drive", "Function", "Prepared", "RunResult", "Scenario",
    "ScenarioError", "apply_sets", "builtin_names", "car_yaw", "check_inside_stops",
    "check_resolvable", "comparison_hip_impact", "estimate", "excite_car_yaw",
    "excite_lateral_pulse", "excite_pitch_rebound", "excite_table", "from_dict", "load",
    "occupant_for", "parse_value", "prepare", "resolve", "run", "run_command", "simulate",
]
