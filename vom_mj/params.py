"""Occupant parameters: read in the thesis's units, checked, held in SI.

Stage 1 of the flow (parameters -> model -> simulation -> results -> reports). A parameter file
is TOML whose values carry their units as strings ("11.33 in", "189 ft*lbf/deg"); pint converts
them to SI (kg, m, s, N, rad). Dataclasses here are plain SI containers with no behaviour beyond
validation, so every later stage can trust them.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import math
import re
import threading
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pint

ureg = pint.UnitRegistry()
DATA = Path(__file__).parent / "data"
DEFAULT_FILE = DATA / "occupant-50th-male.toml"
LEGS_FILE = DATA / "occupant-50th-male-legs.toml"


class ParameterError(ValueError):
    """A parameter is unknown, has the wrong unit, or lies outside its allowed range."""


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
                        "[0, 180) deg (0 engages the stop from the straight posture)"
                    )
            _nonnegative(f"{name}.ramp", j.ramp, unit="rad")
            for key in ("stop_bending_k", "stop_bending_c", "stop_twist_k", "stop_twist_c",
                        "elastic_bending_k", "elastic_bending_c", "elastic_twist_k",
                        "elastic_twist_c"):
                _coefficients(f"{name}.{key}", getattr(j, key))
            _muscle(f"{name}.muscle_bending", j.muscle_bending)
            _muscle(f"{name}.muscle_twist", j.muscle_twist)
        _coefficients("neck.length.k", self.neck.k)
        _coefficients("neck.length.c", self.neck.c)
        _muscle("neck.length.muscle", self.neck.muscle)
        return self


def _positive(name: str, value: float, unit: str = "SI") -> None:
    if not (value > 0.0 and math.isfinite(value)):
        raise ParameterError(f"{name} = {value!r}: allowed range is > 0 ({unit})")


def _nonnegative(name: str, value: float, unit: str = "SI") -> None:
    if not (value >= 0.0 and math.isfinite(value)):
        raise ParameterError(f"{name} = {value!r}: allowed range is >= 0 ({unit})")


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
        raise ParameterError(f"{name}: a2 + a3 |level| must be > 0 when the level is non-zero")


# ---------------------------------------------------------------------------------------------
# Reading files

_ANGLE_KEYS = {"stop_front", "stop_back", "stop_side", "stop_twist", "ramp"}
_JOINT_COEFF_KEYS = {
    "stop_bending_k": _moment_units, "stop_bending_c": _moment_damp_units,
    "stop_twist_k": _moment_units, "stop_twist_c": _moment_damp_units,
    "elastic_bending_k": _moment_units, "elastic_bending_c": _moment_damp_units,
    "elastic_twist_k": _moment_units, "elastic_twist_c": _moment_damp_units,
}
_ANGLE_MUSCLE = {"a1": "s/rad", "a2": "N*m/rad", "a3": "1/rad", "level": "N*m"}
_LENGTH_MUSCLE = {"a1": "s/m", "a2": "N/m", "a3": "1/m", "level": "N"}


_UNIT_WORD = r"[A-Za-z_%\u00b0\u00b5]+(?:\*\*-?\d+)?"
_NUMBER_UNIT = re.compile(r"\s*([+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)\s+"
                          rf"({_UNIT_WORD}(?:\s*[*/]\s*{_UNIT_WORD})*)\s*\Z")


@functools.lru_cache(maxsize=4096)
def convert(text: str, unit: str) -> float:
    """The value of a text with its unit ('11.33 in') in `unit`, by pint; a bare number is
    taken as is. pint's errors propagate (and are not cached).

    Fast and exact: pint converts a multiplicative unit as magnitude * factor (one product), so
    '<number> <unit>' is float(number) times the unit's factor, which is computed by pint once
    per unit (pint's parse costs ~0.3-0.7 ms a text; sweeps send a new number every case).
    Anything else (offset units, expressions) goes through pint whole. Memoized."""
    simple = _NUMBER_UNIT.match(text)
    if simple is not None:
        factor = _unit_factor(simple.group(2), unit)
        if factor is not None:
            return float(simple.group(1)) * factor
    q = ureg.Quantity(text)
    return float(q.to(unit).magnitude if not isinstance(q, (int, float)) else q)


@functools.lru_cache(maxsize=1024)
def _unit_factor(unit_text: str, unit: str) -> float | None:
    """pint's factor from `unit_text` to `unit` (None: not a plain multiplicative unit)."""
    q = ureg.Quantity("1 " + unit_text)
    if isinstance(q, (int, float)) or q.magnitude != 1 or not q._is_multiplicative:
        return None
    return float(q.to(unit).magnitude)


@functools.lru_cache(maxsize=256)
def _dimensionless(unit: str) -> bool:
    return bool(ureg(unit).dimensionless)


def quantity(name: str, text, unit: str) -> float:
    """Parse a value with its unit (e.g. '11.33 in') and return it in `unit` (SI)."""
    if isinstance(text, bool) or not isinstance(text, (str, int, float)):
        raise ParameterError(f"{name} = {text!r}: expected a number with its unit, like '1.5 {unit}'")
    if isinstance(text, (int, float)):
        if _dimensionless(unit) and unit not in ("rad",):
            return float(text)
        raise ParameterError(f"{name} = {text!r}: a unit is required (SI unit: {unit})")
    try:
        return convert(text, unit)
    except (pint.errors.PintError, ValueError, TypeError, AttributeError) as exc:
        raise ParameterError(f"{name} = {text!r}: cannot read as {unit} ({exc})") from None


def _coeffs(name: str, values, unit_of) -> list[float]:
    if isinstance(values, str):
        values = [values]
    if not isinstance(values, list) or not 1 <= len(values) <= 3:
        raise ParameterError(f"{name}: a list of 1 to 3 coefficients (linear, quadratic, cubic)")
    out = [quantity(f"{name}[{j}]", v, unit_of(j)) for j, v in enumerate(values, 1)]
    return out + [0.0] * (3 - len(out))


def _reject_unknown(name: str, table: dict, allowed: set[str]) -> None:
    for key in table:
        if key not in allowed:
            raise ParameterError(
                f"{name}: unknown key '{key}'; allowed keys are {', '.join(sorted(allowed))}"
            )


def _muscle_from(name: str, table: dict, units: dict[str, str]) -> Muscle:
    if not isinstance(table, dict):
        raise ParameterError(f"{name}: expected a table with keys a1, a2, a3, level")
    _reject_unknown(name, table, set(units))
    return Muscle(**{k: quantity(f"{name}.{k}", table[k], units[k]) for k in table})


def joint_from(name: str, table: dict) -> Joint:
    """Build a Joint from a TOML table in thesis units."""
    allowed = _ANGLE_KEYS | set(_JOINT_COEFF_KEYS) | {"muscle_bending", "muscle_twist"}
    _reject_unknown(name, table, allowed)
    j = Joint()
    for key, value in table.items():
        if key in _ANGLE_KEYS:
            setattr(j, key, quantity(f"{name}.{key}", value, "rad"))
        elif key in _JOINT_COEFF_KEYS:
            setattr(j, key, _coeffs(f"{name}.{key}", value, _JOINT_COEFF_KEYS[key]))
        else:
            setattr(j, key, _muscle_from(f"{name}.{key}", value, _ANGLE_MUSCLE))
    return j


def _body_from(name: str, table: dict, keys: dict[str, str]) -> dict:
    _reject_unknown(name, table, set(keys) | {"inertia", "name"})
    for key in list(keys) + ["inertia"]:
        if key not in table:
            raise ParameterError(f"{name}: missing key '{key}'")
    out = {k: quantity(f"{name}.{k}", table[k], u) for k, u in keys.items()}
    inertia = table["inertia"]
    if not isinstance(inertia, list) or len(inertia) != 3:
        raise ParameterError(f"{name}.inertia: three principal inertias (i, j, k) are required")
    out["inertia"] = [quantity(f"{name}.inertia[{a}]", v, "kg*m**2") for a, v in zip("ijk", inertia)]
    return out


def occupant_from_dict(doc: dict, source: str = "<dict>") -> Occupant:
    """Build and validate an Occupant from a parsed parameter document (thesis units)."""
    top = {"gravity", "gravity_on", "t0", "head", "element", "joint", "neck", "hip", "base"}
    _reject_unknown(source, doc, top)
    for key in ("head", "element", "neck", "t0"):
        if key not in doc:
            raise ParameterError(f"{source}: missing key '{key}'")
    head = Head(**_body_from("head", doc["head"], {"mass": "kg", "r": "m", "d": "m"}))
    elements = []
    for i, e in enumerate(doc["element"], 1):
        body = _body_from(f"element[{i}]", e, {"mass": "kg", "length": "m", "offset": "m"})
        elements.append(Element(name=str(e.get("name", f"element {i}")), **body))
    joints = [joint_from(f"joint[{i}]", t) for i, t in enumerate(doc.get("joint", []), 1)]
    neck = doc["neck"]
    _reject_unknown("neck", neck, {"nt", "nh", "ht", "length"})
    length = neck.get("length", {})
    _reject_unknown("neck.length", length, {"l_eq", "k", "c", "muscle"})
    neck_length = NeckLength(
        l_eq=quantity("neck.length.l_eq", length.get("l_eq", "4 in"), "m"),
        k=_coeffs("neck.length.k", length.get("k", ["0 N/m"]), _force_units),
        c=_coeffs("neck.length.c", length.get("c", ["0 N*s/m"]), _force_damp_units),
        muscle=_muscle_from("neck.length.muscle", length.get("muscle", {}), _LENGTH_MUSCLE),
    )
    hip = None
    if "hip" in doc:
        if not isinstance(doc["hip"], list) or len(doc["hip"]) != 2:
            raise ParameterError("hip: expected [x, z] of the hip joint in the pelvis frame")
        hip = tuple(quantity(f"hip[{a}]", v, "m") for a, v in zip("xz", doc["hip"]))
    gravity_on = doc.get("gravity_on", True)
    if not isinstance(gravity_on, bool):
        raise ParameterError(f"gravity_on = {gravity_on!r}: allowed values are true, false")
    occ = Occupant(
        elements=elements,
        joints=joints,
        head=head,
        nt=joint_from("neck.nt", neck.get("nt", {})),
        nh=joint_from("neck.nh", neck.get("nh", {})),
        ht=joint_from("neck.ht", neck.get("ht", {})),
        neck=neck_length,
        t0=quantity("t0", doc["t0"], "m"),
        gravity=quantity("gravity", doc.get("gravity", "9.80665 m/s**2"), "m/s**2"),
        gravity_on=gravity_on,
        hip=hip,
    )
    try:
        return occ.validate()
    except ParameterError as exc:
        raise ParameterError(f"{source}: {exc}") from None


_TOML: dict[str, dict] = {}  # file text -> parsed document
_TOML_LOCK = threading.Lock()


def copy_doc(doc):
    """A copy of a parsed TOML document (its tables and arrays; the values are immutable)."""
    if isinstance(doc, dict):
        return {k: copy_doc(v) for k, v in doc.items()}
    if isinstance(doc, list):
        return [copy_doc(v) for v in doc]
    return doc


def read_toml(path: Path) -> dict:
    """A parsed TOML file; each call reads the file but parses a text only once per process
    (sweeps read the same parameter and scenario files for every case) and returns its own
    copy. OSError, TOMLDecodeError and UnicodeDecodeError propagate."""
    text = Path(path).read_text()
    with _TOML_LOCK:
        doc = _TOML.get(text)
    if doc is None:
        doc = tomllib.loads(text)
        with _TOML_LOCK:
            if len(_TOML) > 64:
                _TOML.clear()
            _TOML[text] = doc
    return copy_doc(doc)


def _read_doc(path: Path) -> dict:
    try:
        doc = read_toml(path)
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise ParameterError(f"{path}: cannot read parameter file ({exc})") from None
    base = doc.pop("base", None)
    if base is None:
        return doc
    merged = _read_doc((path.parent / base).resolve())
    # A derived file appends elements and joints and overrides top-level keys.
    for key, value in doc.items():
        if key in ("element", "joint"):
            merged[key] = merged.get(key, []) + value
        else:
            merged[key] = value
    return merged


def load_occupant(path: str | Path | None = None) -> Occupant:
    """Read an occupant parameter file (default: the §8.1 50th-percentile male)."""
    path = Path(path) if path is not None else DEFAULT_FILE
    return occupant_from_dict(_read_doc(path), source=str(path))


def default_occupant(legs: bool = False) -> Occupant:
    """The thesis's §8.1 occupant (n = 3), or with the estimated leg (n = 5)."""
    return load_occupant(LEGS_FILE if legs else DEFAULT_FILE)


def replace(obj, **changes):
    """dataclasses.replace for nested parameter containers."""
    return dataclasses.replace(obj, **changes)


def as_array(values) -> np.ndarray:
    return np.asarray(values, dtype=float)
