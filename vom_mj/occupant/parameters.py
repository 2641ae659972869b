"""Occupant parameters: the SI containers, their validation, and building them from files.

Stage 1 of the flow (parameters -> model -> simulation -> results -> reports). A parameter file
is TOML whose values carry their units as strings ("11.33 in", "189 ft*lbf/deg"); pint converts
them to SI (kg, m, s, N, rad). Dataclasses here are plain SI containers with no behaviour beyond
validation, so every later stage can trust them.

Holds `Muscle`, `Joint`, `NeckLength`, `Element`, `Head`, `Occupant` and their validation;
`occupant_from_dict` / `joint_from` (a parsed document in the thesis's units to these
containers, errors naming the key and the file that holds it); `load_occupant` and
`default_occupant`. Units and errors are in vom_mj.occupant.units, reading the files (TOML,
base chains, origins) in vom_mj.occupant.files.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .files import DEFAULT_FILE, LEGS_FILE, owner, read_occupant

# ParameterError: used here, and re-exported for vom_mj/crash/sweep/scenarios.py until it
# imports from vom_mj.occupant.units
from .units import ParameterError, _kind, _show, quantity


# SI units of the j-th coefficient (j = 1, 2, 3) of each law, for angle and length laws.
def _moment_units(j: int) -> str:
    return f"N*m/rad**{j}"


def _moment_damp_units(j: int) -> str:
    return f"N*m*(s/rad)**{j}"


def _force_units(j: int) -> str:
    return f"N/m**{j}"


def _force_damp_units(j: int) -> str:
    return f"N*(s/m)**{j}"


@dataclass
class Muscle:
    """Maxwell muscle element: c = a1 |level|, k = a2 + a3 |level| (SI: s/rad, N m/rad, 1/rad
    for angle elements; s/m, N/m, 1/m for the neck length), level in N m (or N)."""

    a1: float = 0.0
    a2: float = 0.0
    a3: float = 0.0
    level: float = 0.0

    @property
    def c(self) -> float:
        return self.a1 * abs(self.level)

    @property
    def k(self) -> float:
        return self.a2 + self.a3 * abs(self.level)

    @property
    def active(self) -> bool:
        return self.c > 0.0


@dataclass
class Joint:
    """One joint block: bending stop cone, twist stop, elastic and muscle laws (SI, radians).

    k and c lists hold the linear, quadratic and cubic coefficients (always length 3).
    Stop angles of 0 with all-zero coefficients mean the law is absent.

    neutral: the joint's neutral frame, torso joints only (file key `neutral = ["0 deg",
    "90 deg", "0 deg"]`): Bowman yaw, pitch, roll (rad; intrinsic z-y-x, SPEC §2) of the lower
    body relative to the upper body in the neutral posture, in the upper body's frame. Every
    joint quantity (R, Theta, psi', S; SPEC §4.1) is measured from it, so the stop angles,
    the twist and the elastic laws are the straight joint's with the upper axes a replaced by
    a' = N a (N = kinematics.neutral_matrix(neutral)); the model's reference posture puts the
    lower body in it. Zeros (the default): the straight joint, exactly as before. Ranges: yaw
    and roll [-180, 180] deg, pitch [-90, 90] deg; the neck blocks (nt, nh, ht) have none.
    """

    stop_front: float = 0.0
    stop_back: float = 0.0
    stop_side: float = 0.0
    stop_twist: float = 0.0
    ramp: float = math.radians(5.0)
    stop_bending_k: list[float] = field(default_factory=lambda: [0.0] * 3)
    stop_bending_c: list[float] = field(default_factory=lambda: [0.0] * 3)
    stop_twist_k: list[float] = field(default_factory=lambda: [0.0] * 3)
    stop_twist_c: list[float] = field(default_factory=lambda: [0.0] * 3)
    elastic_bending_k: list[float] = field(default_factory=lambda: [0.0] * 3)
    elastic_bending_c: list[float] = field(default_factory=lambda: [0.0] * 3)
    elastic_twist_k: list[float] = field(default_factory=lambda: [0.0] * 3)
    elastic_twist_c: list[float] = field(default_factory=lambda: [0.0] * 3)
    muscle_bending: Muscle = field(default_factory=Muscle)
    muscle_twist: Muscle = field(default_factory=Muscle)
    neutral: list[float] = field(default_factory=lambda: [0.0] * 3)

    @property
    def straight(self) -> bool:
        """True when the neutral frame is the straight posture (all three angles 0)."""
        return not any(self.neutral)


# Allowed neutral-frame angles (rad): yaw, pitch, roll (Bowman's Euler ranges).
NEUTRAL_RANGES = ((-math.pi, math.pi), (-math.pi / 2, math.pi / 2), (-math.pi, math.pi))
NEUTRAL_NAMES = ("yaw", "pitch", "roll")


def _neutral(key: str, values, torso: bool = True, written=None) -> None:
    """ParameterError unless `values` (rad) is a valid neutral frame `key`: three angles in
    range; a neck block (torso False) must keep the straight one. written: the file's texts."""
    if len(values) != 3:
        raise ParameterError(f"{key}: three angles (yaw, pitch, roll) are required", key=key)
    for k, (v, (lo, hi), what) in enumerate(zip(values, NEUTRAL_RANGES, NEUTRAL_NAMES), 1):
        if not (math.isfinite(v) and lo - 1e-12 <= v <= hi + 1e-12):
            shown = _show(written[k - 1]) if written else f"{math.degrees(v):.6g} deg"
            raise ParameterError(
                f"{key}[{k}] = {shown}: allowed range is "
                f"[{math.degrees(lo):g}, {math.degrees(hi):g}] deg ({what})", key=f"{key}[{k}]")
    if not torso and any(values):
        raise ParameterError(f"{key}: only torso joints have a neutral frame; the neck joints "
                             "are measured from the straight posture", key=key)


@dataclass
class NeckLength:
    """Kelvin element on the neck length l (N/m**j, N (s/m)**j), its equilibrium l_eq (m) and
    its pull-only Maxwell muscle."""

    l_eq: float = 0.1016
    k: list[float] = field(default_factory=lambda: [0.0] * 3)
    c: list[float] = field(default_factory=lambda: [0.0] * 3)
    muscle: Muscle = field(default_factory=Muscle)


@dataclass
class Element:
    """A rigid torso (or leg) element: mass (kg), principal inertias about i, j, k (kg m^2),
    length l and joint offset t behind the mass centre (m)."""

    name: str
    mass: float
    inertia: list[float]
    length: float
    offset: float


@dataclass
class Head:
    """Head: mass (kg), principal inertias (kg m^2); N-H at (-d, 0, r) in e_h (m)."""

    mass: float
    inertia: list[float]
    r: float
    d: float


@dataclass
class Occupant:
    """The whole occupant in SI. elements[0] is the chest; joints[i] joins elements i and i+1.

    hip: (x, z) of torso joint 3 on the pelvis's sagittal plane in e_3 (m), used when n >= 4;
    None puts it at Bowman's (-t_3, l_3/2).
    """

    elements: list[Element]
    joints: list[Joint]
    head: Head
    nt: Joint
    nh: Joint
    ht: Joint
    neck: NeckLength
    t0: float
    gravity: float = 9.80665
    gravity_on: bool = True
    hip: tuple[float, float] | None = None

    @property
    def n(self) -> int:
        return len(self.elements)

    def truncated(self, n: int) -> Occupant:
        """A copy with only the top n elements (and their n-1 joints)."""
        if not 1 <= n <= self.n:
            raise ParameterError(f"n = {n}: allowed range is 1..{self.n}")
        occ = self.copy()
        occ.elements = occ.elements[:n]
        occ.joints = occ.joints[:n - 1]
        return occ

    def copy(self) -> Occupant:
        return copy.deepcopy(self)

    def validate(self) -> Occupant:
        """Raise ParameterError naming the first value outside its allowed range."""
        if self.n < 1:
            raise ParameterError("element: at least one torso element is required")
        if len(self.joints) != self.n - 1:
            raise ParameterError(
                f"joint: {len(self.joints)} torso joints given for {self.n} elements; need {self.n - 1}"
            )
        for i, e in enumerate(self.elements, 1):
            _check_body(f"element[{i}] ({e.name})", e.mass, e.inertia)
            _positive(f"element[{i}].length", e.length)
            _nonnegative(f"element[{i}].offset", e.offset)
        _check_body("head", self.head.mass, self.head.inertia)
        _nonnegative("head.r", self.head.r)
        _nonnegative("head.d", self.head.d)
        _nonnegative("t0", self.t0)
        _nonnegative("gravity", self.gravity)
        _positive("neck.length.l_eq", self.neck.l_eq)
        blocks = [(f"joint[{i}]", j) for i, j in enumerate(self.joints, 1)]
        blocks += [("neck.nt", self.nt), ("neck.nh", self.nh), ("neck.ht", self.ht)]
        for name, j in blocks:
            for key in ("stop_front", "stop_back", "stop_side", "stop_twist"):
                value = getattr(j, key)
                if not 0.0 <= value < math.pi:
                    raise ParameterError(
                        f"{name}.{key} = {math.degrees(value):.6g} deg: allowed range is "
                        "[0, 180) deg (0 engages the stop from the straight posture)",
                        key=f"{name}.{key}")
            _nonnegative(f"{name}.ramp", j.ramp, unit="rad")
            for key in ("stop_bending_k", "stop_bending_c", "stop_twist_k", "stop_twist_c",
                        "elastic_bending_k", "elastic_bending_c", "elastic_twist_k",
                        "elastic_twist_c"):
                _coefficients(f"{name}.{key}", getattr(j, key))
            _muscle(f"{name}.muscle_bending", j.muscle_bending)
            _muscle(f"{name}.muscle_twist", j.muscle_twist)
            _neutral(f"{name}.neutral", j.neutral, torso=name.startswith("joint"))
        _coefficients("neck.length.k", self.neck.k)
        _coefficients("neck.length.c", self.neck.c)
        _muscle("neck.length.muscle", self.neck.muscle)
        return self


def _positive(name: str, value: float, unit: str = "SI") -> None:
    if not (value > 0.0 and math.isfinite(value)):
        raise ParameterError(f"{name} = {value!r}: allowed range is > 0 ({unit})", key=name)


def _nonnegative(name: str, value: float, unit: str = "SI") -> None:
    if not (value >= 0.0 and math.isfinite(value)):
        raise ParameterError(f"{name} = {value!r}: allowed range is >= 0 ({unit})", key=name)


def _check_body(name: str, mass: float, inertia: list[float]) -> None:
    _positive(f"{name}.mass", mass, "kg")
    if len(inertia) != 3:
        raise ParameterError(f"{name}.inertia: three principal inertias (i, j, k) are required")
    for axis, value in zip("ijk", inertia):
        _positive(f"{name}.inertia[{axis}]", value, "kg m^2")
    a, b, c = inertia
    if a + b < c or b + c < a or a + c < b:
        raise ParameterError(
            f"{name}.inertia = {list(inertia)}: principal inertias must satisfy the triangle "
            "inequality (each <= the sum of the other two)"
        )


def _coefficients(name: str, values: list[float]) -> None:
    if len(values) != 3:
        raise ParameterError(f"{name}: linear, quadratic and cubic terms (at most 3) expected")
    for j, v in enumerate(values, 1):
        _nonnegative(f"{name}[{j}]", v)


def _muscle(name: str, m: Muscle) -> None:
    for key in ("a1", "a2", "a3"):
        _nonnegative(f"{name}.{key}", getattr(m, key))
    if m.active and m.k <= 0.0:
        raise ParameterError(f"{name}: a2 + a3 |level| must be > 0 when the level is non-zero",
                             key=name)


# ---------------------------------------------------------------------------------------------
# Building an Occupant from a parsed parameter document (thesis units)

_ANGLE_KEYS = {"stop_front", "stop_back", "stop_side", "stop_twist", "ramp"}
_JOINT_COEFF_KEYS = {
    "stop_bending_k": _moment_units, "stop_bending_c": _moment_damp_units,
    "stop_twist_k": _moment_units, "stop_twist_c": _moment_damp_units,
    "elastic_bending_k": _moment_units, "elastic_bending_c": _moment_damp_units,
    "elastic_twist_k": _moment_units, "elastic_twist_c": _moment_damp_units,
}
_ANGLE_MUSCLE = {"a1": "s/rad", "a2": "N*m/rad", "a3": "1/rad", "level": "N*m"}
_LENGTH_MUSCLE = {"a1": "s/m", "a2": "N/m", "a3": "1/m", "level": "N"}


def _table(name: str, value, keys) -> dict:
    if not isinstance(value, dict):
        raise ParameterError(f"{name} = {_show(value)}: expected a table with keys "
                             f"{', '.join(sorted(keys))}, not {_kind(value)}", key=name)
    return value


def _coeffs(name: str, values, unit_of) -> list[float]:
    if isinstance(values, str):
        values = [values]
    if not isinstance(values, list) or not 1 <= len(values) <= 3:
        raise ParameterError(f"{name} = {_show(values)}: a list of 1 to 3 coefficients (linear, "
                             f"quadratic, cubic), like ['1.5 {unit_of(1)}']", key=name)
    out = [quantity(f"{name}[{j}]", v, unit_of(j), "nonnegative")
           for j, v in enumerate(values, 1)]
    return out + [0.0] * (3 - len(out))


OCCUPANT_KEYS = {"gravity", "gravity_on", "t0", "head", "element", "joint", "neck", "hip", "base"}


def _reject_unknown(name: str, table: dict, allowed: set[str]) -> None:
    for key in table:
        if key not in allowed:
            where = f"{name}: unknown key '{key}'" if name else f"unknown key '{key}' at the top level"
            raise ParameterError(
                f"{where}; allowed keys are {', '.join(sorted(allowed))}",
                key=f"{name}.{key}" if name else str(key),
            )


def _muscle_from(name: str, table, units: dict[str, str]) -> Muscle:
    _table(name, table, set(units))
    _reject_unknown(name, table, set(units))
    ranges = {"a1": "nonnegative", "a2": "nonnegative", "a3": "nonnegative", "level": "any"}
    m = Muscle(**{k: quantity(f"{name}.{k}", table[k], units[k], ranges[k]) for k in table})
    if m.active and m.k <= 0.0:
        raise ParameterError(
            f"{name} = {_show(table)}: a2 + a3 |level| must be > 0 when the level is non-zero",
            key=name)
    return m


def _neutral_from(name: str, values) -> list[float]:
    """A neutral frame from its file value: three angles with units (yaw, pitch, roll)."""
    if not isinstance(values, list) or len(values) != 3:
        raise ParameterError(f"{name} = {_show(values)}: three angles (Bowman yaw, pitch, "
                             "roll of the lower body relative to the upper one), like "
                             "['0 deg', '90 deg', '0 deg']", key=name)
    out = [quantity(f"{name}[{k}]", v, "rad") for k, v in enumerate(values, 1)]
    _neutral(name, out, written=values)
    return out


def joint_from(name: str, table: dict, torso: bool = False) -> Joint:
    """Build a Joint from a TOML table in thesis units; torso: a torso joint block, which may
    also have `neutral` (the neck blocks may not)."""
    allowed = _ANGLE_KEYS | set(_JOINT_COEFF_KEYS) | {"muscle_bending", "muscle_twist"}
    if torso:
        allowed = allowed | {"neutral"}
    _table(name, table, allowed)
    _reject_unknown(name, table, allowed)
    j = Joint()
    for key, value in table.items():
        if key == "neutral":
            j.neutral = _neutral_from(f"{name}.neutral", value)
        elif key in _ANGLE_KEYS:
            setattr(j, key, quantity(f"{name}.{key}", value, "rad",
                                     "nonnegative" if key == "ramp" else "stop"))
        elif key in _JOINT_COEFF_KEYS:
            setattr(j, key, _coeffs(f"{name}.{key}", value, _JOINT_COEFF_KEYS[key]))
        else:
            setattr(j, key, _muscle_from(f"{name}.{key}", value, _ANGLE_MUSCLE))
    return j


def _body_from(name: str, table, keys: dict[str, tuple[str, str]]) -> dict:
    _table(name, table, set(keys) | {"inertia", "name"})
    _reject_unknown(name, table, set(keys) | {"inertia", "name"})
    for key in list(keys) + ["inertia"]:
        if key not in table:
            raise ParameterError(f"{name}: missing key '{key}'", key=f"{name}.{key}")
    out = {k: quantity(f"{name}.{k}", table[k], u, allowed) for k, (u, allowed) in keys.items()}
    inertia = table["inertia"]
    if not isinstance(inertia, list) or len(inertia) != 3:
        raise ParameterError(f"{name}.inertia = {_show(inertia)}: three principal inertias "
                             "(i, j, k) are required, like ['2.45 lbf*in*s**2', ...]",
                             key=f"{name}.inertia")
    out["inertia"] = [quantity(f"{name}.inertia[{a}]", v, "kg*m**2", "positive")
                      for a, v in zip("ijk", inertia)]
    a, b, c = out["inertia"]
    if a + b < c or b + c < a or a + c < b:
        raise ParameterError(
            f"{name}.inertia = {_show(inertia)}: principal inertias must satisfy the triangle "
            "inequality (each <= the sum of the other two)", key=f"{name}.inertia")
    return out


def occupant_from_dict(doc: dict, source: str = "<dict>",
                       origins: dict[str, str] | None = None) -> Occupant:
    """Build and validate an Occupant from a parsed parameter document (thesis units).

    ParameterError names the file that holds the bad value: `source`, or for a key under a
    prefix of `origins` (see `owner`) that prefix's origin."""
    try:
        return _occupant_from_dict(doc)
    except ParameterError as exc:
        raise exc.located(owner(exc.key, origins, source)) from None


def _occupant_from_dict(doc: dict) -> Occupant:
    top = OCCUPANT_KEYS
    if not isinstance(doc, dict):
        raise ParameterError("a TOML table of occupant parameters is required")
    _reject_unknown("", doc, top)
    for key in ("head", "element", "neck", "t0"):
        if key not in doc:
            raise ParameterError(f"missing key '{key}'", key=key)
    head = Head(**_body_from("head", doc["head"], {"mass": ("kg", "positive"),
                                                    "r": ("m", "nonnegative"),
                                                    "d": ("m", "nonnegative")}))
    for key in ("element", "joint"):
        value = doc.get(key, [])
        if not isinstance(value, list):
            raise ParameterError(f"{key} = {_show(value)}: expected an array of tables "
                                 f"([[{key}]] blocks), not {_kind(value)}", key=key)
    if not doc["element"]:
        raise ParameterError("element: at least one torso element is required", key="element")
    elements = []
    for i, e in enumerate(doc["element"], 1):
        body = _body_from(f"element[{i}]", e, {"mass": ("kg", "positive"),
                                               "length": ("m", "positive"),
                                               "offset": ("m", "nonnegative")})
        name = e.get("name", f"element {i}")
        if not isinstance(name, str):
            raise ParameterError(f"element[{i}].name = {_show(name)}: text is required",
                                 key=f"element[{i}].name")
        elements.append(Element(name=name, **body))
    joints = [joint_from(f"joint[{i}]", t, torso=True)
              for i, t in enumerate(doc.get("joint", []), 1)]
    if len(joints) != len(elements) - 1:
        raise ParameterError(f"joint: {len(joints)} torso joints given for {len(elements)} "
                             f"elements; need {len(elements) - 1}", key="joint")
    neck = _table("neck", doc["neck"], {"nt", "nh", "ht", "length"})
    _reject_unknown("neck", neck, {"nt", "nh", "ht", "length"})
    length = _table("neck.length", neck.get("length", {}), {"l_eq", "k", "c", "muscle"})
    _reject_unknown("neck.length", length, {"l_eq", "k", "c", "muscle"})
    neck_length = NeckLength(
        l_eq=quantity("neck.length.l_eq", length.get("l_eq", "4 in"), "m", "positive"),
        k=_coeffs("neck.length.k", length.get("k", ["0 N/m"]), _force_units),
        c=_coeffs("neck.length.c", length.get("c", ["0 N*s/m"]), _force_damp_units),
        muscle=_muscle_from("neck.length.muscle", length.get("muscle", {}), _LENGTH_MUSCLE),
    )
    hip = None
    if "hip" in doc:
        if not isinstance(doc["hip"], list) or len(doc["hip"]) != 2:
            raise ParameterError(f"hip = {_show(doc['hip'])}: expected [x, z] of the hip joint "
                                 "in the pelvis frame, like ['0 in', '3.25 in']", key="hip")
        hip = tuple(quantity(f"hip[{a}]", v, "m") for a, v in zip("xz", doc["hip"]))
    gravity_on = doc.get("gravity_on", True)
    if not isinstance(gravity_on, bool):
        raise ParameterError(f"gravity_on = {_show(gravity_on)}: allowed values are true, false",
                             key="gravity_on")
    occ = Occupant(
        elements=elements,
        joints=joints,
        head=head,
        nt=joint_from("neck.nt", neck.get("nt", {})),
        nh=joint_from("neck.nh", neck.get("nh", {})),
        ht=joint_from("neck.ht", neck.get("ht", {})),
        neck=neck_length,
        t0=quantity("t0", doc["t0"], "m", "nonnegative"),
        gravity=quantity("gravity", doc.get("gravity", "9.80665 m/s**2"), "m/s**2",
                         "nonnegative"),
        gravity_on=gravity_on,
        hip=hip,
    )
    return occ.validate()


def load_occupant(path: str | Path | None = None) -> Occupant:
    """Read an occupant parameter file (default: the §8.1 50th-percentile male)."""
    path = Path(path) if path is not None else DEFAULT_FILE
    doc, origins = read_occupant(path)
    return occupant_from_dict(doc, source=str(path), origins=origins)


def default_occupant(legs: bool = False) -> Occupant:
    """The thesis's §8.1 occupant (n = 3), or with the estimated leg (n = 5)."""
    return load_occupant(LEGS_FILE if legs else DEFAULT_FILE)


def replace(obj, **changes):
    """dataclasses.replace for nested parameter containers."""
    return dataclasses.replace(obj, **changes)


def as_array(values) -> np.ndarray:
    return np.asarray(values, dtype=float)
