"""The sweep file: its keys and limits (MAX_CASES, MAX_AXIS), the varied settings
(Parameter), the parsed sweep (Sweep: every case's inputs and settings as a function of its
index), and parse_sweep / load_sweep, which reject a malformed file (SweepFileError, naming
the file, the key and what is allowed) before any case runs."""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .scenarios import builtin_names, is_builtin, scenario_object


class SweepFileError(ValueError):
    """A malformed sweep file: names the file, the key and what is allowed."""

    def __init__(self, source: str, key: str, message: str):
        super().__init__(f"{source}: {key}: {message}")
        self.source = source
        self.key = key


METHODS = ("grid", "random")
DISTRIBUTIONS = {
    "uniform": ("low", "high"),
    "loguniform": ("low", "high"),
    "normal": ("mean", "std"),
    "choice": ("values",),
}
TOP_KEYS = ("scenario", "method", "samples", "seed", "set", "parameters", "chunk", "moments")
# Per-law moment peaks: "auto" (the plugin's moment sensors where it has them; the reference
# laws on the reference path), "reference" (the reference laws at every step, on any path:
# exact but ~0.3 ms a step), "none".
MOMENTS = ("auto", "reference", "none")
# Size limits, checked before anything is allocated: the cases of one sweep (a grid's product
# or a random sample; --limit runs the first N of a larger spec) and the values of one grid
# axis (low/high/num builds the axis in memory).
MAX_CASES = 10_000_000
MAX_AXIS = 1_000_000


def _number(source, key, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise SweepFileError(source, key, f"{value!r} is not a finite number")
    return float(value)


def _values(source, key, value) -> tuple:
    if not isinstance(value, list) or not value:
        raise SweepFileError(source, key, "expected a non-empty list of values")
    for v in value:
        if not isinstance(v, (bool, int, float, str)):
            raise SweepFileError(source, key, f"{v!r}: values must be numbers, booleans or strings")
    return tuple(value)


@dataclass(frozen=True)
class Parameter:
    """One varied setting: its `--set` key, and how its values are made.

    kind: "values" (a list: grid axis or choice), "linspace"/"logspace" (grid), or one of
    DISTRIBUTIONS for random samples; args holds the numbers.
    """

    key: str
    kind: str
    args: tuple
    unit: str | None = None   # sampled numbers go to the scenario as "<number> <unit>"

    def representative(self):
        """A central value, used to check the scenario accepts the key before any case runs."""
        if self.kind in ("values", "choice"):
            return self.args[0]
        a, b = self.args[:2]
        if self.kind in ("loguniform", "logspace"):
            return math.sqrt(a * b)
        if self.kind == "normal":
            return a
        return (a + b) / 2

    def scenario_value(self, value):
        """The value as the scenario reads it (with the unit, when one is given)."""
        if self.unit is None or isinstance(value, (bool, str)):
            return value
        return f"{value!r} {self.unit}"

    def grid(self) -> tuple:
        if self.kind == "values":
            return self.args
        return _axis(self.kind, *self.args)

    def count(self) -> int:
        """The number of grid values (without building them)."""
        return len(self.args) if self.kind == "values" else int(self.args[2])

    def sample(self, rng: np.random.Generator):
        if self.kind in ("values", "choice"):
            return self.args[int(rng.integers(len(self.args)))]
        a, b = self.args
        if self.kind == "uniform":
            return float(rng.uniform(a, b))
        if self.kind == "loguniform":
            return float(math.exp(rng.uniform(math.log(a), math.log(b))))
        return float(rng.normal(a, b))


@functools.lru_cache(maxsize=64)
def _axis(kind: str, low: float, high: float, num: int) -> tuple:
    """A low/high/num grid axis (built once per process, not once per case)."""
    if kind == "logspace":
        return tuple(float(x) for x in np.geomspace(low, high, int(num)))
    return tuple(float(x) for x in np.linspace(low, high, int(num)))


def _parameter(source: str, method: str, key: str, table) -> Parameter:
    where = f"parameters.{key}"
    if not isinstance(table, dict):
        raise SweepFileError(source, where, "expected a table, e.g. { values = [1, 2] } or "
                             "{ distribution = \"uniform\", low = 0, high = 1 }")
    table = dict(table)
    unit = table.pop("unit", None)
    if unit is not None and (not isinstance(unit, str) or not unit.strip()):
        raise SweepFileError(source, f"{where}.unit", f"{unit!r}: expected a unit text, e.g. "
                             "\"ft*lbf\"")
    par = _parameter_values(source, method, where, key, table)
    return dataclasses.replace(par, unit=unit)


def _parameter_values(source: str, method: str, where: str, key: str, table: dict) -> Parameter:
    if method == "grid":
        allowed = {"values", "low", "high", "num", "spacing", "unit"}
        for k in table:
            if k not in allowed:
                raise SweepFileError(source, f"{where}.{k}", "unknown key; a grid parameter "
                                     f"takes {', '.join(sorted(allowed))}")
        if "values" in table:
            if set(table) != {"values"}:
                raise SweepFileError(source, where, "give either values or low/high/num")
            return Parameter(key, "values", _values(source, f"{where}.values", table["values"]))
        for k in ("low", "high", "num"):
            if k not in table:
                raise SweepFileError(source, where, f"missing key '{k}' (grid: values, or "
                                     "low, high, num)")
        low = _number(source, f"{where}.low", table["low"])
        high = _number(source, f"{where}.high", table["high"])
        num = table["num"]
        if isinstance(num, bool) or not isinstance(num, int) or num < 1:
            raise SweepFileError(source, f"{where}.num", f"{num!r}: allowed is an integer >= 1")
        if num > MAX_AXIS:
            raise SweepFileError(source, f"{where}.num", f"{num}: at most {MAX_AXIS:,} values "
                                 "per grid axis")
        if num > 1 and not low < high:
            raise SweepFileError(source, where, f"empty range: low = {low:g} must be < high = "
                                 f"{high:g}")
        spacing = table.get("spacing", "linear")
        if spacing not in ("linear", "log"):
            raise SweepFileError(source, f"{where}.spacing", f"{spacing!r}: allowed values are "
                                 "linear, log")
        if spacing == "log" and low <= 0:
            raise SweepFileError(source, f"{where}.low", "log spacing needs low > 0")
        return Parameter(key, "logspace" if spacing == "log" else "linspace", (low, high, num))

    dist = table.get("distribution", "choice" if "values" in table else None)
    if dist is None:
        raise SweepFileError(source, where, "missing key 'distribution'; allowed are "
                             f"{', '.join(DISTRIBUTIONS)} (or values = [...] for a choice)")
    if not isinstance(dist, str) or dist not in DISTRIBUTIONS:
        raise SweepFileError(source, f"{where}.distribution", f"{dist!r} is not a known "
                             f"distribution; allowed are {', '.join(DISTRIBUTIONS)}")
    need = DISTRIBUTIONS[dist]
    for k in table:
        if k != "distribution" and k not in need:
            raise SweepFileError(source, f"{where}.{k}", f"unknown key for a {dist} "
                                 f"distribution; it takes {', '.join(need)} (and unit)")
    for k in need:
        if k not in table:
            raise SweepFileError(source, where, f"missing key '{k}' ({dist} takes "
                                 f"{', '.join(need)})")
    if dist == "choice":
        return Parameter(key, "choice", _values(source, f"{where}.values", table["values"]))
    a = _number(source, f"{where}.{need[0]}", table[need[0]])
    b = _number(source, f"{where}.{need[1]}", table[need[1]])
    if dist == "normal":
        if not b > 0:
            raise SweepFileError(source, f"{where}.std", f"{b:g}: allowed range is > 0")
    else:
        if not a < b:
            raise SweepFileError(source, where, f"empty range: low = {a:g} must be < high = "
                                 f"{b:g}")
        if dist == "loguniform" and a <= 0:
            raise SweepFileError(source, f"{where}.low", f"{a:g}: loguniform needs low > 0")
    return Parameter(key, dist, (a, b))


@dataclass(frozen=True)
class Sweep:
    """A parsed, validated sweep: everything a worker needs to rebuild any case by index."""

    source: str
    scenario: str                # built-in name or resolved file path
    method: str
    parameters: tuple[Parameter, ...]
    fixed: tuple[tuple[str, object], ...] = ()
    samples: int = 0
    seed: int = 0
    chunk: int = 16              # cases per task (progress and Dask granularity)
    moments: str = "auto"

    text_sha256: str = ""        # of the sweep file's bytes (load_sweep), for resume checks

    @property
    def size(self) -> int:
        if self.method == "random":
            return self.samples
        return math.prod(p.count() for p in self.parameters)

    def case(self, index: int) -> dict[str, object]:
        """The varied settings of case `index` (0-based); a function of the index alone."""
        if not 0 <= index < self.size:
            raise IndexError(f"case {index} outside 0..{self.size - 1}")
        if self.method == "random":
            rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence([self.seed, index])))
            return {p.key: p.sample(rng) for p in self.parameters}
        out = {}
        rest = index
        for p in reversed(self.parameters):  # the last parameter varies fastest
            axis = p.grid()
            rest, k = divmod(rest, len(axis))
            out[p.key] = axis[k]
        return dict(reversed(list(out.items())))

    def settings(self, index: int) -> dict[str, object]:
        """All scenario settings of case `index` as the scenario reads them (units applied):
        the fixed ones, then the varied ones."""
        units = {p.key: p for p in self.parameters}
        varied = {k: units[k].scenario_value(v) for k, v in self.case(index).items()}
        return {**dict(self.fixed), **varied}

    def inputs(self, index: int) -> dict[str, object]:
        """Table columns of the inputs of case `index`: 'in.<key>' (with ' (<unit>)')."""
        out = {f"in.{k}": v for k, v in self.fixed}
        case = self.case(index)
        for p in self.parameters:
            out[f"in.{p.key}" + (f" ({p.unit})" if p.unit else "")] = case[p.key]
        return out

    def representative(self) -> dict[str, object]:
        """Fixed settings and a central value of every varied one (scenario values)."""
        return {**dict(self.fixed),
                **{p.key: p.scenario_value(p.representative()) for p in self.parameters}}


def parse_sweep(doc: dict, source: str = "<sweep>", base: Path | None = None,
                check_keys: bool = True) -> Sweep:
    """Validate a sweep document; raise SweepFileError naming the first bad key.

    check_keys: also ask the scenario whether it knows every setting (at a central value of
    each), so a misspelt key stops the sweep before any case runs."""
    for key in doc:
        if key not in TOP_KEYS:
            raise SweepFileError(source, key, f"unknown key; allowed keys are {', '.join(TOP_KEYS)}")
    if "scenario" not in doc:
        raise SweepFileError(source, "scenario", "missing: name a built-in scenario "
                             f"({', '.join(builtin_names())}) or a scenario file")
    scenario = doc["scenario"]
    if not isinstance(scenario, str) or not scenario:
        raise SweepFileError(source, "scenario", f"{scenario!r}: expected a name or a path")
    scenario = resolve_scenario_name(scenario, base, source)
    method = doc.get("method", "grid")
    if method not in METHODS:
        raise SweepFileError(source, "method", f"{method!r}: allowed values are {', '.join(METHODS)}")
    params = doc.get("parameters")
    if params is not None and not isinstance(params, dict):
        raise SweepFileError(source, "parameters", f"{params!r}: expected a table of settings "
                             "to vary, e.g. [parameters] stop_scale = { values = [1, 2] }")
    if not isinstance(params, dict) or not params:
        raise SweepFileError(source, "parameters", "missing or empty: name at least one "
                             "scenario setting to vary")
    fixed = doc.get("set", {})
    if not isinstance(fixed, dict):
        raise SweepFileError(source, "set", "expected a table of fixed settings")
    both = set(fixed) & set(params)
    if both:
        key = min(both)
        raise SweepFileError(source, f"set.{key}", "is also a varied parameter; give it once")
    parameters = tuple(_parameter(source, method, key, table) for key, table in params.items())
    samples = doc.get("samples")
    seed = doc.get("seed", 0)
    if method == "random":
        if samples is None:
            raise SweepFileError(source, "samples", "missing: a random sweep needs the number "
                                 "of cases")
        if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
            raise SweepFileError(source, "samples", f"{samples!r}: allowed is an integer >= 1")
        if samples > MAX_CASES:
            raise SweepFileError(source, "samples", f"{samples:,}: at most {MAX_CASES:,} cases "
                                 "per sweep; split it into several sweep files")
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise SweepFileError(source, "seed", f"{seed!r}: allowed is an integer >= 0")
    else:
        for key in ("samples", "seed"):
            if key in doc:
                raise SweepFileError(source, key, "only for method = \"random\"")
        for p in parameters:
            if p.kind not in ("values", "linspace", "logspace"):
                raise SweepFileError(source, f"parameters.{p.key}", "a grid takes values or "
                                     "low/high/num, not a distribution")
        size = math.prod(p.count() for p in parameters)
        if size > MAX_CASES:
            axes = " x ".join(str(p.count()) for p in parameters)
            raise SweepFileError(source, "parameters", f"the grid has {axes} = {size:,} cases: "
                                 f"at most {MAX_CASES:,} per sweep; coarsen it or split it")
        samples = 0
    chunk = doc.get("chunk", 16)
    if isinstance(chunk, bool) or not isinstance(chunk, int) or chunk < 1:
        raise SweepFileError(source, "chunk", f"{chunk!r}: allowed is an integer >= 1")
    for key, value in fixed.items():
        if not isinstance(value, (bool, int, float, str)):
            raise SweepFileError(source, f"set.{key}", f"{value!r}: expected a number, boolean "
                                 "or string")
    moments = doc.get("moments", "auto")
    if moments not in MOMENTS:
        raise SweepFileError(source, "moments", f"{moments!r}: allowed values are "
                             f"{', '.join(MOMENTS)}")
    sweep = Sweep(source=source, scenario=scenario, method=method, parameters=parameters,
                  fixed=tuple(fixed.items()), samples=int(samples), seed=int(seed), chunk=chunk,
                  moments=moments)
    if check_keys:
        bad = scenario_object(scenario).check(sweep.representative())
        if bad is not None:
            key, message = bad
            section = "set" if key in fixed else "parameters"
            raise SweepFileError(source, f"{section}.{key}", message)
    return sweep


def load_sweep(path: str | Path, **kwargs) -> Sweep:
    """Read and validate a sweep file."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise SweepFileError(str(path), "file", f"cannot read ({exc.strerror})") from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data[:exc.start].count(b"\n") + 1
        raise SweepFileError(str(path), "file", f"not UTF-8 text (byte {exc.start}, line "
                             f"{line}); a sweep file is TOML, which is UTF-8") from None
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SweepFileError(str(path), "file", f"not valid TOML ({exc})") from None
    sweep = parse_sweep(doc, source=str(path), base=path.parent, **kwargs)
    return dataclasses.replace(sweep, text_sha256=hashlib.sha256(data).hexdigest())


def resolve_scenario_name(name: str, base: Path | None, source: str) -> str:
    if is_builtin(name):
        return name
    path = Path(name)
    if not path.is_absolute() and base is not None:
        path = base / path
    if path.is_file():
        return str(path.resolve())
    raise SweepFileError(source, "scenario", f"{name!r} is neither a built-in scenario "
                         f"({', '.join(builtin_names())}) nor an existing file")
