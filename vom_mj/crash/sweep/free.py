"""The built-in sweep scenario `free` (FreeRelease): the default occupant released from a
perturbed posture, with no forced motion, on fixed RK4 steps or error-controlled ones
(timestep = "auto"); its settings checked with the key and the allowed range."""

from __future__ import annotations

import math
from typing import ClassVar

from ...occupant.units import ParameterError, convert
from .scenarios import CaseSetup, setup_from_occupant


def _positive_number(key: str, value, unit: str) -> float:
    """A setting > 0: a number (in `unit`) or, with a unit, text ("150 ms")."""
    what = f"a number of {unit} or text with a unit, like '150 ms'," if unit else "a number"
    try:
        out = convert(value, unit) if isinstance(value, str) and unit else value
    except Exception:  # noqa: BLE001 (pint's errors, AngleUnitError: one message)
        out = None
    if isinstance(out, bool) or not isinstance(out, (int, float)) or not out > 0 \
            or not math.isfinite(out):
        raise ParameterError(f"{key} = {value!r}: allowed is {what} > 0")
    return float(out)


def _steps(timestep, tolerance) -> tuple[object, float | None]:
    """(timestep, tolerance) of the free scenario's settings: timestep "auto" takes
    error-controlled steps (first step tried: the default fixed step) at `tolerance` (default
    sim.adaptive.DEFAULT_TOLERANCE); a tolerance with fixed steps is refused."""
    from ...sim import adaptive

    if isinstance(timestep, str) and timestep.strip().lower() == "auto":
        try:
            tol = adaptive.check_tolerance(adaptive.DEFAULT_TOLERANCE if tolerance is None
                                           else tolerance)
        except ValueError as exc:
            raise ParameterError(str(exc)) from None
        return FreeRelease.DEFAULTS["timestep"], tol  # the first step tried
    if tolerance is not None:
        raise ParameterError(f"tolerance = {tolerance!r}: only with timestep = \"auto\" (the "
                             "error-controlled steps); fixed steps take none")
    return timestep, None


class FreeRelease:
    """Built-in scenario `free`: the default occupant released from a perturbed posture.

    The chest starts pitched (chest_pitch_deg) with the whole body at rest except for a head
    roll rate (head_roll_rate), which drives the neck into its stops; no forced motion, so it
    runs natively on the plugin path. Settings (SI unless the key names the unit):
    """

    name = "free"
    SETTINGS: ClassVar[dict[str, str]] = {
        "duration": "run time, s (> 0)",
        "timestep": "RK4 step, s (> 0), or \"auto\": error-controlled steps (C stepper)",
        "tolerance": "with timestep \"auto\": the steps' local error tolerance (1e-12..1e-2)",
        "n": "torso elements, 1..3",
        "gravity": "gravity on, true/false",
        "chest_pitch_deg": "initial chest pitch, deg (Bowman: forward is negative)",
        "head_roll_rate": "initial head roll rate, rad/s",
        "stop_scale": "factor on every stop stiffness and damping (> 0)",
        "muscle_level": "neck muscle pre-tension as a fraction of the SPEC §4.5 maxima (0..1)",
        "neck_k_scale": "factor on the neck-length Kelvin stiffness (> 0)",
    }
    DEFAULTS: ClassVar[dict[str, object]] = {"duration": 0.2, "timestep": 1e-4, "tolerance": None,
                "n": 3, "gravity": True,
                "chest_pitch_deg": -20.0, "head_roll_rate": 20.0, "stop_scale": 1.0,
                "muscle_level": 0.0, "neck_k_scale": 1.0}
    # SPEC §4.5 maximum muscle levels: 17.5 ft lbf (N-T, N-H), 4.375 ft lbf (H-T), 210 lbf.
    MAX_LEVELS: ClassVar[dict[str, float]] = {"nt": 17.5 * 1.3558179483314004, "nh": 17.5 * 1.3558179483314004,
                  "ht": 4.375 * 1.3558179483314004, "neck": 210 * 4.4482216152605}

    def __init__(self):
        self._base = None

    def keys(self) -> dict[str, str]:
        return dict(self.SETTINGS)

    def check(self, settings: dict) -> tuple[str, str] | None:
        """(key, message) of the first setting unknown or refused (at its sweep value)."""
        for key, value in settings.items():
            if key not in self.SETTINGS:
                return key, f"unknown scenario parameter; allowed are {', '.join(self.SETTINGS)}"
            # a tolerance is judged with the timestep it goes with ("auto" or not)
            pair = {"timestep": settings["timestep"]} if key == "tolerance" and \
                "timestep" in settings else {}
            try:
                self._values({**pair, key: value})
            except ParameterError as exc:
                return key, str(exc)
        return None

    def _values(self, settings: dict) -> dict:
        v = {**self.DEFAULTS}
        for key, value in settings.items():
            if key not in self.SETTINGS:
                raise ParameterError(f"{key}: unknown setting; allowed are {', '.join(self.SETTINGS)}")
            v[key] = value
        v["timestep"], v["tolerance"] = _steps(v["timestep"], v["tolerance"])
        for key, unit in (("duration", "s"), ("timestep", "s"), ("stop_scale", ""),
                          ("neck_k_scale", "")):
            v[key] = _positive_number(key, v[key], unit)
        if isinstance(v["n"], bool) or v["n"] not in (1, 2, 3):
            raise ParameterError(f"n = {v['n']!r}: allowed values are 1, 2, 3")
        level = v["muscle_level"]
        if isinstance(level, bool) or not isinstance(level, (int, float)) \
                or not 0.0 <= level <= 1.0:
            raise ParameterError(f"muscle_level = {v['muscle_level']!r}: allowed range is 0..1")
        if not isinstance(v["gravity"], bool):
            raise ParameterError(f"gravity = {v['gravity']!r}: allowed values are true, false")
        return v

    def tolerance(self, settings: dict) -> float | None:
        """The error-controlled steps' tolerance of a case with these settings (None: fixed
        steps)."""
        return self._values(settings)["tolerance"]

    def occupant(self, v: dict):
        from ...occupant import parameters as params

        if self._base is None:  # parsing the parameter file (pint) costs ~30 ms: once
            self._base = params.default_occupant()
        occ = self._base.truncated(int(v["n"]))
        occ.gravity_on = v["gravity"]
        for j in occ.joints + [occ.nt, occ.nh, occ.ht]:
            for key in ("stop_bending_k", "stop_bending_c", "stop_twist_k", "stop_twist_c"):
                setattr(j, key, [c * v["stop_scale"] for c in getattr(j, key)])
        occ.neck.k = [c * v["neck_k_scale"] for c in occ.neck.k]
        lv = v["muscle_level"]
        occ.nt.muscle_bending.level = lv * self.MAX_LEVELS["nt"]
        occ.nh.muscle_bending.level = lv * self.MAX_LEVELS["nh"]
        occ.ht.muscle_twist.level = lv * self.MAX_LEVELS["ht"]
        return occ  # model.build_spec validates it

    def posture(self, occ, v: dict):
        from ...sim.state import Posture

        p = Posture.upright(occ)
        p.euler[0, 1] = math.radians(v["chest_pitch_deg"])
        p.euler[-1, 1] = math.radians(v["chest_pitch_deg"])
        p.euler_rates[-1, 2] = v["head_roll_rate"]
        return p

    def setup(self, settings: dict, path: str = "plugin", build=None) -> CaseSetup:
        v = self._values(settings)
        occ = self.occupant(v)
        return setup_from_occupant(occ, self.posture(occ, v), v["duration"], v["timestep"], path,
                                   build=build, tolerance=v["tolerance"])
