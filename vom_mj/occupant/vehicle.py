"""Vehicle files: the seat an occupant sits in, the interior surfaces it can strike and the
belts that hold it (issue 12; the thesis's Chapter 11 step), in the thesis's units with each
unit stated, held in SI.

Frames: the vehicle frame is Bowman's (x forward, y right, z down), fixed in the vehicle; at
t = 0 it coincides with the inertial frame. Body points of the occupant are in that body's
Bowman axes (i forward, j right, k down along the body) from its mass centre, as everywhere in
the thesis. A file (TOML):

    name = "..."                      # what it is
    source = "..."                    # where its numbers come from
    [seat]
    pelvis = ["x in", "y in", "z in"] # the pelvis mass centre in the vehicle frame at t = 0
    recline = "deg"                   # torso (and head) pitch, Bowman sign: rearward lean > 0
    [[surface]]                       # a plane the occupant can strike (seat pan, floor, ...)
    name = "seat pan"
    point = ["x in", "y in", "z in"]  # a point of it, vehicle frame
    normal = [nx, ny, nz]             # unit vector (normalised here) from it into the occupant side
    axis = [ax, ay, az]               # first in-plane axis (made normal to `normal`)
    half_size = ["a in", "b in"]      # half extents along axis and normal x axis
    stiffness = ["k1 lbf/in", "k2 lbf/in**2", "k3 lbf/in**3"]   # F = k1 d + k2 d^2 + k3 d^3
    damping = "c lbf*s/in"            # F += c r d' (the sum never pulls), r = min(1, d / ramp)
    damping_ramp = "in"               # default 2 mm: damping grows from 0 at first touch
    friction = 0.5                    # Coulomb coefficient (number)
    slip_velocity = "m/s"             # friction's regularisation (default 0.1 m/s, see below)
    permanent_set = 0.6               # optional hysteresis: unloading from the largest depth
    unloading_exponent = 3            #   dm returns to the set s dm along f(dm) ((d - s dm) /
                                      #   (dm - s dm))^q (q >= the loading law's degree)
    touches = ["pelvis", "thigh"]     # occupant bodies (element names or "head") it acts on
    [[belt]]                          # a webbing path through anchors and body points
    name = "lap"
    path = [["vehicle", "x in", "y in", "z in"], ["pelvis", "x in", "y in", "z in"], ...]
    stiffness = "lbf"                 # webbing force per unit strain (EA)
    slack = "in"                      # webbing length beyond the taut path at t = 0 (>= 0)

Every value is refused with the file, the key, the value as written and what is allowed
(ParameterError), as in the occupant files.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .files import DATA, read_toml
from .units import ParameterError, _kind, _show, quantity

VEHICLE_KEYS = {"name", "source", "seat", "surface", "belt"}
SEAT_KEYS = {"pelvis", "recline"}
SURFACE_KEYS = {"name", "point", "normal", "axis", "half_size", "stiffness", "damping",
                "damping_ramp", "friction", "slip_velocity", "permanent_set",
                "unloading_exponent", "touches"}
# Default damping ramp (m): a damper that acts in full from the first touch makes the contact
# force jump by c d' at every onset, which RK4 integrates at O(h); measured on a 15 mph pulse on
# nbdl-sled, the energy balance closed to 5e-4 of the work on the occupant with no ramp (two
# onsets, -0.33 J each) and to ~1e-5 with 2 mm.
DAMPING_RAMP = 0.002
# Default regularisation of the friction law, F_t = -mu F_n v / sqrt(v^2 + v0^2) (m/s): below
# v0 friction acts as a damper of mu F_n / v0, which explicit RK4 at h = 0.1 ms follows only
# while h mu F_n / (v0 m) stays well inside its stability limit (2.8): measured on nbdl-sled,
# v0 = 1 mm/s (h mu F_n / (v0 m) ~ 2.6 on the pelvis) amplifies round-off until the force
# paths part by 1e-4 m within 40 ms; at 0.1 m/s they agree to round-off.
SLIP_VELOCITY = 0.1
BELT_KEYS = {"name", "path", "stiffness", "slack"}
VEHICLE_BODY = "vehicle"


@dataclass(frozen=True)
class Surface:
    """A plane of the interior (vehicle frame, SI): point (m), unit normal into the occupant
    side, unit in-plane axis, half extents (m) along axis and normal x axis, loading
    coefficients k (N/m, N/m^2, N/m^3), damping c (N s/m), friction coefficient, the
    occupant bodies it acts on (element names or "head") and the friction's slip velocity
    (m/s, SLIP_VELOCITY); hysteresis: the permanent set as a fraction of the largest depth (0:
    none, unloading along the loading law) and the unloading curve's exponent."""

    name: str
    point: np.ndarray
    normal: np.ndarray
    axis: np.ndarray
    half_size: tuple[float, float]
    k: tuple[float, float, float]
    c: float
    friction: float
    touches: tuple[str, ...]
    slip_velocity: float = SLIP_VELOCITY
    permanent_set: float = 0.0
    unloading_exponent: float = 3.0
    damping_ramp: float = DAMPING_RAMP


@dataclass(frozen=True)
class BeltPoint:
    """A point of a belt path: on "vehicle" (vehicle frame) or an occupant body (its Bowman
    axes from its mass centre); metres."""

    body: str
    position: np.ndarray


@dataclass(frozen=True)
class Belt:
    """A webbing path: points in order, stiffness ea (N per unit strain), slack (m)."""

    name: str
    path: tuple[BeltPoint, ...]
    ea: float
    slack: float


@dataclass(frozen=True)
class Seat:
    """Where the occupant sits at t = 0: pelvis mass centre (m, vehicle frame) and torso
    recline (rad, Bowman pitch: rearward lean positive)."""

    pelvis: np.ndarray
    recline: float = 0.0


@dataclass(frozen=True)
class Vehicle:
    """A vehicle file in SI: seat, interior surfaces, belts; `where` names the file."""

    name: str
    seat: Seat
    surfaces: tuple[Surface, ...] = ()
    belts: tuple[Belt, ...] = ()
    source: str = ""
    where: str = "vehicle"
    extra: dict = field(default_factory=dict)

    def bodies(self) -> set[str]:
        """The occupant body names this vehicle refers to (surfaces and belts)."""
        out = {b for s in self.surfaces for b in s.touches}
        out |= {p.body for b in self.belts for p in b.path if p.body != VEHICLE_BODY}
        return out

    def check_bodies(self, names: list[str]) -> None:
        """ParameterError unless every body this file names is one of `names` (the occupant's
        element names and "head")."""
        for k, s in enumerate(self.surfaces):
            for j, b in enumerate(s.touches):
                if b not in names:
                    raise ParameterError(
                        f"{self.where}: surface[{k}].touches[{j}] = {b!r}: not a body of this "
                        f"occupant; allowed: {', '.join(names)}", key=f"surface[{k}].touches")
        for k, belt in enumerate(self.belts):
            for j, p in enumerate(belt.path):
                if p.body != VEHICLE_BODY and p.body not in names:
                    raise ParameterError(
                        f"{self.where}: belt[{k}].path[{j}] = {p.body!r}: not a body of this "
                        f"occupant; allowed: vehicle, {', '.join(names)}",
                        key=f"belt[{k}].path")


def _table(name: str, value, keys: set[str]) -> dict:
    if not isinstance(value, dict):
        raise ParameterError(f"{name} = {_show(value)}: expected a table with keys "
                             f"{', '.join(sorted(keys))}, not {_kind(value)}", key=name)
    for key in value:
        if key not in keys:
            raise ParameterError(f"{name}: unknown key '{key}'; allowed keys are "
                                 f"{', '.join(sorted(keys))}", key=f"{name}.{key}")
    return value


def _required(name: str, table: dict, key: str):
    if key not in table:
        raise ParameterError(f"{name}: '{key}' is required", key=f"{name}.{key}")
    return table[key]


def _vector(name: str, value, unit: str, n: int = 3) -> np.ndarray:
    if not isinstance(value, list) or len(value) != n:
        raise ParameterError(f"{name} = {_show(value)}: a list of {n} values with units, like "
                             f"['1.5 in', ...]", key=name)
    return np.array([quantity(f"{name}[{j}]", v, unit) for j, v in enumerate(value)])


def _direction(name: str, value) -> np.ndarray:
    if (not isinstance(value, list) or len(value) != 3
            or any(isinstance(v, bool) or not isinstance(v, (int, float)) for v in value)):
        raise ParameterError(f"{name} = {_show(value)}: a list of 3 numbers (a direction in "
                             "the vehicle frame)", key=name)
    v = np.array(value, dtype=float)
    norm = float(np.linalg.norm(v))
    if not math.isfinite(norm) or norm < 1e-9:
        raise ParameterError(f"{name} = {_show(value)}: a non-zero finite direction is "
                             "required", key=name)
    return v / norm


def _coefficients(name: str, values) -> tuple[float, float, float]:
    units = ("N/m", "N/m**2", "N/m**3")
    if isinstance(values, str):
        values = [values]
    if not isinstance(values, list) or not 1 <= len(values) <= 3:
        raise ParameterError(f"{name} = {_show(values)}: a list of 1 to 3 coefficients "
                             "(linear, quadratic, cubic), like ['500 lbf/in']", key=name)
    k = [quantity(f"{name}[{j}]", v, units[j], "nonnegative") for j, v in enumerate(values)]
    k += [0.0] * (3 - len(k))
    if k[0] <= 0.0:
        raise ParameterError(f"{name}[0] = {_show(values[0])}: the linear stiffness must be > 0 "
                             "(a surface with no stiffness stops nothing)", key=name)
    return k[0], k[1], k[2]


def _surface(name: str, table) -> Surface:
    t = _table(name, table, SURFACE_KEYS)
    label = _required(name, t, "name")
    if not isinstance(label, str) or not label:
        raise ParameterError(f"{name}.name = {_show(label)}: a non-empty text is required",
                             key=f"{name}.name")
    normal = _direction(f"{name}.normal", _required(name, t, "normal"))
    axis = _direction(f"{name}.axis", t.get("axis", [1.0, 0.0, 0.0]))
    axis = axis - normal * float(axis @ normal)
    if np.linalg.norm(axis) < 1e-6:
        raise ParameterError(f"{name}.axis = {_show(t.get('axis'))}: must not be parallel to "
                             "the normal", key=f"{name}.axis")
    axis = axis / np.linalg.norm(axis)
    half = _required(name, t, "half_size")
    if not isinstance(half, list) or len(half) != 2:
        raise ParameterError(f"{name}.half_size = {_show(half)}: two lengths, like "
                             "['10 in', '8 in']", key=f"{name}.half_size")
    half_size = tuple(quantity(f"{name}.half_size[{j}]", v, "m", "positive")
                      for j, v in enumerate(half))
    friction = t.get("friction", 0.0)
    if isinstance(friction, bool) or not isinstance(friction, (int, float)) \
            or not (math.isfinite(friction) and friction >= 0):
        raise ParameterError(f"{name}.friction = {_show(friction)}: a number >= 0 is required",
                             key=f"{name}.friction")
    touches = _required(name, t, "touches")
    if (not isinstance(touches, list) or not touches
            or not all(isinstance(b, str) and b for b in touches)):
        raise ParameterError(f"{name}.touches = {_show(touches)}: a non-empty list of body "
                             "names (occupant element names or 'head')", key=f"{name}.touches")
    return Surface(
        name=label, point=_vector(f"{name}.point", _required(name, t, "point"), "m"),
        normal=normal, axis=axis, half_size=half_size,
        k=_coefficients(f"{name}.stiffness", _required(name, t, "stiffness")),
        c=quantity(f"{name}.damping", t.get("damping", "0 N*s/m"), "N*s/m", "nonnegative"),
        damping_ramp=quantity(f"{name}.damping_ramp", t.get("damping_ramp",
                                                             f"{DAMPING_RAMP} m"), "m",
                              "nonnegative"),
        friction=float(friction), touches=tuple(touches),
        slip_velocity=quantity(f"{name}.slip_velocity",
                               t.get("slip_velocity", f"{SLIP_VELOCITY} m/s"), "m/s",
                               "positive"),
        **_hysteresis(name, t))


def _hysteresis(name: str, t: dict) -> dict:
    """permanent_set in [0, 1) and unloading_exponent >= the loading law's degree (numbers)."""
    out = {}
    for key, low in (("permanent_set", 0.0), ("unloading_exponent", 1.0)):
        if key not in t:
            continue
        v = t[key]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise ParameterError(f"{name}.{key} = {_show(v)}: a number is required",
                                 key=f"{name}.{key}")
        out[key] = float(v)
    s = out.get("permanent_set", 0.0)
    if not 0.0 <= s < 1.0:
        raise ParameterError(f"{name}.permanent_set = {_show(t['permanent_set'])}: allowed "
                             "range is [0, 1) (a fraction of the largest depth; 0: no "
                             "hysteresis)", key=f"{name}.permanent_set")
    k = t.get("stiffness")
    degree = len(k) if isinstance(k, list) else 1
    q = out.get("unloading_exponent", 3.0)
    if q < degree:
        raise ParameterError(f"{name}.unloading_exponent = {_show(q)}: allowed range is >= "
                             f"{degree}, the degree of the loading law (else unloading would "
                             "rise above loading)", key=f"{name}.unloading_exponent")
    return out


def _belt(name: str, table) -> Belt:
    t = _table(name, table, BELT_KEYS)
    label = _required(name, t, "name")
    if not isinstance(label, str) or not label:
        raise ParameterError(f"{name}.name = {_show(label)}: a non-empty text is required",
                             key=f"{name}.name")
    path = _required(name, t, "path")
    if not isinstance(path, list) or len(path) < 2:
        raise ParameterError(f"{name}.path = {_show(path)}: a list of at least 2 points, each "
                             "[body, 'x in', 'y in', 'z in']", key=f"{name}.path")
    points = []
    for j, p in enumerate(path):
        if not isinstance(p, list) or len(p) != 4 or not isinstance(p[0], str):
            raise ParameterError(f"{name}.path[{j}] = {_show(p)}: [body, 'x in', 'y in', "
                                 "'z in'] with body 'vehicle' or an occupant body",
                                 key=f"{name}.path")
        points.append(BeltPoint(p[0], _vector(f"{name}.path[{j}]", p[1:], "m")))
    if points[0].body != VEHICLE_BODY or points[-1].body != VEHICLE_BODY:
        raise ParameterError(f"{name}.path: a belt starts and ends at anchors on the vehicle "
                             f"(first and last point's body must be 'vehicle')",
                             key=f"{name}.path")
    for j in range(1, len(points)):
        if np.linalg.norm(points[j].position - points[j - 1].position) < 1e-6 \
                and points[j].body == points[j - 1].body:
            raise ParameterError(f"{name}.path[{j}]: the same point as path[{j - 1}]",
                                 key=f"{name}.path")
    return Belt(label, tuple(points),
                ea=quantity(f"{name}.stiffness", _required(name, t, "stiffness"), "N",
                            "positive"),
                slack=quantity(f"{name}.slack", t.get("slack", "0 m"), "m", "nonnegative"))


def vehicle_from_dict(doc: dict, where: str = "vehicle") -> Vehicle:
    """A Vehicle from a parsed file; ParameterError naming `where`, the key and the range."""
    try:
        return _vehicle(doc, where)
    except ParameterError as exc:
        raise exc.located(where) from None


def _vehicle(doc: dict, where: str) -> Vehicle:
    for key in doc:
        if key not in VEHICLE_KEYS:
            raise ParameterError(f"unknown key '{key}' at the top level; allowed keys are "
                                 f"{', '.join(sorted(VEHICLE_KEYS))}", key=str(key))
    seat_t = _table("seat", _required("", doc, "seat"), SEAT_KEYS)
    seat = Seat(pelvis=_vector("seat.pelvis", _required("seat", seat_t, "pelvis"), "m"),
                recline=quantity("seat.recline", seat_t.get("recline", "0 deg"), "rad"))
    if abs(seat.recline) >= math.pi / 2:
        raise ParameterError(f"seat.recline = {_show(seat_t.get('recline'))}: allowed range is "
                             "(-90, 90) deg", key="seat.recline")
    surfaces = doc.get("surface", [])
    belts = doc.get("belt", [])
    for key, value in (("surface", surfaces), ("belt", belts)):
        if not isinstance(value, list):
            raise ParameterError(f"{key} = {_show(value)}: a list of tables ([[{key}]])",
                                 key=key)
    out_s = tuple(_surface(f"surface[{k}]", s) for k, s in enumerate(surfaces))
    out_b = tuple(_belt(f"belt[{k}]", b) for k, b in enumerate(belts))
    names = [s.name for s in out_s] + [b.name for b in out_b]
    for n in names:
        if names.count(n) > 1:
            raise ParameterError(f"name {n!r} is used twice (surfaces and belts need unique "
                                 "names)", key="name")
    name = doc.get("name", "vehicle")
    source = doc.get("source", "")
    if not isinstance(name, str) or not isinstance(source, str):
        raise ParameterError("name and source must be text", key="name")
    return Vehicle(name, seat, out_s, out_b, source, where)


def vehicle_file(name: str | Path) -> Path:
    """The path of a vehicle file: an existing path, or a shipped one by name (with or
    without .toml) in vom_mj/occupant/data/."""
    path = Path(name)
    if path.is_file():
        return path
    for candidate in (DATA / f"{name}", DATA / f"{name}.toml", DATA / f"vehicle-{name}.toml"):
        if candidate.is_file():
            return candidate
    shipped = sorted(p.stem for p in DATA.glob("vehicle-*.toml"))
    raise ParameterError(f"vehicle file {str(name)!r} not found (neither a file nor a shipped "
                         f"vehicle: {', '.join(shipped)})")


def load_vehicle(name: str | Path) -> Vehicle:
    """Read a vehicle file (a path or a shipped name); ParameterError naming the file."""
    path = vehicle_file(name)
    try:
        doc = read_toml(path)
    except (OSError, UnicodeDecodeError, ValueError) as exc:  # TOMLDecodeError is a ValueError
        raise ParameterError(f"{path}: cannot read the vehicle file: {exc}") from None
    return vehicle_from_dict(doc, where=str(path))
