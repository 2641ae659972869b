"""Malformed inputs made from the schemas of the shipped files, for the bad-input tests
(tests/test_malformed_cli.py, hypothesis) and the corpus (scripts/fault_corpus.py).

A mutation takes one leaf of a valid document (the shipped `side` scenario, the default
occupant, a sweep file) or one `--set` item and makes it wrong in a way no reading can accept:
NaN or infinity with the leaf's own unit, a unit of a nonsense dimension, a stiffness or rate
with its angle unit dropped, a table or a list where a value goes, text where a number goes, a
number where text goes, an unknown key. Each case knows the key its error message must name.
"""

from __future__ import annotations

import math
import re
import tomllib
from dataclasses import dataclass
from pathlib import Path

from vom_mj.crash import scenario
from vom_mj.occupant.files import DEFAULT_FILE

FREE_TEXT = {"name", "title", "section", "source"}   # any text is valid there
BOOL_KEYS = {"comparison", "video", "gravity_on"}


def dump(doc: dict) -> str:
    """TOML text of a document (top-level keys with inline values)."""
    return "".join(f"{_key(k)} = {_value(v)}\n" for k, v in doc.items())


def _key(k: str) -> str:
    return k if re.fullmatch(r"[A-Za-z0-9_-]+", k) else '"' + k.replace('"', '\\"') + '"'


def _value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_key(k)} = {_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(v)


def leaves(doc, path=()):
    """(path, value) of every leaf; a path is a tuple of keys and 0-based list indices."""
    if isinstance(doc, dict):
        for k, v in doc.items():
            yield from leaves(v, path + (k,))
    elif isinstance(doc, list) and doc and isinstance(doc[0], dict):
        for i, v in enumerate(doc):
            yield from leaves(v, path + (i,))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            yield path + (i,), v
    else:
        yield path, doc


def tables(doc, path=()):
    """Paths of every table (where an unknown key can be added)."""
    if isinstance(doc, dict):
        yield path
        for k, v in doc.items():
            yield from tables(v, path + (k,))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            if isinstance(v, dict):
                yield from tables(v, path + (i,))


def key_name(path) -> str:
    """The last named part of a path: what the error message must contain."""
    return next(p for p in reversed(path) if isinstance(p, str))


def set_at(doc, path, value):
    node = doc
    for p in path[:-1]:
        node = node[p]
    node[path[-1]] = value


_UNIT_TEXT = re.compile(r"^\s*[-+0-9.eE]+\s+(.+)$")


def mutations(path, value) -> list[tuple[str, object]]:
    """(what, bad value) for one leaf; each is invalid whatever the leaf means."""
    name = key_name(path)
    out: list[tuple[str, object]] = [("table", {"bad": 1}), ("list of tables", [{"x": 1}])]
    if name in FREE_TEXT:
        return [("number for text", 3)] + out[:1]
    if name in BOOL_KEYS:
        return [("text for a boolean", "yes"), ("number for a boolean", 2)] + out[:1]
    if isinstance(value, str):
        m = _UNIT_TEXT.match(value)
        if m:
            unit = m.group(1)
            out += [("nan", f"nan {unit}"), ("inf", f"inf {unit}"),
                    ("wrong dimension", "2 furlong*kg**3"),
                    ("boolean", True)]
            if re.search(r"\bdeg\b|\brad\b", unit) and re.search(r"[*/]", unit):
                stripped = re.sub(r"\s*[*/]\s*(deg|rad)\b|\b(deg|rad)\s*\*\s*", "", unit)
                stripped = re.sub(r"\(\s*s\s*\)", "s", stripped)
                if stripped and stripped != unit:
                    out.append(("angle unit dropped", f"{value.split()[0]} {stripped}"))
        else:
            out += [("number for text", 3), ("unknown word", "no-such-choice"),
                    ("boolean", True)]
    elif isinstance(value, bool):
        out += [("text for a boolean", "yes")]
    elif isinstance(value, (int, float)):
        out += [("nan", math.nan), ("inf", math.inf), ("text", "seven"), ("boolean", True)]
    return out


@dataclass
class Case:
    """One malformed input: the files to write, the command's arguments, the key to name."""

    kind: str          # scenario, occupant, sweep, set, vehicle
    what: str
    key: str
    files: dict        # name -> text
    args: list         # CLI arguments (file names relative to the case folder)

    @property
    def label(self) -> str:
        return f"{self.kind}: {self.key}: {self.what}"


SHORT = {"duration": "3 ms", "output_interval": "1 ms", "video": False}


def side_doc() -> dict:
    doc = tomllib.loads(scenario.resolve("side").read_text())
    doc.update(SHORT)
    return doc


def occupant_doc() -> dict:
    return tomllib.loads(DEFAULT_FILE.read_text())


def sweep_doc() -> dict:
    return {"scenario": "side", "method": "random", "samples": 2, "seed": 1,
            "set": {"duration": "3 ms", "comparison": False},
            "parameters": {"neck.nt.muscle_bending.level":
                           {"distribution": "uniform", "low": 0.0, "high": 16.0,
                            "unit": "ft*lbf"}}}


# Sweep leaves whose mutation the sweep file cannot see wrong by itself: none are skipped; a
# sweep with a bad value fails in its cases and so exits non-zero with the count.

def _file_cases(kind: str, make, files, args, skip=(), unknown_keys: bool = True) -> list[Case]:
    """Every leaf mutation of the document `make()` makes (leaves whose first key is in
    `skip` left alone) and, with unknown_keys, an unknown key added to each of its tables;
    files(doc) gives the case's files, args its command."""
    base = make()
    cases = []
    for path, value in leaves(base):
        if path[0] in skip:
            continue
        for what, bad in mutations(path, value):
            doc = make()
            set_at(doc, path, bad)
            cases.append(Case(kind, what, key_name(path), files(doc), args))
    for path in tables(base) if unknown_keys else ():
        doc = make()
        node = doc
        for p in path:
            node = node[p]
        node["colour"] = 1
        cases.append(Case(kind, "unknown key", "colour", files(doc), args))
    return cases


def scenario_cases() -> list[Case]:
    return _file_cases("scenario", side_doc, lambda d: {"scn.toml": dump(d)},
                       ["run", "scn.toml"], skip=SHORT)


def occupant_files(doc: dict) -> dict:
    """An occupant document's case files: it, and the side scenario that uses it."""
    scn = side_doc()
    scn["occupant"] = "occ.toml"
    scn.pop("parameters", None)
    return {"occ.toml": dump(doc), "scn.toml": dump(scn)}


def occupant_cases() -> list[Case]:
    return _file_cases("occupant", occupant_doc, occupant_files, ["run", "scn.toml"],
                       unknown_keys=False)


def sweep_cases() -> list[Case]:
    return _file_cases("sweep", sweep_doc, lambda d: {"sw.toml": dump(d)}, ["sweep", "sw.toml"])


def vehicle_doc() -> dict:
    from vom_mj.occupant.vehicle import vehicle_file

    return tomllib.loads(vehicle_file("sedan-driver").read_text())


def vehicle_files(doc: dict) -> dict:
    """A vehicle document's case files: it, and a short vehicle scenario that uses it."""
    scn = {"name": "veh", "title": "t", "source": "malformed vehicle", "occupant": "seated",
           "duration": "3 ms", "output_interval": "1 ms", "video": False,
           "excitation": {"kind": "vehicle", "vehicle": "veh.toml", "settle": "0 s",
                          "pulse": {"shape": "half-sine", "delta_v": ["-5 mph", "0 mph"],
                                    "duration": "2 ms"}}}
    return {"veh.toml": dump(doc), "scn.toml": dump(scn)}


def vehicle_cases() -> list[Case]:
    return _file_cases("vehicle", vehicle_doc, vehicle_files, ["run", "scn.toml"])


def _set_text(value) -> str:
    return _value(value)


def set_cases() -> list[Case]:
    cases = []
    base = side_doc()
    for path, value in leaves(base):
        if path[0] in SHORT or any(isinstance(p, int) for p in path):
            continue
        key = ".".join(path)
        for what, bad in mutations(path, value):
            if isinstance(bad, (dict, list)):
                continue
            cases.append(Case("set", what, key_name(path), {},
                              ["run", "side", "--set", "duration=0.003", "--set",
                               f"{key}={_set_text(bad)}"]))
    for text in ("duration=[", "duration=", "=3", "duration", "initial..neck=1",
                 "element[0].mass=1", "element[x].mass=1", "excitation.kind=nope",
                 "no_such_key=1", "neck.nt.colour=1"):
        key = text.partition("=")[0] or "--set"
        cases.append(Case("set", "malformed item", key.split(".")[-1].split("[")[0] or "--set",
                          {}, ["run", "side", "--set", text]))
    return cases


def all_cases() -> list[Case]:
    return (scenario_cases() + occupant_cases() + sweep_cases() + set_cases()
            + vehicle_cases())


VERDICTS = ("clear", "traceback", "left", "accepted", "unnamed")


def judge(case: Case) -> tuple[str, str]:
    """(verdict, output) of one case run through the `vom` command in a fresh folder:
    clear (non-zero exit, the key named, no traceback, nothing left), traceback (an exception
    escaped, a traceback printed, or an 'internal error'), left (something written beside the
    inputs), accepted (exit 0), unnamed (refused without naming the key)."""
    import os
    import tempfile

    from click.testing import CliRunner

    from vom_mj.cli import main

    with tempfile.TemporaryDirectory(prefix="vom-bad-") as tmp:
        folder = Path(tmp)
        args = write_case(case, folder)
        old = os.getcwd()
        os.chdir(folder)
        try:
            res = CliRunner().invoke(main, args)
        finally:
            os.chdir(old)
        left = sorted(p.name for p in folder.iterdir() if p.name not in case.files)
    out = res.output
    if res.exception is not None and not isinstance(res.exception, SystemExit):
        return "traceback", f"{type(res.exception).__name__}: {res.exception}"
    if "Traceback" in out or "internal error" in out:
        return "traceback", out
    if res.exit_code == 0:
        return "accepted", out[-300:]
    if left:
        return "left", f"left {left}; {out[-300:]}"
    if case.key.lower() not in out.lower():
        return "unnamed", out[-400:]
    return "clear", out


def write_case(case: Case, folder: Path) -> list[str]:
    """Write the case's files into folder; its full CLI arguments (outputs inside folder)."""
    for name, text in case.files.items():
        (folder / name).write_text(text)
    args = [str(folder / a) if a in case.files else a for a in case.args]
    if args[0] == "run":
        args += ["--no-video", "--out", str(folder / "out")]
    else:
        args += ["--out", str(folder / "out" / "table.csv")]
    return args
