"""`vom validate nbdl-sled`: run the NBDL frontal cases driven by the sled pulse alone
(scenarios nbdl-8g-sled, nbdl-12g-sled: vom_mj.validate.nbdl_sled), rate the T1 and head
channels against the volunteers' mean and band (ISO/TS 18571), and write ratings.csv,
ratings.md (tables and targets), <case>-channels.csv (model, mean and band on the data's time
base), nbdl-sled-<case>.png and summary.json into an output folder, all or nothing
(vom_mj.report.outputs.staged_dir). Registered in vom_mj.validate.command.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import click
import numpy as np

from . import nbdl, nbdl_sled
from .staging import plain, run_staged

COLUMNS = ("case", "channel", "unit", "corridor", "phase", "magnitude", "slope", "overall",
           "grade", "shift_ms", "model_peak", "model_peak_ms", "mean_peak", "mean_peak_ms",
           "band_peak_lo", "band_peak_hi", "peak_in_band", "peak_error_pct", "peak_dt_ms",
           "interval_ms")


def _g(x: float, digits: int = 4) -> str:
    return f"{x:.{digits}g}"


def markdown_table(results) -> str:
    """Per channel: peaks side by side, the four scores and the rating."""
    lines = [("| channel | unit | model peak (ms) | mean peak (ms) | band at peak | peak error | "
             "Z | E_P | E_M | E_S | R | grade |"),
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in results:
        s = r.rating
        lines.append(
            f"| {r.channel.label} | {r.channel.unit} | {_g(r.model_peak.value)} "
            f"({r.model_peak.time * 1e3:.1f}) | {_g(r.mean_peak.value)} "
            f"({r.mean_peak.time * 1e3:.1f}) | {_g(r.band_peak[0])} to {_g(r.band_peak[1])} "
            f"({'in' if r.peak_in_band else 'out'}) | {100 * r.peak_error:+.0f} % | "
            f"{s.corridor:.3f} | {s.phase:.3f} | {s.magnitude:.3f} | {s.slope:.3f} | "
            f"**{s.overall:.3f}** | {s.grade} |")
    return "\n".join(lines) + "\n"


def targets_table(case: str, checks: list[dict]) -> str:
    lines = [f"| target ({case}) | met | the model gets |", "|---|---|---|"]
    lines += [f"| {c['target']} | {'yes' if c['met'] else '**no**'} | {c['got']} |"
              for c in checks]
    return "\n".join(lines) + "\n"


def write_channels(path: Path, run, data: dict) -> None:
    """The volunteers' mean and band with the model interpolated on the data's times."""
    t = data["t_ms"] * 1e-3
    cols = {"t_ms": data["t_ms"]}
    for ch in nbdl_sled.CHANNELS:
        mean, lo, hi = nbdl.band(data, ch)
        y = np.interp(t, run.time, nbdl.in_data_axes(run.model, ch), left=np.nan, right=np.nan)
        cols.update({f"{ch.name}_model": y, f"{ch.name}_mean": mean, f"{ch.name}_lo": lo,
                     f"{ch.name}_hi": hi})
    np.savetxt(path, np.column_stack(list(cols.values())), delimiter=",",
               header=",".join(cols), comments="", fmt="%.9g")


def plot_case(path: Path, run, data: dict, results, label: str = "VOM") -> None:
    """Each channel's model against the volunteers' mean and band, the rating in the title."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = data["t_ms"]
    rows = math.ceil(len(results) / 2)
    fig, axes = plt.subplots(rows, 2, figsize=(12, 3.2 * rows))
    flat = axes.ravel()
    for ax, r in zip(flat, results):
        mean, lo, hi = nbdl.band(data, r.channel)
        ax.fill_between(t, lo, hi, color="0.8", label="volunteers' band")
        ax.plot(t, mean, "k-", lw=1.5, label="volunteers' mean")
        ax.plot(run.time * 1e3, nbdl.in_data_axes(run.model, r.channel), "C3-", lw=1.5,
                label=label)
        ax.axvspan(r.interval[0] * 1e3, r.interval[1] * 1e3, color="C0", alpha=0.05)
        s = r.rating
        ax.set_title(f"{r.channel.label}: R {s.overall:.2f} (Z {s.corridor:.2f} E_P "
                     f"{s.phase:.2f} E_M {s.magnitude:.2f} E_S {s.slope:.2f})", fontsize=9)
        ax.set_ylabel(r.channel.unit)
        ax.set_xlim(0, t[-1])
        ax.grid(alpha=0.3)
    flat[0].legend(fontsize=8, loc="upper left")
    for ax in flat[len(results):]:
        ax.axis("off")
    for ax in axes[-1]:
        ax.set_xlabel("time, ms (data time base)")
    fig.suptitle(f"NBDL {run.case} frontal, driven by the sled pulse alone ({run.scenario}, "
                 f"{Path(run.vehicle).name})")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)



def write_outputs(folder: Path, runs, plots: bool = True) -> dict:
    """Every file into `folder`; the summary dict."""
    summary: dict = {"cases": {}, "interval_ms": [v * 1e3 for v in nbdl.INTERVAL], "files": []}
    md = ["# vom validate nbdl-sled\n"]
    rows = []
    for run in runs:
        data = nbdl_sled.load(run.case)
        results = nbdl_sled.compare(run.case, data, run.time, run.model)
        checks = nbdl_sled.check_targets(results)
        rows += [r.row() for r in results]
        t1 = [r.rating.overall for r in results if r.channel.name in nbdl_sled.T1_NAMES]
        summary["cases"][run.case] = {
            "scenario": run.scenario, "vehicle": run.vehicle, "time_offset_ms": run.offset * 1e3,
            "mean_rating": float(np.mean([r.rating.overall for r in results])),
            "mean_t1_rating": float(np.mean(t1)), "belt_peak_tension_N": run.belts or {},
            "channels": {r.channel.name: r.row() for r in results}, "targets": checks}
        write_channels(folder / f"{run.case}-channels.csv", run, data)
        summary["files"].append(f"{run.case}-channels.csv")
        if plots:
            plot_case(folder / f"nbdl-sled-{run.case}.png", run, data, results)
            summary["files"].append(f"nbdl-sled-{run.case}.png")
        md += [(f"\n## {run.case}: mean T1 rating {np.mean(t1):.3f}, mean over all channels "
               f"{summary['cases'][run.case]['mean_rating']:.3f}\n\n"), markdown_table(results),
               "\n", targets_table(run.case, checks)]
    with open(folder / "ratings.csv", "w", newline="", encoding="utf-8") as fh:
        w = csv.DictWriter(fh, fieldnames=COLUMNS, extrasaction="ignore")
        w.writeheader()
        for row in rows:
            w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in row.items()})
    (folder / "ratings.md").write_text("".join(md), encoding="utf-8")
    summary["files"] += ["ratings.csv", "ratings.md", "summary.json"]
    (folder / "summary.json").write_text(json.dumps(plain(summary), indent=1) + "\n",
                                         encoding="utf-8")
    return summary


def validate_sled(out, cases=tuple(nbdl_sled.CASES), sets=(), echo=None,
                  plots: bool = True) -> dict:
    """Run the cases and write the outputs to `out` (refused before anything runs when it is
    not a new, empty or earlier vom-mj output folder); the summary."""
    return run_staged(out, "validate-nbdl-sled",
                      lambda: [nbdl_sled.run_case(case, sets, echo, belts=True) for case in cases],
                      write_outputs, plots)


def summary_lines(summary: dict) -> list[str]:
    lines = []
    for case, c in summary["cases"].items():
        lines.append(f"NBDL {case} ({c['scenario']}, {Path(c['vehicle']).name}): mean T1 rating "
                     f"{c['mean_t1_rating']:.3f}, all channels {c['mean_rating']:.3f}")
        for name, row in c["channels"].items():
            lines.append(f"  {name:14s} R {row['overall']:.3f}  peak {row['model_peak']:.4g} at "
                         f"{row['model_peak_ms']:.1f} ms vs {row['mean_peak']:.4g} at "
                         f"{row['mean_peak_ms']:.1f} ms {row['unit']}")
        met = sum(t["met"] for t in c["targets"])
        lines.append(f"  targets met: {met} of {len(c['targets'])}")
    return lines


@click.command("nbdl-sled")
@click.option("--out", "out", type=click.Path(file_okay=False),
              default="out/validate-nbdl-sled", show_default=True,
              help="Output folder (new, empty, or an earlier vom-mj output).")
@click.option("--case", "cases", type=click.Choice(list(nbdl_sled.CASES)), multiple=True,
              help="Only this case (repeatable; default: both).")
@click.option("--set", "sets", multiple=True, metavar="KEY=VALUE",
              help="Change a scenario key (e.g. excitation.vehicle=\"nbdl-sled\" for the "
                   "unfitted estimates) or an occupant parameter in both cases.")
def nbdl_sled_command(out, cases, sets) -> None:
    """Run the NBDL 8 g and 12 g frontal cases driven by the sled pulse alone and rate the T1
    and head channels against the volunteers (tables, plots, summary into --out)."""
    if not out.strip():
        raise click.BadParameter("an empty path; name the output folder", param_hint="--out")
    summary = validate_sled(Path(out), tuple(cases) or tuple(nbdl_sled.CASES), sets,
                            echo=lambda text: click.echo(text, err=True))
    for line in summary_lines(summary):
        click.echo(line)
    click.echo(f"wrote {len(summary['files'])} files to {summary['out']}")
