"""`vom validate nbdl`: run the NBDL frontal cases (scenarios nbdl-8g and nbdl-12g), compare
every channel of nbdl.CHANNELS with the volunteers' mean and band (peaks side by side and the
ISO/TS 18571 rating) and write the table (ratings.csv, ratings.md), the targets (targets.md),
the channels on the data's time base (<case>-channels.csv), the plots (nbdl-<case>.png) and
summary.json into an output folder, all or nothing (vom_mj.report.outputs.staged_dir).
"""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass
from pathlib import Path

import click
import numpy as np

from . import nbdl
from .sled_command import nbdl_sled_command
from .staging import plain as _plain
from .staging import run_staged


@dataclass
class CaseRun:
    """One case's model run on the data's time base."""

    case: str
    scenario: str
    time: np.ndarray       # s, data time (model time + offset)
    model: dict            # nbdl.model_channels
    offset: float          # s
    where: str = ""        # the scenario file
    stops: dict = None     # joint -> {first_contact_ms, peak_moment_Nm, peak_ms} (data time)


def run_case(case: str, sets=(), echo=None) -> CaseRun:
    """Run the case's scenario (vom_mj.crash.scenario) and take its channels."""
    from ..crash import scenario as crash
    from ..report.record import Record
    from ..sim import simulate as simulate_stage

    echo = echo or (lambda text: None)
    name = nbdl.CASES[case]
    if name not in crash.builtin_names():
        raise crash.ScenarioError(f"vom validate nbdl: the built-in scenario {name} is missing "
                                  f"(vom run --list); it drives the occupant by the NBDL "
                                  f"{case} T1 motion")
    scn = crash.load(name, sets)
    echo(f"{name}: simulating {scn.duration * 1e3:.4g} ms")
    prep = crash.prepare(scn)
    traj, _ = crash.simulate(prep, progress=False)
    simulate_stage.check_prescription(prep.forcing, prep.sim.m, traj, where=scn.where)
    rec = Record.of(prep, traj, None)
    model = nbdl.model_channels(rec)
    offset = nbdl.time_offset(scn)
    return CaseRun(case, name, model["time"] + offset, model, offset, scn.where,
                   stop_contacts(rec, offset))


def stop_contacts(rec, offset: float) -> dict:
    """Each joint stop that engaged: first contact, peak moment and its time (data time)."""
    t = np.asarray(rec.res["time"]) + offset
    out = {}
    for key, value in rec.res.items():
        if ".M_" not in key or "stop" not in key:
            continue
        v = np.asarray(value, dtype=float)
        mag = np.abs(v) if v.ndim == 1 else np.linalg.norm(v, axis=1)
        on = np.nonzero(mag > 1e-9)[0]
        if len(on):
            k = int(np.argmax(mag))
            out[key] = {"first_contact_ms": float(t[on[0]] * 1e3),
                        "peak_moment_Nm": float(mag[k]), "peak_ms": float(t[k] * 1e3)}
    return out


# ---------------------------------------------------------------------------------------------
# Writing

_COLUMNS = ("case", "channel", "unit", "corridor", "phase", "magnitude", "slope", "overall",
            "grade", "shift_ms", "model_peak", "model_peak_ms", "mean_peak", "mean_peak_ms",
            "band_peak_lo", "band_peak_hi", "peak_in_band", "peak_error_pct", "peak_dt_ms",
            "interval_ms")


def _g(x: float, digits: int = 4) -> str:
    return f"{x:.{digits}g}"


def markdown_table(results: list[nbdl.ChannelResult]) -> str:
    """The per-channel table: peaks side by side, then the four scores and the rating."""
    head = ("| case | channel | unit | model peak (ms) | mean peak (ms) | band at peak | "
            "peak error | peak dt | Z | E_P | E_M | E_S | R | grade |\n"
            "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n")
    rows = []
    for r in results:
        s = r.rating
        inside = "in" if r.peak_in_band else "out"
        rows.append(
            f"| {r.case} | {r.channel.label} | {r.channel.unit} | "
            f"{_g(r.model_peak.value)} ({r.model_peak.time * 1e3:.1f}) | "
            f"{_g(r.mean_peak.value)} ({r.mean_peak.time * 1e3:.1f}) | "
            f"{_g(r.band_peak[0])} to {_g(r.band_peak[1])} ({inside}) | "
            f"{100 * r.peak_error:+.0f} % | {r.peak_dt * 1e3:+.1f} ms | "
            f"{s.corridor:.3f} | {s.phase:.3f} | {s.magnitude:.3f} | {s.slope:.3f} | "
            f"**{s.overall:.3f}** | {s.grade} |")
    return head + "\n".join(rows) + "\n"


def targets_table(case: str, checks: list[dict]) -> str:
    lines = [f"| target ({case}) | met | the model gets |", "|---|---|---|"]
    lines += [f"| {c['target']} | {'yes' if c['met'] else '**no**'} | {c['got']} |"
              for c in checks]
    return "\n".join(lines) + "\n"


def _write_channels(path: Path, run: CaseRun, data: dict) -> None:
    """Data mean and band with the model channel interpolated on the data's times."""
    t = data["t_ms"] * 1e-3
    cols = {"t_ms": data["t_ms"]}
    for ch in nbdl.CHANNELS:
        mean, lo, hi = nbdl.band(data, ch)
        y = np.interp(t, run.time, nbdl.in_data_axes(run.model, ch), left=np.nan, right=np.nan)
        cols.update({f"{ch.name}_model": y, f"{ch.name}_mean": mean, f"{ch.name}_lo": lo,
                     f"{ch.name}_hi": hi})
    np.savetxt(path, np.column_stack(list(cols.values())), delimiter=",",
               header=",".join(cols), comments="", fmt="%.9g")


def plot_case(path: Path, run: CaseRun, data: dict, results: list[nbdl.ChannelResult]) -> None:
    """One figure: each channel's model against the volunteers' mean and band, peaks marked,
    the evaluation interval shaded, the rating in the title."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = data["t_ms"]
    fig, axes = plt.subplots(4, 2, figsize=(12, 14))
    flat = axes.ravel()
    for ax, r in zip(flat, results):
        ch = r.channel
        mean, lo, hi = nbdl.band(data, ch)
        ax.fill_between(t, lo, hi, color="0.8", label="volunteers' band")
        ax.plot(t, mean, "k-", lw=1.5, label="volunteers' mean")
        ax.plot(run.time * 1e3, nbdl.in_data_axes(run.model, ch), "C3-", lw=1.5, label="VOM")
        ax.plot(r.mean_peak.time * 1e3, r.mean_peak.value, "ko")
        ax.plot(r.model_peak.time * 1e3, r.model_peak.value, "C3o")
        ax.axvspan(r.interval[0] * 1e3, r.interval[1] * 1e3, color="C0", alpha=0.05)
        s = r.rating
        ax.set_title(f"{ch.label}\nZ {s.corridor:.2f}  E_P {s.phase:.2f}  E_M {s.magnitude:.2f}"
                     f"  E_S {s.slope:.2f}  R {s.overall:.2f}", fontsize=9)
        ax.set_ylabel(ch.unit)
        ax.set_xlim(0, t[-1])
        ax.grid(alpha=0.3)
    flat[0].legend(fontsize=8, loc="upper left")
    for ax in flat[len(results):]:
        ax.axis("off")
    for ax in axes[-1]:
        ax.set_xlabel("time, ms (data time base)")
    mean_r = float(np.mean([r.rating.overall for r in results]))
    fig.suptitle(f"NBDL {run.case} frontal: VOM ({run.scenario}, offset "
                 f"{run.offset * 1e3:.4g} ms) against the volunteers; mean rating {mean_r:.3f}")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def write_outputs(folder: Path, runs: list[CaseRun], plots: bool = True) -> dict:
    """Every file into `folder` (a staged temporary folder); the summary dict."""
    all_results: list[nbdl.ChannelResult] = []
    summary: dict = {"cases": {}, "interval_ms": [v * 1e3 for v in nbdl.INTERVAL],
                     "files": []}
    md = ["# vom validate nbdl\n"]
    for run in runs:
        data = nbdl.load(run.case)
        results = nbdl.compare(run.case, data, run.time, run.model)
        checks = nbdl.check_targets(results)
        all_results += results
        summary["cases"][run.case] = {
            "scenario": run.scenario, "time_offset_ms": run.offset * 1e3,
            "mean_rating": float(np.mean([r.rating.overall for r in results])),
            "stop_contacts": run.stops or {},
            "channels": {r.channel.name: r.row() for r in results},
            "targets": checks,
        }
        _write_channels(folder / f"{run.case}-channels.csv", run, data)
        summary["files"].append(f"{run.case}-channels.csv")
        if plots:
            plot_case(folder / f"nbdl-{run.case}.png", run, data, results)
            summary["files"].append(f"nbdl-{run.case}.png")
        md.append(f"\n## {run.case}: mean rating "
                  f"{summary['cases'][run.case]['mean_rating']:.3f}\n\n")
        md.append(markdown_table(results))
        md.append("\n" + targets_table(run.case, checks))
    with open(folder / "ratings.csv", "w", newline="", encoding="utf-8") as fh:
        w = csv.DictWriter(fh, fieldnames=_COLUMNS, extrasaction="ignore")
        w.writeheader()
        for r in all_results:
            w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.row().items()})
    (folder / "ratings.md").write_text("".join(md), encoding="utf-8")
    summary["files"] += ["ratings.csv", "ratings.md", "summary.json"]
    (folder / "summary.json").write_text(json.dumps(_plain(summary), indent=1) + "\n",
                                         encoding="utf-8")
    return summary


def validate_nbdl(out, cases=tuple(nbdl.CASES), sets=(), runner=run_case, echo=None,
                  plots: bool = True) -> dict:
    """Run the cases and write the outputs to `out` (refused, before anything runs, when it is
    not a new, empty or earlier vom-mj output folder: vom_mj.report.outputs); the summary."""
    return run_staged(out, "validate-nbdl", lambda: [runner(case, sets, echo) for case in cases],
                      write_outputs, plots)


def summary_lines(summary: dict) -> list[str]:
    lines = []
    for case, c in summary["cases"].items():
        lines.append(f"NBDL {case} ({c['scenario']}): mean ISO/TS 18571 rating "
                     f"{c['mean_rating']:.3f}")
        for name, row in c["channels"].items():
            lines.append(f"  {name:14s} R {row['overall']:.3f} (Z {row['corridor']:.2f} "
                         f"E_P {row['phase']:.2f} E_M {row['magnitude']:.2f} "
                         f"E_S {row['slope']:.2f})  peak {row['model_peak']:.4g} at "
                         f"{row['model_peak_ms']:.1f} ms vs {row['mean_peak']:.4g} at "
                         f"{row['mean_peak_ms']:.1f} ms {row['unit']}")
        met = sum(t["met"] for t in c["targets"])
        lines.append(f"  targets met: {met} of {len(c['targets'])}")
    return lines


@click.group("validate")
def validate_command() -> None:
    """Validate the model against measured people (ISO/TS 18571 ratings)."""


validate_command.add_command(nbdl_sled_command)   # the sled-pulse-driven cases (issue 12)


@validate_command.command("nbdl")
@click.option("--out", "out", type=click.Path(file_okay=False), default="out/validate-nbdl",
              show_default=True, help="Output folder (new, empty, or an earlier vom-mj output).")
@click.option("--case", "cases", type=click.Choice(list(nbdl.CASES)), multiple=True,
              help="Only this case (repeatable; default: both).")
@click.option("--set", "sets", multiple=True, metavar="KEY=VALUE",
              help="Change a scenario key or an occupant parameter in both cases.")
def nbdl_command(out, cases, sets) -> None:
    """Run the NBDL 8 g and 12 g frontal cases and rate every head channel against the
    volunteers (tables, plots, summary into --out)."""
    if not out.strip():
        raise click.BadParameter("an empty path; name the output folder", param_hint="--out")
    summary = validate_nbdl(Path(out), tuple(cases) or tuple(nbdl.CASES), sets,
                            echo=lambda text: click.echo(text, err=True))
    for line in summary_lines(summary):
        click.echo(line)
    click.echo(f"wrote {len(summary['files'])} files to {summary['out']}")
