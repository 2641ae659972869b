"""The braced torso on the NBDL sled (issue 12, item 7): elastic bending laws at torso joints 1
and 2 (a volunteer's postural tone; the thesis's §8.1 occupant has none) fitted with a few
restraint values to the 8 g volunteers, by vom_mj.validate.sled_fit's search, into
occupant-50th-male-nbdl-braced.toml and vehicle-nbdl-sled-braced.toml, each with a header
saying how it was made. The 12 g case is never used.

The elastic laws' references are the posture at t = 0 (vom_mj.laws.reference.References: the
seated posture before settling), so an elastic torso joint holds the seated posture. The
restraint values varied are fewer than sled_fit's and bounded to what a tight harness has
(webbing slack 0 to 1 in); the others stay at the shipped estimates (vehicle-nbdl-sled.toml).

Why the occupant file is flat, not `base = "occupant-50th-male-nbdl.toml"`: a derived occupant
file appends its [[joint]] blocks to its base's (vom_mj.occupant.files.read_occupant), it cannot
change a base's joint; so the braced file is the nbdl file's merged content with the torso
joints' elastic keys added (tests/test_nbdl_sled.py checks that nothing else differs).

Run: python -m vom_mj.validate.sled_brace (about 2-3 s an evaluation on one core).
"""

from __future__ import annotations

import argparse
import copy
import tempfile
import tomllib
from pathlib import Path

from . import nbdl_sled, sled_fit
from .sled_fit import Parameter

DATA = sled_fit.DATA
NBDL = DATA / "occupant-50th-male-nbdl.toml"
OCCUPANT = DATA / "occupant-50th-male-nbdl-braced.toml"
VEHICLE = DATA / "vehicle-nbdl-sled-braced.toml"
POPSIZE, MAXITER = 3, 9

PARAMETERS = (
    Parameter("joint1.k", "ft*lbf/deg", 0.3, 60.0, True,
              "chest-midsection bending stiffness (postural tone of the thoracic and upper "
              "lumbar spine): how far the chest bends over the lap belt",
              "joint[1].elastic_bending_k"),
    Parameter("joint2.k", "ft*lbf/deg", 0.3, 60.0, True,
              "midsection-pelvis bending stiffness (lumbar spine): the torso's bending above "
              "the pelvis", "joint[2].elastic_bending_k"),
    Parameter("joint1.c", "ft*lbf*s/deg", 0.001, 1.0, True,
              "chest-midsection bending damping", "joint[1].elastic_bending_c"),
    Parameter("joint2.c", "ft*lbf*s/deg", 0.001, 1.0, True,
              "midsection-pelvis bending damping", "joint[2].elastic_bending_c"),
    Parameter("shoulder.stiffness", "lbf", 1000.0, 60000.0, True,
              "webbing EA of the shoulder straps' runs (with the chest's compression under "
              "them)"),
    Parameter("shoulder.slack", "in", 0.0, 1.0, False,
              "shoulder strap slack: a tight harness"),
    Parameter("shoulder.anchor_z", "in", -26.0, -14.0, False,
              "height of the shoulder straps' rear anchors (the shoulder point is at -19.7 in)"),
    Parameter("lap.slack", "in", 0.0, 1.0, False,
              "lap belt and pelvic strap slack: a tight harness"),
)
# Start: no torso elastic law (the bounds' low ends), the shipped restraint estimates.
START = (0.3, 0.3, 0.001, 0.001, None, None, None, None)


def start_values(base: dict) -> list[float]:
    own = dict(zip((p.name for p in sled_fit.PARAMETERS), sled_fit.start_values(base)))
    return [own[p.name] if s is None else s for p, s in zip(PARAMETERS, START)]


def occupant_doc(values) -> dict:
    """The nbdl occupant (its base chain merged) with the elastic keys of PARAMETERS set."""
    from ..occupant import files

    doc, _ = files.read_occupant(NBDL)
    doc = copy.deepcopy(doc)
    for p, v in zip(PARAMETERS, values):
        if p.key:
            j = int(p.key.split("[")[1].split("]")[0]) - 1
            doc["joint"][j][p.key.split(".")[1]] = [f"{float(v):.6g} {p.unit}"]
    return doc


def _inline(v) -> str:
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {_inline(x)}" for k, x in v.items()) + " }"
    return sled_fit._value(v)


def occupant_text(doc: dict, header: str) -> str:
    """An occupant file's text from its parsed form (top-level values, [head], [[element]],
    [[joint]], [neck.<block>]); `header` lines become comments."""
    lines = [f"# {h}".rstrip() for h in header.splitlines()]
    lines += [f"{k} = {_inline(v)}" for k, v in doc.items() if not isinstance(v, (dict, list))]
    for key, value in doc.items():
        if isinstance(value, list):
            for i, item in enumerate(value, 1):
                lines += ["", f"[[{key}]]   # {key} {i}"]
                lines += [f"{k} = {_inline(x)}" for k, x in item.items()]
        elif isinstance(value, dict):
            subs = {k: x for k, x in value.items() if isinstance(x, dict) and key == "neck"}
            plain = {k: x for k, x in value.items() if k not in subs}
            if plain:
                lines += ["", f"[{key}]"] + [f"{k} = {_inline(x)}" for k, x in plain.items()]
            for name, block in subs.items():
                lines += ["", f"[{key}.{name}]"]
                lines += [f"{k} = {_inline(x)}" for k, x in block.items()]
    return "\n".join(lines) + "\n"


def _run_all(base: dict, values, folder: Path):
    """8 g and 12 g results at `values` (lists of ChannelResult, or the error text)."""
    veh = sled_fit.vehicle_values(PARAMETERS, values, sled_fit.start_values(base))
    sets = [*sled_fit.UNBRACED, *sled_fit.occupant_sets(PARAMETERS, values)]
    return [sled_fit.evaluate(base, veh, folder, case, sets)[1] for case in ("8g", "12g")]


def header(outcome: dict, kind: str, before, after, predicted) -> str:
    """The header of the braced occupant file (kind "occupant") or vehicle file ("vehicle")."""
    what = ("the NBDL occupant with a braced torso: elastic bending laws at torso joints 1 and 2"
            if kind == "occupant" else "the NBDL sled's restraint fitted with the braced torso")
    lines = [
        f"vom-mj: {what}, fitted to the 8 g volunteers (issue 12, item 7)",
        "",
        "Made by: python -m vom_mj.validate.sled_brace (vom_mj/validate/sled_brace.py, the search",
        "of sled_fit.py), together with " + ("vehicle-nbdl-sled-braced.toml (the restraint)."
                                            if kind == "occupant" else
                                            "occupant-50th-male-nbdl-braced.toml (the torso)."),
    ]
    if kind == "occupant":
        lines += [
            "Content: occupant-50th-male-nbdl.toml (the neck fitted to the forced-T1 8 g case; its",
            "base occupant-50th-male.toml) merged into one file, and elastic_bending_k and",
            "elastic_bending_c added at both torso joints; nothing else differs. Not written as",
            "`base = ...`: a derived occupant file appends [[joint]] blocks to its base's, it",
            "cannot change them. The elastic references are the posture at t = 0 (the seated",
            "posture), so the elastic joints hold the seated posture.",
        ]
    else:
        lines += [
            "Base: vehicle-nbdl-sled.toml (layout, geometry and what is simplified: its header);",
            "only the values below are changed (lap belt EA, seat back and seat pan: the estimates).",
        ]
    lines += [
        "Data fitted: NBDL 8 g frontal volunteers, the mean of 10 subjects",
        "(vom_mj/validate/data/nbdl-8g-frontal-mean.csv), scenario nbdl-8g-sled (the sled pulse",
        "alone). The 12 g case was never used in the fit.",
        (f"Objective (0 perfect): sum over T1 x, T1 z, T1 rotation of (1 - R) + "
         f"{sled_fit.HEAD_WEIGHT:g} x (1 - R of the head rotation), R the ISO/TS 18571 rating "
         "on data time 50-250 ms."),
        (f"Search: scipy.optimize.differential_evolution, seed {outcome['seed']}, popsize "
         f"{outcome['popsize']}, maxiter {outcome['maxiter']}, no polish; "
         f"{outcome['evaluations']} evaluations, {outcome['wall_s']:.0f} s wall on one core."),
        (f"Objective: at the start (no torso elastic law, restraint estimates) "
         f"{outcome['start_objective']:.4f}, fitted {outcome['objective']:.4f}."),
        "",
        "Fitted values (torso joints, then restraint):",
    ]
    for p, v, s in zip(PARAMETERS, outcome["values"], outcome["start"]):
        unit = f" {p.unit}" if p.unit else ""
        lines.append(f"  {p.key or p.name} = {v:.6g}{unit} (start {s:.6g}, bounds {p.low:g} "
                     f"to {p.high:g}{', log scale' if p.log else ''}): {p.why}")
    lines += ["", "Plausibility:"] + plausibility(outcome["values"])
    for title, res in (("8g at the start values", before), ("8g fitted", after),
                       ("12g predicted (not fitted)", predicted)):
        if isinstance(res, list):
            lines += ["", f"{title}:"] + sled_fit.rating_lines(res)
    return "\n".join(lines)


def plausibility(values) -> list[str]:
    """What the fitted values compare with (numbers of this model; no literature values)."""
    v = dict(zip((p.name for p in PARAMETERS), values))
    g = 32.174
    # the gravity moment's destabilising stiffness of what sits above each joint, upright:
    # m g h per radian (h: mass centre above the joint), in ft*lbf/deg
    upper1 = (1.383 * (11.33 / 2) + 0.490 * (11.33 + 4 + 6)) / 12.0   # slug*ft above joint 1
    upper2 = upper1 + 0.630 * (5.17 / 2 + 11.33) / 12.0
    crit1, crit2 = (u * g / 57.2958 for u in (upper1, upper2))
    out = [
        (f"  joint 1 k {v['joint1.k']:.3g} ft*lbf/deg ({v['joint1.k'] * 1.35582:.3g} N*m/deg), "
         f"joint 2 k {v['joint2.k']:.3g} ({v['joint2.k'] * 1.35582:.3g} N*m/deg): against the "
         f"gravity moment's destabilising stiffness of the body above each joint (m g h, about "
         f"{crit1:.2g} and {crit2:.2g} ft*lbf/deg), the torso stops' 333 ft*lbf/deg and the "
         "fitted neck's N-T elastic 1.41 ft*lbf/deg."),
    ]
    for j in ("1", "2"):
        tau = v[f"joint{j}.c"] / v[f"joint{j}.k"]
        out.append(f"  joint {j}: damping time c / k = {tau * 1e3:.3g} ms.")
    weak = [j for j, crit in (("1", crit1), ("2", crit2)) if v[f"joint{j}.k"] < crit]
    if weak:
        out.append(f"  Verdict: joint{'s' if len(weak) > 1 else ''} {' and '.join(weak)} below that gravity stiffness: not a "
                   "brace that holds the seated posture by itself (the fit did not use the "
                   "brace).")
    if v["shoulder.stiffness"] < 5000.0:
        out.append(f"  Verdict: the shoulder webbing's EA is {22000.0 / v['shoulder.stiffness']:.0f} "
                   "times softer than the webbing estimate (22000 lbf): it stands for the "
                   "chest's give under the straps as well, or for what the strap model lacks.")
    out.append(f"  webbing slack {v['shoulder.slack']:.3g} in (shoulders), {v['lap.slack']:.3g} "
               f"in (lap, pelvic strap): within a tight harness's 0-1 in; shoulder EA "
               f"{v['shoulder.stiffness']:.4g} lbf against the estimate 22000 lbf; anchors at "
               f"{v['shoulder.anchor_z']:.3g} in (the shoulder point -19.7 in).")
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--popsize", type=int, default=POPSIZE)
    ap.add_argument("--maxiter", type=int, default=MAXITER)
    ap.add_argument("--occupant", type=Path, default=OCCUPANT)
    ap.add_argument("--vehicle", type=Path, default=VEHICLE)
    args = ap.parse_args(argv)
    base = tomllib.loads(sled_fit.BASE.read_text(encoding="utf-8"))
    start = start_values(base)
    # the nbdl occupant with the elastic laws set: never the scenarios' own (this fit's output)
    outcome = sled_fit.fit(popsize=args.popsize, maxiter=args.maxiter, parameters=PARAMETERS,
                           start=start, sets=sled_fit.UNBRACED)
    with tempfile.TemporaryDirectory(prefix="vom-sled-brace-") as tmp:
        before = _run_all(base, start, Path(tmp))[0]
        after, predicted = _run_all(base, outcome["values"], Path(tmp))
    veh = sled_fit.vehicle_doc(base, sled_fit.vehicle_values(
        PARAMETERS, outcome["values"], sled_fit.start_values(base)))
    veh["name"] = base["name"] + " (restraint fitted to NBDL 8 g with the braced torso)"
    args.vehicle.write_text(sled_fit.toml_text(veh, header(outcome, "vehicle", before, after,
                                                           predicted)), encoding="utf-8")
    args.occupant.write_text(occupant_text(occupant_doc(outcome["values"]), header(
        outcome, "occupant", before, after, predicted)), encoding="utf-8")
    print(f"wrote {args.occupant} and {args.vehicle}: objective "
          f"{outcome['start_objective']:.4f} -> {outcome['objective']:.4f} in "
          f"{outcome['evaluations']} evaluations, {outcome['wall_s']:.0f} s")
    for v, p in zip(outcome["values"], PARAMETERS):
        print(f"  {p.key or p.name} = {v:.6g} {p.unit}")
    for case, res in (("8g", after), ("12g", predicted)):
        if isinstance(res, list):
            print(case, " ".join(f"{r.channel.name} {r.rating.overall:.3f}" for r in res
                                 if r.channel.name in nbdl_sled.T1_NAMES))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
