"""Where a scenario comes from and what the command line changes in it.

The built-in scenarios (SCENARIO_DIR: vom_mj/crash/scenarios/, `builtin_names`), which file a
name means (`resolve`; the rule: the package docstring), the scenario file's top-level keys
(TOP_KEYS, CAMERAS), the step mode (`step_mode`: a fixed timestep, or "auto" with its
tolerance) and `--set key=value` items (parse_value, apply_sets, `_apply` with the
origins that let errors name the item), with the dotted-key paths they write.
"""

from __future__ import annotations

import copy
import os
import tomllib
from pathlib import Path

from ...occupant import parameters as params_stage
from ...occupant import units as occ_units
from .values import ScenarioError

# The scenario files: package data of vom_mj.crash.scenarios.
SCENARIO_DIR = Path(__file__).parent.parent / "scenarios"
TOP_KEYS = {"name", "title", "section", "source", "occupant", "duration", "timestep",
            "tolerance", "auto_tolerance", "output_interval", "camera", "comparison", "video",
            "parameters", "initial", "excitation"}
CAMERAS = ("side", "front", "oblique", "top")
# timestep = "auto": error-controlled steps (vom_mj.sim.adaptive); the scenario's timestep is
# then this nominal step: the first step tried, the comparison model's step and the grid the
# reports resample the accepted steps onto (output_interval must be a whole number of it).
AUTO = "auto"
NOMINAL_TIMESTEP = "0.1 ms"


def step_mode(doc: dict, origin) -> tuple[object, float | None]:
    """(timestep as written, tolerance) of a scenario document: a fixed step and None, or for
    timestep = "auto" the NOMINAL_TIMESTEP and the tolerance: key `tolerance`, else the
    scenario's own `auto_tolerance`, else vom_mj.sim.adaptive.DEFAULT_TOLERANCE (dimensionless,
    range adaptive.TOLERANCE_RANGE). `auto_tolerance` is the file's measured choice for its own
    crash, so it is checked (and allowed) whatever the step; `tolerance` is the user's, and
    refused with a fixed step, where it would do nothing. origin(key) names who wrote a key
    (the file or the --set item). ScenarioError for a bad tolerance, or a tolerance with a
    fixed step."""
    from ...sim import adaptive

    def checked(key):
        try:
            return adaptive.check_tolerance(doc[key])
        except ValueError:
            lo, hi = adaptive.TOLERANCE_RANGE
            raise ScenarioError(f"{origin(key)}: {key} = {occ_units._show(doc[key])}: allowed "
                                f"range is [{lo:g}, {hi:g}] (a number: the error-controlled "
                                'step\'s relative tolerance, with timestep = "auto")') from None

    raw = doc.get("timestep", NOMINAL_TIMESTEP)
    tolerance = doc.get("tolerance")
    own = checked("auto_tolerance") if "auto_tolerance" in doc else adaptive.DEFAULT_TOLERANCE
    if isinstance(raw, str) and raw.strip().lower() == AUTO:
        return NOMINAL_TIMESTEP, own if tolerance is None else checked("tolerance")
    if tolerance is not None:
        raise ScenarioError(f"{origin('tolerance')}: tolerance = {occ_units._show(tolerance)}: "
                            'applies only with timestep = "auto" (the timestep is '
                            f"{occ_units._show(raw)}); remove it or set timestep = \"auto\"")
    return raw, None


def builtin_names() -> list[str]:
    """Names of the scenarios shipped with the package."""
    return sorted(p.stem for p in SCENARIO_DIR.glob("*.toml"))


def resolve(name_or_path: str | Path) -> Path:
    """Path of a built-in scenario name or of a scenario file (the rule: module docstring).

    A bare name (no '.toml', no path separator) is a built-in first; else a file of that name
    in the current directory. A path or a name ending in '.toml' is that file."""
    if isinstance(name_or_path, Path):
        text, explicit = str(name_or_path), True
    else:
        text = str(name_or_path)
        explicit = (text.endswith(".toml") or os.sep in text
                    or (os.altsep is not None and os.altsep in text))
    if not text.strip():
        raise ScenarioError(f"{text!r}: a scenario name or file is required (built-in "
                            f"scenarios: {', '.join(builtin_names())})")
    path = Path(text)
    if not explicit:
        # a bare name has no separator, so this file is in SCENARIO_DIR (no listing of the
        # folder on this path: a sweep resolves its scenario for every case)
        builtin = SCENARIO_DIR / f"{text}.toml"
        if builtin.is_file():
            return builtin
        if path.is_file():
            return path
        hint = (f"; '{text}' here is a folder, not a scenario file" if path.is_dir() else
                "; give a scenario file as a path or with its .toml suffix")
        raise ScenarioError(f"{text}: not a built-in scenario ({', '.join(builtin_names())})"
                            f"{hint}")
    if path.is_file():
        return path
    what = "is a folder, not a scenario file" if path.is_dir() else "no such scenario file"
    raise ScenarioError(f"{text}: {what} (built-in scenarios: {', '.join(builtin_names())})")


def parse_value(text: str):
    """A --set value: TOML when it parses (numbers, booleans, arrays, quoted text), else text."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text.strip()


def _split_path(where: str, path: str) -> list:
    """'element[3].mass' -> ['element', 3, 'mass'] (indices 1-based, as in error messages)."""
    out: list = []
    for part in path.split("."):
        name, bracket, rest = part.partition("[")
        if not name:
            raise ScenarioError(f"{where}: empty key part in {path!r}")
        if bracket and not rest:
            raise ScenarioError(f"{where}: bad index in {path!r}; write e.g. element[3].mass "
                                "(elements and joints count from 1)")
        out.append(name)
        while rest:
            idx, sep, rest = rest.partition("]")
            if not sep or not idx.isdigit() or int(idx) < 1 or (rest and not rest.startswith("[")):
                raise ScenarioError(f"{where}: bad index in {path!r}; write e.g. element[3].mass "
                                    "(elements and joints count from 1)")
            out.append(int(idx))
            rest = rest[1:] if rest else rest
    return out


def _set_path(where: str, doc: dict, path: str, value, create: bool = True) -> None:
    parts = _split_path(where, path)
    node = doc
    for k, part in enumerate(parts[:-1]):
        nxt = parts[k + 1]
        if isinstance(part, int):
            if not isinstance(node, list) or part > len(node):
                have = len(node) if isinstance(node, list) else 0
                raise ScenarioError(f"{where}: {path}: index {part} is out of range (the list "
                                    f"has {have} entries, counted from 1)")
            node = node[part - 1]
            continue
        if not isinstance(node, dict):
            raise ScenarioError(f"{where}: {path}: {parts[k - 1]!r} is a value, not a table")
        if part not in node:
            if not create:
                raise ScenarioError(f"{where}: {path}: no key {part!r}")
            node[part] = [] if isinstance(nxt, int) else {}
        node = node[part]
    last = parts[-1]
    if isinstance(last, int):
        if not isinstance(node, list) or last > len(node):
            raise ScenarioError(f"{where}: {path}: index {last} is out of range")
        node[last - 1] = value
    elif not isinstance(node, dict):
        raise ScenarioError(f"{where}: {path}: cannot set {last!r} inside a value")
    else:
        node[last] = value


def _flatten(table: dict, prefix: str = "") -> dict:
    """Nested parameter tables to dotted keys (leaves: values and inline muscle tables)."""
    out = {}
    for key, value in table.items():
        path = f"{prefix}.{key}" if prefix else key
        if isinstance(value, dict):
            out.update(_flatten(value, path))
        else:
            out[path] = value
    return out


def _set_items(sets, where: str):
    """(key, value, origin) of each --set item; origin names the item ("--set key=value")."""
    out = []
    for item in sets:
        if not isinstance(item, str):
            raise ScenarioError(f"{where} {item!r}: expected key=value text")
        key, sep, raw = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ScenarioError(f"--set {item!r}: expected key=value, e.g. duration=0.1 or "
                                'neck.nt.muscle_bending.level="16 ft*lbf"')
        if raw.strip()[:1] in ("[", "{", '"', "'"):
            try:
                tomllib.loads(f"v = {raw}")
            except tomllib.TOMLDecodeError as exc:
                raise ScenarioError(f"--set {item}: {key} = {raw.strip()!r} is not a valid TOML "
                                    f"value ({exc}): close its brackets and quotes, e.g. "
                                    "'[\"333 ft*lbf/deg\"]' or '\"16 ft*lbf\"'") from None
        out.append((key, parse_value(raw), f"--set {item}"))
    return out


def _apply(doc: dict, sets, where: str) -> tuple[dict, dict[str, str]]:
    """apply_sets and the origins of the values it set: {dotted scenario key: '--set ...'};
    occupant parameters under 'parameters.<key>'."""
    doc = copy.deepcopy(doc)
    origins: dict[str, str] = {}
    for key, value, origin in _set_items(sets, where):
        head = _split_path(origin, key)[0]
        if head == "parameters":
            rest = key[len("parameters."):]
            if not isinstance(doc.setdefault("parameters", {}), dict):
                raise ScenarioError(f"{origin}: parameters: the scenario's parameters is not a "
                                    "table of dotted keys")
            if not rest:
                raise ScenarioError(f"{origin}: name an occupant parameter after "
                                    "'parameters.', e.g. parameters.t0=\"5 in\"")
            _split_path(origin, rest)
            doc["parameters"][rest] = value
            origins[f"parameters.{rest}"] = origin
        elif head in TOP_KEYS:
            _set_path(origin, doc, key, value)
            origins[key] = origin
        else:
            _split_path(origin, key)
            if head not in params_stage.OCCUPANT_KEYS:
                raise ScenarioError(
                    f"{origin}: unknown key '{head}': neither a scenario key "
                    f"({', '.join(sorted(TOP_KEYS))}) nor an occupant parameter "
                    f"({', '.join(sorted(params_stage.OCCUPANT_KEYS - {'base'}))}, ...)")
            params = doc.setdefault("parameters", {})
            if not isinstance(params, dict):
                raise ScenarioError(f"{origin}: parameters: the scenario's parameters is not a "
                                    "table of dotted keys")
            params[key] = value
            origins[f"parameters.{key}"] = origin
    return doc, origins


def apply_sets(doc: dict, sets, where: str = "--set") -> dict:
    """A copy of a scenario document with --set key=value items applied."""
    return _apply(doc, sets, where)[0]
