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
    """Run the default job on built-in defaults (free motion of the default occupant, 0.2 s)."""
    import numpy as np

    from . import params, results, simulate, state

    occ = params.default_occupant()
    posture = state.Posture.upright(occ)
    posture.euler[0, 1] = np.radians(-20.0)  # chest pitched forward, released under gravity
    sim = simulate.Simulation(occ, posture)
    res = results.histories(sim, sim.run(0.2), every=10)
    Path(out).mkdir(parents=True, exist_ok=True)
    path = Path(out) / "head.csv"
    rows = np.column_stack([res["time"], np.degrees(res["euler"][:, -1]), res["length.l"]])
    np.savetxt(path, rows, delimiter=",", header="t_s,head_yaw_deg,head_pitch_deg,"
               "head_roll_deg,neck_length_m", comments="")
    click.echo(f"free-motion demo written to {path}")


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
