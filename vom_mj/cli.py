"""The `vom` command line (click). Each stage module owns its own subcommand; this file only
gathers them."""

from __future__ import annotations

import importlib
from pathlib import Path

import click


@click.group()
@click.version_option(package_name="vom-mj")
def main() -> None:
    """vom-mj: Bowman's 1971 Vehicle Occupant Model on MuJoCo."""


@main.command("model")
@click.option("--n", "n", type=click.IntRange(1, 5), default=3, show_default=True,
              help="Number of torso elements (4-5 need --legs).")
@click.option("--legs", is_flag=True, help="Use the n = 5 occupant with thigh and lower leg.")
@click.option("--root", type=int, default=1, show_default=True,
              help="Element (1 = chest) at the root of the kinematic tree.")
@click.option("--root-joint", type=click.Choice(["free", "bowman"]), default="free",
              show_default=True, help="Free joint, or x-y-z slides plus yaw-pitch-roll hinges.")
@click.option("--params", "params_file", type=click.Path(exists=True, dir_okay=False),
              help="Occupant parameter file (default: the thesis's 50th-percentile male).")
@click.option("--forces", type=click.Choice(["reference", "plugin"]), default="plugin",
              show_default=True, help="Laws as the engine plugin (self-contained MJCF) or for "
              "the Python reference path.")
@click.option("--out", type=click.Path(dir_okay=False), required=True, help="MJCF file to write.")
def model_command(n, legs, root, root_joint, params_file, forces, out) -> None:
    """Write the occupant's MJCF."""
    from . import model, params

    occ = params.load_occupant(params_file) if params_file else params.default_occupant(legs=legs)
    if n > occ.n:
        raise click.BadParameter(f"{n} elements asked but the occupant has {occ.n} (use --legs)",
                                 param_hint="--n")
    occ = occ.truncated(n)
    try:
        xml = model.to_xml(occ, root=root, root_joint=root_joint, forces=forces)
    except ValueError as exc:
        raise click.UsageError(str(exc)) from None
    Path(out).write_text(xml)
    click.echo(f"wrote {out}")


@main.command("demo")
@click.option("--out", type=click.Path(file_okay=False), default="out/demo", show_default=True)
def demo_command(out) -> None:
    """Run the default job: the thesis's §10.2 side impact (built-in scenario `side`) with its
    plots, summary and video, VOM beside the comparison model (same as `vom run side`)."""
    from . import scenario

    result = scenario.run(scenario.load("side"), Path(out),
                          echo=lambda text: click.echo(text, err=True))
    click.echo(f"side-impact demo (thesis §10.2): {len(result.files)} files written to "
               f"{result.out}/ in {result.wall_s:.1f} s (summary.json, timeseries.csv, "
               "*.png, animation.mp4)")
    click.echo(f"  {result.video_note}")


# Subcommands owned by other stage modules: (module, attribute).
_COMMANDS = [
    ("vom_mj.verify", "verify_command"),
    ("vom_mj.scenario", "run_command"),
    ("vom_mj.sweep", "sweep_command"),
]

for _module, _attr in _COMMANDS:
    try:
        _mod = importlib.import_module(_module)
    except ModuleNotFoundError as _exc:  # a stage not yet written
        if _exc.name != _module:
            raise
        continue
    main.add_command(getattr(_mod, _attr))
