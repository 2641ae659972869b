"""The NBDL sled's restraint fitted to the 8 g volunteers (issue 12, item 7): a small, seeded,
bounded search over values of the vehicle file vom_mj/occupant/data/vehicle-nbdl-sled.toml
(webbing stiffness and slack of the shoulder straps and of the lap belt with the pelvic strap,
the shoulder straps' anchor height, the seat back's stiffness, the seat pan's friction), then
the fitted copy vehicle-nbdl-sled-fitted.toml with a header saying how it was made.

The calibration machinery of vom_mj.validate.calibrate varies occupant parameters through
scenario `--set` items; a vehicle file's values are not scenario keys, so each evaluation here
writes the varied vehicle file to a temporary folder and runs the 8 g case's scenario
(nbdl_sled.CASES) with `excitation.vehicle` set to it. The objective (0 is perfect) is
sum over the T1 channels of (1 - R) + HEAD_WEIGHT x (1 - R of the head rotation), R the
ISO/TS 18571 rating on nbdl.INTERVAL; a run that fails scores PENALTY. The search is scipy's
differential evolution (seeded, the shipped values as one member of the first population, no
polishing), its budget (popsize x parameters x (maxiter + 1) evaluations) fixed in `fit`.
`fit` also varies occupant parameters (Parameter.key: the scenario's `--set` items, e.g.
joint[1].elastic_bending_k) beside the vehicle values: vom_mj.validate.sled_brace fits the
braced torso's elastic joints with the restraint that way.

Run: python -m vom_mj.validate.sled_fit [--out FILE] (about 3 s an evaluation on one core).
"""

from __future__ import annotations

import argparse
import math
import tempfile
import time
import tomllib
from dataclasses import dataclass
from pathlib import Path

from . import nbdl_sled

DATA = Path(__file__).resolve().parents[1] / "occupant" / "data"
BASE = DATA / "vehicle-nbdl-sled.toml"
FITTED = DATA / "vehicle-nbdl-sled-fitted.toml"
HEAD_WEIGHT = 0.5
PENALTY = 10.0
SHOULDER, LAP = (0, 1), (2, 3)     # belt indices in the vehicle file
# The occupant this fit is for: the thesis's torso (no elastic law at its joints) with the
# neck fitted to NBDL; the scenarios' own occupant is the braced one (sled_brace).
UNBRACED = ('occupant="nbdl"',)


@dataclass(frozen=True)
class Parameter:
    """A fitted value: name, unit, bounds and scale and why it is fitted. `key` empty: a value
    of the vehicle file (one of PARAMETERS, by name); else an occupant parameter (a dotted key
    of the occupant file, e.g. joint[1].elastic_bending_k) set through the scenario's `--set`
    items as the one-entry list ["<value> <unit>"]."""

    name: str
    unit: str
    low: float
    high: float
    log: bool
    why: str
    key: str = ""

    def to_x(self, v: float) -> float:
        return math.log(v) if self.log else v

    def from_x(self, x: float) -> float:
        return math.exp(x) if self.log else x

    def bounds(self) -> tuple[float, float]:
        return self.to_x(self.low), self.to_x(self.high)


PARAMETERS = (
    Parameter("shoulder.stiffness", "lbf", 300.0, 60000.0, True,
              "webbing EA of the shoulder straps' runs: with the torso's compression under "
              "them, how far T1 goes forward"),
    Parameter("shoulder.slack", "in", 0.0, 4.0, False,
              "how loosely the harness was drawn at the shoulders: when T1 is caught"),
    Parameter("shoulder.anchor_z", "in", -26.0, -14.0, False,
              "height of the shoulder straps' rear anchors (the shoulder point is at -19.7 in): "
              "the straps' pull up or down on T1"),
    Parameter("lap.stiffness", "lbf", 2000.0, 60000.0, True,
              "webbing EA of the lap belt and the pelvic strap: the pelvis's travel, the "
              "base the torso rotates on"),
    Parameter("lap.slack", "in", 0.0, 2.0, False, "lap belt and pelvic strap slack"),
    Parameter("seat_back.stiffness", "lbf/in", 50.0, 3000.0, True,
              "the seat back's linear stiffness: the torso's rebound"),
    Parameter("seat_pan.friction", "", 0.1, 1.0, False,
              "the seat pan's friction on the pelvis: the pelvis's forward slide"),
)


def start_values(doc: dict) -> list[float]:
    """The vehicle file's own values of PARAMETERS (its units)."""
    def num(text):
        return float(str(text).split()[0])
    b, s = doc["belt"], doc["surface"]
    return [num(b[SHOULDER[0]]["stiffness"]), num(b[SHOULDER[0]]["slack"]),
            num(b[SHOULDER[0]]["path"][0][3]), num(b[LAP[0]]["stiffness"]),
            num(b[LAP[0]]["slack"]), num(s[1]["stiffness"][0]), float(s[0]["friction"])]


def vehicle_doc(base: dict, values) -> dict:
    """The vehicle file `base` (parsed) with PARAMETERS set to `values` (their units)."""
    import copy

    doc = copy.deepcopy(base)
    ea, slack, anchor_z, lap_ea, lap_slack, back_k, mu = (float(v) for v in values)
    for k in SHOULDER:
        belt = doc["belt"][k]
        belt["stiffness"], belt["slack"] = f"{ea:.6g} lbf", f"{slack:.6g} in"
        for j in (0, len(belt["path"]) - 1):
            belt["path"][j][3] = f"{anchor_z:.6g} in"
    for k in LAP:
        doc["belt"][k]["stiffness"] = f"{lap_ea:.6g} lbf"
        doc["belt"][k]["slack"] = f"{lap_slack:.6g} in"
    doc["surface"][1]["stiffness"] = [f"{back_k:.6g} lbf/in"]
    doc["surface"][0]["friction"] = round(mu, 6)
    return doc


# ---------------------------------------------------------------------------------------------
# A vehicle file's text

def _value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {v!r} as a TOML value")


def toml_text(doc: dict, header: str = "") -> str:
    """A vehicle file's text from its parsed form (top-level values, [seat], [[surface]],
    [[belt]]: the shapes vom_mj.occupant.vehicle reads); `header` lines become comments."""
    lines = [f"# {h}".rstrip() for h in header.splitlines()] if header else []
    tables = {k: v for k, v in doc.items() if isinstance(v, (dict, list)) and k in
              ("seat", "surface", "belt")}
    lines += [f"{k} = {_value(v)}" for k, v in doc.items() if k not in tables]
    for key, value in tables.items():
        for item in (value if isinstance(value, list) else [value]):
            lines += ["", f"[[{key}]]" if isinstance(value, list) else f"[{key}]"]
            lines += [f"{k} = {_value(v)}" for k, v in item.items()]
    return "\n".join(lines) + "\n"


# ---------------------------------------------------------------------------------------------
# The objective and the search

def objective_terms(results) -> dict[str, float]:
    """The objective's terms from one case's results (nbdl_sled.compare)."""
    by = {r.channel.name: r for r in results}
    out = {f"rating.{n}": 1.0 - by[n].rating.overall for n in nbdl_sled.T1_NAMES}
    out["rating.head_rotation"] = HEAD_WEIGHT * (1.0 - by["head_rotation"].rating.overall)
    return out


def occupant_sets(parameters, values) -> list[str]:
    """The `--set` items of the occupant parameters among `parameters` (key non-empty) at
    `values` (their units)."""
    return [f"{p.key}=[{_value(f'{float(v):.6g} {p.unit}')}]"
            for p, v in zip(parameters, values) if p.key]


def vehicle_values(parameters, values, start) -> list[float]:
    """The full PARAMETERS vector: `start` (the vehicle file's own values) with the vehicle
    parameters among `parameters` (key empty, matched by name) set to `values`."""
    out = list(start)
    names = [p.name for p in PARAMETERS]
    for p, v in zip(parameters, values):
        if not p.key:
            out[names.index(p.name)] = float(v)
    return out


def evaluate(base: dict, values, folder: Path, case: str = "8g", sets=()):
    """(objective, results) of one case run with the vehicle `base` at `values` (the full
    PARAMETERS vector) and the scenario `sets` (occupant parameters: occupant_sets);
    (PENALTY, error text) when the run fails."""
    from ..crash.scenario import ScenarioError
    from ..sim.simulate import SimulationDiverged

    path = folder / "vehicle-fit.toml"
    path.write_text(toml_text(vehicle_doc(base, values)), encoding="utf-8")
    try:
        res = nbdl_sled.case_results(case, [f"excitation.vehicle={_value(str(path))}",
                                            *sets])
    except (ScenarioError, ValueError, SimulationDiverged) as exc:
        return PENALTY, f"{case}: {exc}"
    value = sum(objective_terms(res).values())
    return (value if math.isfinite(value) else PENALTY), res


def fit(base_path: Path = BASE, popsize: int = 3, maxiter: int = 8, seed: int = 1971,
        echo=print, parameters=PARAMETERS, start=None, sets=UNBRACED) -> dict:
    """Differential evolution over `parameters` (vehicle values and occupant parameters:
    Parameter.key) on the 8 g case, the other vehicle values at the base file's; `start`:
    the parameters' start values (default: the vehicle file's own, for vehicle parameters
    only); `sets`: scenario items in every run. The best values, the objective at the start
    and at the end, the evaluation count and the wall time."""
    from scipy.optimize import differential_evolution

    base = tomllib.loads(base_path.read_text(encoding="utf-8"))
    own = start_values(base)
    if start is None:
        names = [p.name for p in PARAMETERS]
        start = [own[names.index(p.name)] for p in parameters]
    count = [0]
    t0 = time.time()
    with tempfile.TemporaryDirectory(prefix="vom-sled-fit-") as tmp:
        folder = Path(tmp)

        def f(x):
            values = [p.from_x(v) for p, v in zip(parameters, x)]
            value, _ = evaluate(base, vehicle_values(parameters, values, own), folder,
                                sets=[*sets, *occupant_sets(parameters, values)])
            count[0] += 1
            if count[0] % 10 == 0:
                echo(f"  {count[0]} evaluations, {time.time() - t0:.0f} s: {value:.4f}")
            return value

        # inside the bounds by a hair: scipy refuses an x0 on a bound after its rescaling
        x0 = [min(max(p.to_x(min(max(v, p.low), p.high)), lo + 1e-9 * (hi - lo)),
                  hi - 1e-9 * (hi - lo))
              for p, v, (lo, hi) in zip(parameters, start, (q.bounds() for q in parameters))]
        start_value = f(x0)
        res = differential_evolution(f, [p.bounds() for p in parameters], seed=seed,
                                     popsize=popsize, maxiter=maxiter, polish=False, x0=x0,
                                     tol=1e-3, init="latinhypercube")
        best = [p.from_x(v) for p, v in zip(parameters, res.x)]
    return {"values": best, "start": list(start), "start_objective": start_value,
            "objective": float(res.fun), "evaluations": count[0],
            "wall_s": time.time() - t0, "popsize": popsize, "maxiter": maxiter, "seed": seed}


def rating_lines(results) -> list[str]:
    return [f"  {r.channel.name:13s} R {r.rating.overall:.3f} (Z {r.rating.corridor:.2f} E_P "
            f"{r.rating.phase:.2f} E_M {r.rating.magnitude:.2f} E_S {r.rating.slope:.2f})  "
            f"peak {r.model_peak.value:.4g} vs {r.mean_peak.value:.4g} {r.channel.unit}"
            for r in results]


def header(outcome: dict, before, after, predicted) -> str:
    """The fitted file's header: how it was made, the values with bounds and start, the
    ratings before and after (8 g) and the 12 g prediction."""
    lines = [
        "vom-mj: the NBDL sled's restraint fitted to the 8 g volunteers (issue 12, item 7)",
        "",
        "Made by: python -m vom_mj.validate.sled_fit (vom_mj/validate/sled_fit.py) from",
        "vehicle-nbdl-sled.toml (layout, geometry and what is simplified: its header).",
        "Data fitted: NBDL 8 g frontal volunteers, the mean of 10 subjects",
        "(vom_mj/validate/data/nbdl-8g-frontal-mean.csv), scenario nbdl-8g-sled (the sled pulse",
        "alone). The 12 g case was never used in the fit.",
        (f"Objective (0 perfect): sum over T1 x, T1 z, T1 rotation of (1 - R) + {HEAD_WEIGHT:g} x "
        "(1 - R of the head rotation), R the ISO/TS 18571 rating on data time 50-250 ms."),
        (f"Search: scipy.optimize.differential_evolution, seed {outcome['seed']}, popsize "
        f"{outcome['popsize']}, maxiter {outcome['maxiter']}, no polish; "
        f"{outcome['evaluations']} evaluations, {outcome['wall_s']:.0f} s wall on one core."),
        (f"Objective: at the shipped values {outcome['start_objective']:.4f}, fitted "
        f"{outcome['objective']:.4f}."),
        "",
        "Fitted values (start: vehicle-nbdl-sled.toml):",
    ]
    for p, v, s in zip(PARAMETERS, outcome["values"], outcome["start"]):
        unit = f" {p.unit}" if p.unit else ""
        lines.append(f"  {p.name} = {v:.6g}{unit} (start {s:.6g}, bounds {p.low:g} to "
                     f"{p.high:g}{', log scale' if p.log else ''}): {p.why}")
    for title, res in (("8g with the shipped values", before), ("8g fitted", after),
                       ("12g predicted (not fitted)", predicted)):
        if res:
            lines += ["", f"{title}:"] + rating_lines(res)
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=FITTED, help="the fitted vehicle file")
    ap.add_argument("--popsize", type=int, default=3)
    ap.add_argument("--maxiter", type=int, default=8)
    args = ap.parse_args(argv)
    outcome = fit(popsize=args.popsize, maxiter=args.maxiter)
    base = tomllib.loads(BASE.read_text(encoding="utf-8"))
    with tempfile.TemporaryDirectory(prefix="vom-sled-fit-") as tmp:
        _, before = evaluate(base, outcome["start"], Path(tmp), sets=UNBRACED)
        _, after = evaluate(base, outcome["values"], Path(tmp), sets=UNBRACED)
        _, predicted = evaluate(base, outcome["values"], Path(tmp), case="12g", sets=UNBRACED)
    doc = vehicle_doc(base, outcome["values"])
    doc["name"] = base["name"] + " (restraint fitted to NBDL 8 g)"
    text = toml_text(doc, header(outcome, *(r if isinstance(r, list) else None
                                            for r in (before, after, predicted))))
    args.out.write_text(text, encoding="utf-8")
    print(f"wrote {args.out}: objective {outcome['start_objective']:.4f} -> "
          f"{outcome['objective']:.4f} in {outcome['evaluations']} evaluations, "
          f"{outcome['wall_s']:.0f} s")
    for v, p in zip(outcome["values"], PARAMETERS):
        print(f"  {p.name} = {v:.6g} {p.unit}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
