#!/usr/bin/env python
"""Generate docs/thesis-comparison.md: every number the thesis reports for its crash exercises
(SPEC §9) beside this project's, for VOM and for the comparison model.

    .venv/bin/python scripts/thesis_comparison.py [--doc docs/thesis-comparison.md] [--out DIR]

It runs the six built-in scenarios (and a few surrogate-sensitivity and step-halving runs) and
the pulse-driven ones (frontal-pulse, side-pulse, oblique-pulse: the seated occupant in a
vehicle, nothing of it forced), measures the same quantities the thesis reports, from every
integration step, and writes the tables with a note on each row: where the surrogate excitation (the thesis's HSRI 3-D inputs
survive only as figures) explains a difference, the note says so. With --out the six runs are
also written in full (plots, CSV, summary) under DIR/<scenario>.
"""

from __future__ import annotations

import argparse
import math
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from vom_mj.crash import scenario as S
from vom_mj.occupant.units import ureg
from vom_mj.report import record, tables

IN = 0.0254
FT_LB = ureg.Quantity(1, "ft*lbf").to("N*m").magnitude
ROOT = Path(__file__).resolve().parents[1]


@dataclass
class Run:
    name: str
    sets: tuple
    rec: record.Record
    summ: dict
    wall: float

    def col(self, key: str) -> np.ndarray:
        cols = self.rec.ccols if key.startswith("cmp_") else self.rec.cols
        if key.startswith("cmp_") and key not in cols:   # no comparison model (pulse-driven)
            return np.full(self.t.size, np.nan)
        return np.asarray(cols[key])

    @property
    def t(self) -> np.ndarray:
        return np.asarray(self.rec.cols["t_s"])

    def at(self, key: str, t: float) -> float:
        return float(np.interp(t, self.t, self.col(key)))

    def contacts(self, joint: str, model: str = "vom") -> list[dict]:
        return [c for c in self.summ[model]["stop_contacts"] if c["joint"] == joint]


def simulate(name: str, sets=(), out: Path | None = None) -> Run:
    start = time.perf_counter()
    scn = S.load(name, ["video=false", *sets])
    if out is not None:
        S.run(scn, out / name, video=False, progress=False)
    prep = S.prepare(scn)
    traj, ctraj = S.simulate(prep, progress=False)
    rec = record.Record.of(prep, traj, ctraj)
    rec.cols = tables.vom_columns(rec)
    rec.ccols = tables.comparison_columns(rec)
    summ = tables.summary(rec, rec.cols, rec.ccols)
    return Run(name, tuple(sets), rec, summ, time.perf_counter() - start)


# ---------------------------------------------------------------------------------------------
# Measurements

def first_crossing(t, v, level):
    """First time v reaches `level` (from above for negative levels), or None."""
    hit = np.flatnonzero(v <= level) if level < 0 else np.flatnonzero(v >= level)
    return float(t[hit[0]]) if hit.size else None


def longest_above(t, v, level):
    above = np.abs(v) > level
    best, k = 0.0, 0
    while k < len(above):
        if above[k]:
            s = k
            while k + 1 < len(above) and above[k + 1]:
                k += 1
            best = max(best, t[k] - t[s])
        k += 1
    return best


def extrema_at_contacts(run: Run, key: str, window=0.003, after=0.02):
    """(extrema of `key` after `after` s that fall within `window` of an N-T or N-H stop
    contact, all extrema)."""
    t, v = run.t, run.col(key)
    dv = np.diff(v)
    idx = np.flatnonzero(np.sign(dv[1:]) != np.sign(dv[:-1])) + 1
    idx = [i for i in idx if t[i] > after and abs(dv[i - 1]) + abs(dv[i]) > 0]
    spans = [(c["start_s"] - window, c["end_s"] + window) for c in run.contacts("nt")
             + run.contacts("nh")]
    hits = sum(any(a <= t[i] <= b for a, b in spans) for i in idx)
    return hits, len(idx)


def mean_peak(contacts) -> float | None:
    peaks = [c["peak_moment_Nm"] for c in contacts]
    return float(np.mean(peaks)) / FT_LB if peaks else None


def fmt(v, spec=".3g", unit=""):
    if v is None:
        return "none"
    if isinstance(v, str):
        return v
    return f"{v:{spec}}{unit}"


def ms(t):
    return "-" if t is None else f"{t * 1e3:.0f} ms"


# ---------------------------------------------------------------------------------------------
# The document

def rows_frontal(r: Run) -> list[tuple]:
    t = r.t
    ext = r.col("neck_extension_m") / IN
    early = t <= 0.0101
    k0 = int(np.argmin(ext[early]))
    neck = r.summ["vom"]["neck_length"]
    chest, head = r.col("element1_pitch_deg"), r.col("head_pitch_deg")
    t_rebound = float(t[np.argmin(chest)])
    t_head = float(t[np.argmin(head)])
    vh20 = first_crossing(t, head, -20.0)
    ch20 = first_crossing(t, r.col("cmp_head_pitch_deg"), -20.0)
    rows = [
        ("neck compression within 10 ms", "0.28 in", (f"{-ext[early][k0]:.2f} in at "
         f"{t[early][k0] * 1e3:.1f} ms"), "n/a (no neck stretch)",
         ("set by the initial conditions (10.1.15-16) and the impact rate, not by the surrogate "
         "history: the thesis's mechanism (the torso passing under the head) is reproduced")),
        ("largest neck extension", "1.25 in at ~160 ms",
         f"{neck['max_extension_in']:.2f} in at {neck['t_max_extension_s'] * 1e3:.0f} ms",
         "n/a", ("timing follows the surrogate's rebound (largest forward pitch at 120 ms, "
         "chosen); the magnitude depends on how hard the torso rebounds, see the sensitivity "
         "rows below")),
        ("largest neck compression", "0.54 in at 195 ms",
         f"{neck['max_compression_in']:.2f} in at {neck['t_max_compression_s'] * 1e3:.0f} ms",
         "n/a", "as above"),
        ("head rotation lags the torso (translation first); VOM lags HSRI", "qualitative",
         f"head pitch reaches -20 deg at {ms(vh20)}", f"at {ms(ch20)}",
         "VOM's two-joint extensible neck delays the head against the one-joint model, as in "
         "the thesis" if (vh20 or 1) > (ch20 or 0) else "VOM's head does not lag here"),
        ("largest head angle after upper-torso rebound begins", "~30 ms later",
         (f"{(t_head - t_rebound) * 1e3:.0f} ms (chest pitch extreme at {t_rebound * 1e3:.0f} ms, "
         f"head at {t_head * 1e3:.0f} ms)"), "-",
         ("depends on the surrogate rebound; the head angle exceeds 90 deg here (Euler angles are "
         "reported continuously), far more than Bowman's run could have")),
    ]
    return rows


def section_frontal(r: Run, sens: list[Run], pulse: Run | None = None) -> list[str]:
    notes = r.rec.drive.notes
    out = _table(rows_frontal(r), pulse and rows_frontal(pulse))
    out.append("")
    out.append(f"Torso pitch rate after the comparison model's hip-stop impact (the thesis's "
               f"method, its HSRI value is not printed): {notes['rate0_rad_s']:.2f} rad/s; "
               f"surrogate peak pitch {math.degrees(notes['peak_pitch_rad']):.1f} deg at "
               f"{notes['peak_time_s'] * 1e3:.0f} ms.")
    out.append("")
    out.append("Sensitivity of the neck numbers to the surrogate (time of the largest forward "
               "pitch; zeta as in the scenario):")
    out.append("")
    out.append("| peak time | largest extension | largest compression | compression by 10 ms |")
    out.append("|---|---|---|---|")
    for s in [r] + sens:
        n = s.summ["vom"]["neck_length"]
        e = s.col("neck_extension_m") / IN
        pk = s.rec.drive.notes["peak_time_s"]
        out.append(f"| {pk * 1e3:.0f} ms | {n['max_extension_in']:.2f} in at "
                   f"{n['t_max_extension_s'] * 1e3:.0f} ms | {n['max_compression_in']:.2f} in "
                   f"at {n['t_max_compression_s'] * 1e3:.0f} ms | {-e[s.t <= 0.0101].min():.2f} in |")
    return out


def rows_side(r: Run) -> list[tuple]:
    nt = r.contacts("nt")
    first = nt[0] if nt else None
    cmp_first = r.summ["comparison"].get("stop_contacts", [])[:1]
    hits, total = extrema_at_contacts(r, "head_roll_deg")
    roll = r.col("head_roll_deg")
    rows = [
        ("first N-T stop contact", "~65 ms, toward the left",
         f"{ms(first['start_s'])}, {first['direction']} (Theta = {first['heading_deg']:.0f} deg)"
         if first else "none",
         f"first neck stop: {ms(cmp_first[0]['start_s'])}, {cmp_first[0]['law']} "
         f"{cmp_first[0]['direction']}" if cmp_first else "none",
         ("direction as the thesis; the time depends on the surrogate pulse (80 ms haversine, "
         "chosen) and on the missing HSRI torso yaw and pitch, see the sensitivity rows")),
        ("head roll peaks and valleys coincide with N-T / N-H stop contacts", "yes",
         f"{hits} of {total} extrema within 3 ms of a contact", "-",
         "reproduced qualitatively"),
        ("inertial head roll", "about -30 deg, roughly constant to 150 ms (translation first)",
         f"{roll.min():.0f} to {roll.max():.0f} deg", (f"{r.col('cmp_head_roll_deg').min():.0f} "
         f"to {r.col('cmp_head_roll_deg').max():.0f} deg"),
         ("the surrogate torso roll amplitude (-20 deg) was lowered from -35 deg to respect this "
         "statement (calibration, not evidence); the head still rolls further than the thesis "
         "says")),
        ("head yaw and pitch range", "+23 to -28 deg",
         (f"yaw {r.col('head_yaw_deg').min():.0f} to {r.col('head_yaw_deg').max():.0f}, pitch "
         f"{r.col('head_pitch_deg').min():.0f} to {r.col('head_pitch_deg').max():.0f} deg"),
         (f"yaw {r.col('cmp_head_yaw_deg').min():.0f} to {r.col('cmp_head_yaw_deg').max():.0f}, "
         f"pitch {r.col('cmp_head_pitch_deg').min():.0f} to "
         f"{r.col('cmp_head_pitch_deg').max():.0f} deg"),
         ("the surrogate holds torso yaw and pitch at 0 (HSRI's torso yawed and pitched between "
         "+20 and -35 deg), so head yaw and pitch cannot match")),
    ]
    return rows


def section_side(r: Run, sens: list[Run], pulse: Run | None = None) -> list[str]:
    out = _table(rows_side(r), pulse and rows_side(pulse))
    out += ["", "Sensitivity to the surrogate pulse length:", "",
            "| pulse | first N-T contact | N-T contacts | N-H contacts |", "|---|---|---|---|"]
    for s in [r] + sens:
        c = s.contacts("nt")
        out.append(f"| {s.rec.drive.notes['pulse_s'] * 1e3:.0f} ms | "
                   f"{ms(c[0]['start_s']) + ', ' + c[0]['direction'] if c else 'none'} | "
                   f"{len(c)} | {len(s.contacts('nh'))} |")
    return out


def _rms(a, b):
    return float(np.sqrt(np.mean((a - b) ** 2)))


def rows_no_elastic(r: Run, base: Run) -> list[tuple]:
    d = {ang: _rms(r.col(f"head_{ang}_deg"), base.col(f"head_{ang}_deg"))
         for ang in ("yaw", "pitch", "roll")}
    most = max(d, key=d.get)
    ht = r.contacts("ht")
    rows = [
        ("motion most changed by dropping elastic neck moments", "yaw",
         (f"{most} (rms change: yaw {d['yaw']:.1f}, pitch {d['pitch']:.1f}, roll "
         f"{d['roll']:.1f} deg)"), "n/a (no comparison in the thesis)",
         "as the thesis" if most == "yaw" else "differs; the surrogate torso does not yaw, so "
         "less yaw is excited in both runs"),
        ("H-T twist stop (60 deg) reached", "never",
         (f"{'yes, ' + str(len(ht)) + ' contact(s), first at ' + ms(ht[0]['start_s']) if ht else 'never'}"
         f" (largest |psi^h| {np.abs(r.col('ht_psi_deg')).max():.0f} deg)"), "-",
         "as the thesis" if not ht else "differs: without the elastic twist moment the head "
         "yaws freely under the surrogate; HSRI's torso yaw (absent here) changes this"),
    ]
    return rows


def section_no_elastic(r: Run, base: Run, pulse: tuple | None = None) -> list[str]:
    return _table(rows_no_elastic(r, base), pulse and rows_no_elastic(*pulse))


def rows_muscle(tensed: Run, relaxed: Run) -> list[tuple]:
    def accs(run):
        return {ang: np.abs(run.col(f"head_{ang}_acc_rad_s2")).max() for ang in ("yaw", "pitch", "roll")}

    def vels(run):
        return {ang: np.abs(run.col(f"head_{ang}_rate_rad_s")).max() for ang in ("yaw", "pitch", "roll")}

    def change(kind):
        t_, r_ = mean_peak(tensed.contacts(kind)), mean_peak(relaxed.contacts(kind))
        nt_, nr_ = len(tensed.contacts(kind)), len(relaxed.contacts(kind))
        if t_ is None or r_ is None:
            return "too few contacts to average"
        size = ("smaller when tensed, as in the thesis" if abs(t_) < abs(r_) else
                "not smaller when tensed, unlike the thesis")
        count = "fewer" if nt_ < nr_ else "not fewer"
        return (f"spikes {size}, and {count} ({nt_} vs {nr_}); all spikes are smaller than the "
                "thesis's: the surrogate torso motion (no yaw or pitch, -20 deg roll) is milder")

    ar, at_ = accs(relaxed), accs(tensed)
    vr, vt = vels(relaxed), vels(tensed)
    axis = max(ar, key=ar.get)
    k = int(np.argmax(np.abs(relaxed.col(f"head_{axis}_acc_rad_s2"))))
    lasting = max(longest_above(r.t, r.col(f"head_{a}_acc_rad_s2"), 1800.0)
                  for r in (tensed, relaxed) for a in ("yaw", "pitch", "roll"))
    rows = [
        ("average peak N-T stop moment, tensed vs relaxed", "-84 vs -262 ft lb",
         (f"{fmt(mean_peak(tensed.contacts('nt')), '.0f')} vs "
         f"{fmt(mean_peak(relaxed.contacts('nt')), '.0f')} ft lb "
         f"({len(tensed.contacts('nt'))} vs {len(relaxed.contacts('nt'))} contacts)"),
         "n/a (no muscles)", change("nt")),
        ("average peak N-H stop moment, tensed vs relaxed", "-281 vs -399 ft lb",
         (f"{fmt(mean_peak(tensed.contacts('nh')), '.0f')} vs "
         f"{fmt(mean_peak(relaxed.contacts('nh')), '.0f')} ft lb "
         f"({len(tensed.contacts('nh'))} vs {len(relaxed.contacts('nh'))} contacts)"),
         "n/a", change("nh")),
        ("largest head angular acceleration (Euler angles, relaxed)",
         "3.52e4 rad/s^2, roll, ~135 ms",
         (f"{ar[axis]:.3g} rad/s^2, {axis}, {relaxed.t[k] * 1e3:.0f} ms (tensed: "
         f"{max(at_.values()):.3g})"),
         f"{np.abs(relaxed.col('cmp_head_' + axis + '_acc_rad_s2')).max():.3g} rad/s^2 ({axis})",
         "same order of magnitude; the surrogate's milder torso motion gives smaller spikes"),
        ("relaxed / tensed largest yaw, pitch, roll acceleration", "113%, 283%, 154%",
         ", ".join(f"{100 * ar[a] / at_[a]:.0f}%" for a in ("yaw", "pitch", "roll")), "-",
         "tensing lowers every peak, as in the thesis" if all(ar[a] > at_[a] for a in ar)
         else "tensing does not lower every peak here"),
        ("longest time above 1800 rad/s^2", "no more than ~5 ms", f"{lasting * 1e3:.1f} ms", "-",
         ""),
        ("largest head angular velocity (Euler rates)", "below 36.4 rad/s",
         f"relaxed {max(vr.values()):.1f}, tensed {max(vt.values()):.1f} rad/s",
         f"{max(np.abs(relaxed.col('cmp_head_omega_rad_s'))):.1f} rad/s (|omega|)", ""),
        ("relaxed / tensed largest yaw, pitch, roll rate", "68%, 98%, 189%",
         ", ".join(f"{100 * vr[a] / vt[a]:.0f}%" for a in ("yaw", "pitch", "roll")), "-", ""),
    ]
    return rows


def section_muscle(tensed: Run, relaxed: Run, pulse: tuple | None = None) -> list[str]:
    return _table(rows_muscle(tensed, relaxed), pulse and rows_muscle(*pulse))


def rows_oblique_pelvis(r: Run) -> list[tuple]:
    twist = r.col("joint1_psi_deg") + r.col("joint2_psi_deg")
    k = int(np.argmax(np.abs(twist)))
    cmp_rel = r.col("cmp_head_rel_yaw_deg")
    hit = first_crossing(r.t, cmp_rel, -59.99)
    rows = [
        ("torso wind-up (twist over the torso, psi'_1 + psi'_2)", "about 40 deg at ~165 ms",
         f"{twist[k]:.0f} deg at {r.t[k] * 1e3:.0f} ms", "n/a (rigid torso)",
         "driven by the surrogate torso yaw (car yaw through a critically damped belt lag)"),
        ("relative head yaw at 200 ms", "about -36 deg",
         f"{r.at('head_rel_yaw_deg', 0.2):.1f} deg", f"{r.at('cmp_head_rel_yaw_deg', 0.2):.1f} deg",
         ("smaller: HSRI's torso yawed more than the surrogate by 150 ms (next row), and a "
         "larger torso yaw would wind up the torso and leave the head further behind")),
        ("HSRI-type neck yaw stop (60 deg) reached", "HSRI: at about 150 ms",
         "VOM's H-T stop: " + (ms(r.contacts("ht")[0]["start_s"]) if r.contacts("ht") else "not reached"),
         f"relative yaw reaches -60 deg at {ms(hit)}" if hit else
         f"not reached (largest {np.abs(cmp_rel).max():.0f} deg)",
         ("for HSRI's -60 deg by 150 ms its torso must have yawed 60 deg or more by then, more "
         "than the car itself (48.5 deg); a lagging surrogate cannot, so the comparison model "
         "reaches its stop later or not at all")),
        ("bending at the torso joints from the joint offsets", "present",
         (f"R1 up to {r.col('joint1_R_deg').max():.0f} deg, R2 up to "
         f"{r.col('joint2_R_deg').max():.0f} deg"), "n/a", "reproduced"),
    ]
    return rows


def section_oblique_pelvis(r: Run, pulse: Run | None = None) -> list[str]:
    return _table(rows_oblique_pelvis(r), pulse and rows_oblique_pelvis(pulse))


def rows_oblique_chest(r: Run) -> list[tuple]:
    nh = r.contacts("nh")
    big = min(nh, key=lambda c: c["peak_moment_Nm"]) if nh else None
    rel_roll = r.col("head_rel_roll_deg")
    k = int(np.argmax(np.abs(rel_roll)))
    cmp_rel = r.col("cmp_head_rel_yaw_deg")
    span = [np.ptp(r.col(f"head_{a}_m")) / IN for a in "xyz"]
    rows = [
        ("relative head yaw at 200 ms", "-53.2 deg (HSRI: -60 deg by 150 ms)",
         f"{r.at('head_rel_yaw_deg', 0.2):.1f} deg",
         (f"{r.at('cmp_head_rel_yaw_deg', 0.2):.1f} deg (at 150 ms: "
         f"{r.at('cmp_head_rel_yaw_deg', 0.15):.1f})"),
         ("VOM close to the thesis; the comparison model lags less than HSRI because the "
         "surrogate torso yaw lags the car (see §10.5)")),
        ("largest relative head roll", "above 30 deg near 165 ms",
         f"{rel_roll[k]:.1f} deg at {r.t[k] * 1e3:.0f} ms", f"{np.abs(r.col('cmp_head_rel_roll_deg')).max():.1f} deg",
         ("VOM smaller than the thesis (the surrogate torso yaws less than HSRI's, see §10.5); "
         "the comparison model's head sits on the yaw axis with no offsets, so pure yaw gives "
         "it no roll")),
        ("peak N-H stop moment", "-189.7 ft lb just after 165 ms, R' = 27.4 deg, Theta' = 125 deg",
         f"{big['peak_moment_Nm'] / FT_LB:.1f} ft lb at {big['t_peak_s'] * 1e3:.0f} ms, R' = "
         f"{big['angle_at_peak_deg']:.1f} deg, Theta' = {big['heading_at_peak_deg']:.0f} deg"
         if big else "no N-H contact",
         "-", "smaller and earlier; N-H contacts here: " + ", ".join(
             f"{c['start_s'] * 1e3:.0f} ms {c['direction']}" for c in nh) +
         " (thesis: 105 ms left, 132 ms left-front, ~165 ms back-right)"),
        ("N-T stop activity", "none", f"{len(r.contacts('nt'))} contact(s)" +
         (f", largest {min(c['peak_moment_Nm'] for c in r.contacts('nt')) / FT_LB:.0f} ft lb"
          if r.contacts("nt") else ""), "-", ""),
        ("head x, y, z motion", "under 0.5 in (HSRI: none)",
         f"x {span[0]:.2f}, y {span[1]:.2f}, z {span[2]:.2f} in",
         (f"x {np.ptp(r.col('cmp_head_x_m')) / IN:.2f}, y {np.ptp(r.col('cmp_head_y_m')) / IN:.2f}"
         f", z {np.ptp(r.col('cmp_head_z_m')) / IN:.2f} in"),
         ("VOM's head moves because of the offsets t_0, d and the neck; the comparison head, "
         "like HSRI's, sits on the yaw axis")),
    ]
    del cmp_rel
    return rows


def section_oblique_chest(r: Run, pulse: Run | None = None) -> list[str]:
    return _table(rows_oblique_chest(r), pulse and rows_oblique_chest(pulse))


def _table(rows, pulse_rows=None) -> list[str]:
    """The markdown table of a section's rows (thesis result, thesis, VOM, comparison, note);
    with pulse_rows (the same rows measured on the run driven by the pulse alone), its VOM
    cells as a column beside VOM's."""
    out = [("| thesis result | thesis | VOM (surrogate input) | VOM driven by the pulse alone "
            "| comparison model | note |"), "|---|---|---|---|---|---|"]
    for k, row in enumerate(rows):
        cells = list(row)
        cells.insert(3, pulse_rows[k][2] if pulse_rows else "-")
        out.append("| " + " | ".join(str(c).replace("|", "/") for c in cells) + " |")
    return out


def accuracy(base: Run, half: Run) -> list[str]:
    """The thesis's accuracy standard (§5): repeat the side impact at half the step; all Euler
    angles at the end agree within 0.1 deg."""
    angles = ("_yaw_deg", "_pitch_deg", "_roll_deg")
    h = base.rec.scenario.timestep

    def worst(prefixes):
        keys = [k for k in {**base.rec.cols, **base.rec.ccols}
                if k.endswith(angles) and k.startswith(prefixes)]
        k = max(keys, key=lambda k: abs(base.col(k)[-1] - half.col(k)[-1]))
        return abs(base.col(k)[-1] - half.col(k)[-1]), k

    head, hk = worst(("head_",))
    cmp_, ck = worst(("cmp_head",))
    free = [f"element{i}_" for i in range(2, base.rec.sim.occ.n + 1)]
    low, lk = worst(tuple(free))
    return [(f"Step halving, the thesis's accuracy standard (the side impact repeated until all "
            f"Euler angles at the end agree within 0.1 deg): h = {h * 1e3:.3g} ms against "
            f"{h * 5e2:.3g} ms. Head angles (inertial and relative) at 150 ms differ by at most "
            f"{head:.2g} deg ({hk}); the comparison model's head by {cmp_:.2g} deg ({ck}): "
            f"{'within' if max(head, cmp_) < 0.1 else 'outside'} the standard. The unforced "
            f"lower torso elements differ by {low:.2g} deg ({lk}): with the chest forced they "
            "swing freely between undamped stops (torso stop damping is 0 in §8.1), a motion "
            "that is sensitive to any perturbation; the thesis calls it of no interest, and it "
            "cannot reach the head, whose neck hangs from the forced chest.")]


PULSE_NOTE = (
    "The column *VOM driven by the pulse alone* measures the same quantities on runs in which "
    "nothing of the occupant is forced: the seated n = 5 occupant (hip and knee at their seated "
    "neutral frames) sits in the seat of `vehicle-sedan-driver` in a three-point belt, settled "
    "under gravity, and only the vehicle moves, by the crash pulse (scenarios below; the pulse "
    "shapes and the interior are stated estimates). §10.3 and §10.4 are `side-pulse` with the "
    "neck changes of `side-no-elastic` and `side-muscle`; §10.5 and §10.6 are both "
    "`oblique-pulse` (in a vehicle neither the pelvis nor the chest is forced). Gravity is on in "
    "every pulse-driven run (the thesis's oblique runs had g = 0). These runs check the "
    "surrogates: where the two VOM columns agree, the surrogate excitation did not decide the "
    "row.")


def neck_changes(name: str) -> list[str]:
    """The --set items of a scenario's [parameters] neck changes (the §10.3 / §10.4 laws),
    without its torso changes (the surrogate's element 1 length)."""
    import json

    out = []
    for key, value in S.load(name).doc.get("parameters", {}).items():
        if key.startswith("neck."):
            out.append(f"{key}={json.dumps(value)}")
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--doc", default=str(ROOT / "docs" / "thesis-comparison.md"))
    ap.add_argument("--out", default=None, help="also write the six runs in full under DIR")
    args = ap.parse_args()
    out = Path(args.out) if args.out else None
    t0 = time.perf_counter()
    runs = {}
    for name in ("frontal", "side", "side-no-elastic", "side-muscle", "oblique-pelvis",
                 "oblique-chest"):
        runs[name] = simulate(name, out=out)
        print(f"{name}: {runs[name].wall:.1f} s", file=sys.stderr)
    # the same exercises driven by the vehicle's pulse alone (issue 12: seated occupant, seat,
    # belts, interior; no torso surrogate); §10.3 and §10.4 with their neck changes
    pulse = {name: simulate(name, out=out)
             for name in ("frontal-pulse", "side-pulse", "oblique-pulse")}
    for name, base in (("side-no-elastic", "side"), ("side-muscle", "side")):
        pulse[name] = simulate("side-pulse", neck_changes(name))
    for name, r in pulse.items():
        print(f"{name} (pulse alone): {r.wall:.1f} s", file=sys.stderr)
    sens_frontal = [simulate("frontal", [f'excitation.peak_time="{p} ms"']) for p in (100, 140)]
    sens_side = [simulate("side", [f'excitation.pulse="{p} ms"']) for p in (60, 100)]
    half = simulate("side", ["timestep=0.05 ms"])
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True,
                            text=True, check=False).stdout.strip() or "unknown"
    lines = [
        "# The thesis's crash exercises beside this project's",
        "",
        (f"Generated by `scripts/thesis_comparison.py` (commit {commit}; "
        f"{time.perf_counter() - t0:.0f} s). Do not edit by hand: rerun the script."),
        "",
        ("Every number the thesis reports for its Chapter 10 exercises (SPEC §9) is listed beside "
        "what this project computes for VOM and for its comparison model (`vom_mj.sim.comparison`: "
        "an HSRI-3-D-like one-mass torso with a single three-angle neck joint and stops on the "
        "relative Euler angles, run under the same excitation). The thesis drove VOM with HSRI "
        "3-D outputs that survive only as figures, so every scenario here uses a documented "
        "surrogate (below, and in each scenario file). Agreement in a row is therefore evidence "
        "only as far as the surrogate resembles HSRI's excitation; the notes say where the "
        "surrogate explains a difference, and where a surrogate parameter was chosen with a "
        "thesis statement in view (that row is then not independent evidence)."),
        "",
        ("All values come from every integration step (h = 0.1 ms, RK4). Angles are Bowman's "
        "(flexion negative pitch, left negative roll and yaw). Moments in ft lb, as the thesis."),
        "",
        "## Surrogate excitations",
        "",
    ]
    for name, r in runs.items():
        lines.append(f"- **{name}** (§{r.rec.scenario.section}): "
                     + " ".join(r.rec.scenario.source.split()))
    lines += ["", "## Driven by the pulse alone", "", PULSE_NOTE, ""]
    for name, r in pulse.items():
        if name in ("frontal-pulse", "side-pulse", "oblique-pulse"):
            lines.append(f"- **{name}** (§{r.rec.scenario.section}): "
                         + " ".join(r.rec.scenario.source.split()))
    lines += ["", "## §10.1 Frontal impact", ""]
    lines += section_frontal(runs["frontal"], sens_frontal, pulse["frontal-pulse"])
    lines += ["", "## §10.2 Side impact", ""]
    lines += section_side(runs["side"], sens_side, pulse["side-pulse"])
    lines += ["", "## §10.3 Side impact, zero elastic neck moments", ""]
    lines += section_no_elastic(runs["side-no-elastic"], runs["side"],
                                (pulse["side-no-elastic"], pulse["side-pulse"]))
    lines += ["", "## §10.4 Side impact with muscle tension (tensed: §10.4, relaxed: §10.3)", ""]
    lines += section_muscle(runs["side-muscle"], runs["side-no-elastic"],
                            (pulse["side-muscle"], pulse["side-no-elastic"]))
    lines += ["", "## §10.5 Oblique impact, pelvis forced", ""]
    lines += section_oblique_pelvis(runs["oblique-pelvis"], pulse["oblique-pulse"])
    lines += ["", "## §10.6 Oblique impact, chest forced", ""]
    lines += section_oblique_chest(runs["oblique-chest"], pulse["oblique-pulse"])
    lines += ["", "## Accuracy", ""] + accuracy(runs["side"], half)
    lines += ["", ("Forced coordinates follow their prescriptions to round-off (largest "
              "|q - q_prescribed| over all six runs: "
              f"{max(v['q'] for r in runs.values() for v in r.summ['vom']['forcing_deviation'].values()):.1g})."),
              ""]
    Path(args.doc).write_text("\n".join(lines))
    print(f"wrote {args.doc}", file=sys.stderr)


if __name__ == "__main__":
    main()
