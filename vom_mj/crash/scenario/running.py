"""Preparing and running a scenario: `prepare` (initial conditions, excitation, forcings and
both simulations; errors blamed on their --set items), `simulate`, `estimate` (disk and
memory a run needs), `run` (all-or-nothing outputs) and the `vom run` command (`run_command`).
"""

from __future__ import annotations

import copy
import dataclasses
import re
import time
from pathlib import Path

import click

from ...occupant import files as occ_files
from ...occupant import units as occ_units
from ...occupant.geometry import without_muscles
from ...occupant.kept import Kept, inputs_key
from ...sim import comparison as cmp
from ...sim import forcing as forcing_stage
from ...sim import initial as initial_stage
from ...sim import state as state_stage
from .document import BYTES_PER_STEP, Scenario, load
from .excitations import EXCITATIONS, OWN_MODEL, Drive, data_file
from .memo import _posture_from_spec, check_inside_stops
from .settings import builtin_names
from .values import ScenarioError


@dataclasses.dataclass
class Prepared:
    """A scenario ready to run: VOM and comparison simulations on their forcings, and VOM's
    initial posture on the prescription (`posture`; the simulation's, when there is one)."""

    scenario: Scenario
    drive: Drive
    sim: object
    forcing: forcing_stage.Forcing
    comparison: cmp.ComparisonSimulation | None
    comparison_forcing: forcing_stage.Forcing | None
    posture: state_stage.Posture | None = None


def prepare(scn: Scenario, simulation: bool = True) -> Prepared:
    """Initial conditions, excitation and both simulations; ScenarioError on bad input.

    simulation=False: the same checks and the initial posture on the prescription, but no
    Simulation (sim and comparison None), for batch runs that compile their own model
    (vom_mj.crash.sweep); the posture is computed on a shared compiled model of the occupant's tree
    (vom_mj.model.mjcf.kinematic_model). For a kind that builds its own model (the vehicle),
    the drive and forcing alone: its Simulation, its settling and its own checks are
    drive.build's, which the batch run calls when it needs one (vom_mj.crash.sweep.vehicle).
    The Simulation, when built, tabulates a native forcing up to the scenario's duration, so
    `run` compiles no second model.

    Forcing the step cannot follow is refused here (`check_resolvable`). A value set by --set
    is blamed on its --set item (Scenario.origins)."""
    try:
        return _prepare(scn, simulation)
    except ScenarioError as exc:
        raise ScenarioError(_reblame(str(exc), scn)) from None


_KEY = re.compile(r"[A-Za-z_][\w\-]*(?:\[\d+\])*(?:\.[A-Za-z_][\w\-]*(?:\[\d+\])*)*")


def _reblame(text: str, scn: Scenario) -> str:
    """A message 'scenario: key ...' about a value set by --set, as '--set ...: key ...'; a
    message about a table whose values --set changed names those items."""
    where = scn.where
    if not scn.origins or not text.startswith(where + ": "):
        return text
    rest = text[len(where) + 2:]
    match = _KEY.match(rest)
    key = match.group(0) if match else ""
    src = occ_files.owner(key, scn.origins, where)
    if src != where:
        return f"{src}: {rest}"
    head = key.split(".")[0].split("[")[0]
    near = sorted({v for k, v in scn.origins.items() if head and k.split(".")[0] == head})
    return text + (f" (with {', '.join(near)})" if near else "")


def _prepare(scn: Scenario, simulation: bool) -> Prepared:
    where = scn.where
    spec = scn.doc.get("initial", {})
    try:
        posture = _posture_from_spec(scn.occupant, spec, where=f"{where}: initial")
    except initial_stage.InitialConditionError as exc:
        raise ScenarioError(str(exc)) from None
    table = scn.doc["excitation"]
    if not isinstance(table, dict):
        raise ScenarioError(f"{where}: excitation = {occ_units._show(table)}: a table is "
                            "required")
    element = table.get("element")
    if element is not None and (isinstance(element, bool) or not isinstance(element, int)
                                or not 1 <= element <= scn.occupant.n):
        raise ScenarioError(f"{where}: excitation.element = {element!r}: allowed range is "
                            f"1..{scn.occupant.n} (the forced torso element)")
    try:
        if not simulation:
            # the batch path: the drive, forcing and start posture alone, kept by their inputs
            if table.get("kind") in OWN_MODEL:
                drive, forcing = _drive_and_forcing(scn, table, posture)
                check_inside_stops(scn.occupant, drive.posture)
                return Prepared(scn, drive, None, forcing, None, None, drive.posture)
            key = _batch_key(scn, table, spec)
            drive, forcing, posture = (BATCH.get(key, lambda: _batch(scn, table, posture, key))
                                       if key is not None else _batch(scn, table, posture))
            return Prepared(scn, drive, None, forcing, None, None, posture)
        drive, forcing = _drive_and_forcing(scn, table, posture)
        if drive.build is not None:
            # a kind with a model of its own (vehicle): it builds and starts its simulation
            # (its settling, if any, on fixed steps; the crash on the scenario's steps)
            sim = drive.build(forcing, scn.timestep, scn.duration, tolerance=scn.tolerance)
        else:
            # drive.references: the posture whose elastic references hold the head at rest
            # under gravity ([initial] rest = true; None: the starting posture's own)
            sim = forcing.simulation(scn.occupant, drive.posture, timestep=scn.timestep,
                                     forcing_horizon=scn.duration, equilibrium=drive.references,
                                     tolerance=scn.tolerance)
        posture = sim.posture
        check_inside_stops(scn.occupant, posture)
    except (forcing_stage.ForcingError, initial_stage.InitialConditionError) as exc:
        raise ScenarioError(f"{where}: {exc}" if where not in str(exc) else str(exc)) from None
    csim = cforcing = None
    if simulation and scn.comparison and drive.comparison:
        p = cmp.from_occupant(scn.occupant)
        cforcing = forcing_stage.Forcing(drive.comparison, where=f"{where}: comparison")
        csim = cmp.ComparisonSimulation(p, drive.comparison_posture, timestep=scn.timestep,
                                        forcing=cforcing)
    return Prepared(scn, drive, sim, forcing, csim, cforcing, posture)


def _drive_and_forcing(scn: Scenario, table: dict, posture) -> tuple:
    """The excitation's Drive and the Forcing of its VOM coordinates, checked against the
    step (Forcing.check_timestep)."""
    drive = EXCITATIONS[table["kind"]](scn, table, posture)
    forcing = forcing_stage.Forcing(drive.vom, element=drive.element,
                                    where=f"{scn.where}: excitation")
    forcing.check_timestep(scn.timestep, scn.duration)
    return drive, forcing


def _handed(made: tuple) -> tuple:
    """What a caller of the kept batch set-up gets: its own postures and notes; the forcing
    and the drive's prescriptions are shared (pure functions of time, which nothing changes
    after they are made)."""
    drive, forcing, posture = made
    refs = None if drive.references is None else drive.references.copy()
    return (dataclasses.replace(drive, posture=drive.posture.copy(),
                                notes=copy.deepcopy(drive.notes), references=refs),
            forcing, posture.copy())


# The batch path's drive, forcing and initial posture (prepare(simulation=False)), kept by
# their inputs (_batch_key): a sweep over the occupant's Maxwell muscles, or over anything
# else no excitation reads, repeats them (~3 ms a case).
BATCH = Kept(32, copy=_handed)


def _batch_key(scn: Scenario, table: dict, spec) -> bytes | None:
    """What the batch path's drive, forcing and posture depend on: the occupant without its
    Maxwell muscles (no excitation reads them: they start at zero force, and the rest solve
    is keyed without them too, vom_mj.sim.equilibrium), the excitation and [initial] tables,
    the step and duration, the scenario's place (its messages, its relative files) and a
    measured excitation's file bytes; None (not kept) where that file cannot be read (the
    excitation then says why)."""
    data = b""
    if table.get("kind") == "measured":
        try:
            data = data_file(scn, table.get("file"), f"{scn.where}: excitation").read_bytes()
        except (ScenarioError, OSError):
            return None
    return inputs_key(without_muscles(scn.occupant), table, spec, float(scn.timestep),
                      float(scn.duration), scn.where, str(scn.path), data)


def _batch(scn: Scenario, table: dict, posture, key: bytes | None = None) -> tuple:
    """(drive, forcing, initial posture on the prescription) of the batch path: no
    Simulation; the posture computed on the shared kinematic model of the occupant's tree.
    key: the inputs' key (_batch_key), which the forcing carries (Forcing.inputs_key)."""
    from ...model.mjcf import kinematic_model
    from ...sim.simulate import kinematic_data

    drive, forcing = _drive_and_forcing(scn, table, posture)
    forcing.inputs_key = key
    if drive.build is not None:
        raise ScenarioError(f"{scn.where}: excitation kind {table['kind']!r} builds its own "
                            "model (Drive.build) but is not in excitations.OWN_MODEL")
    # error-controlled steps (scn.tolerance) are the batch run's to take: sweeps run them
    # with the C stepper (vom_mj.crash.sweep.cases)
    root = forcing.model_options().get("root", 1)
    m = kinematic_model(scn.occupant, root=root, root_joint="bowman")
    start = forcing.initial_posture(  # on the model initial_posture would build
        scn.occupant, drive.posture, root=root, model=m, data=kinematic_data(m))
    check_inside_stops(scn.occupant, start)
    return drive, forcing, start


@dataclasses.dataclass
class RunResult:
    out: Path
    files: list[str]
    summary: dict
    wall_s: float
    video_note: str


def _bar(total: int, desc: str, enabled: bool):
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit="step", disable=None if enabled else True,
                leave=False, mininterval=0.5)


def simulate(prep: Prepared, progress: bool = True):
    """Run VOM and the comparison model; (vom trajectory, comparison trajectory or None)."""
    scn = prep.scenario
    steps = round(scn.duration / scn.timestep)
    with _bar(steps, f"{scn.name}: VOM", progress) as bar:
        traj = prep.sim.run(scn.duration, progress=bar.update)
    ctraj = None
    if prep.comparison is not None:
        with _bar(steps, f"{scn.name}: comparison", progress) as bar:
            ctraj = prep.comparison.run(scn.duration, progress=bar.update)
    return traj, ctraj


# Bytes written per recorded step and per table row, measured on `side` (1,500 steps: 521k
# recorded values, 3.5 MB of compressed NPZ, 2.6 kB a CSV row); video ~40 kB a frame. Memory
# held per step: document.BYTES_PER_STEP, the figure the scenario's own check uses.
_BYTES_PER_STEP_DISK = 2_400
_BYTES_PER_ROW = 2_700
_BYTES_PLOTS = 2_000_000
_BYTES_PER_FRAME = 40_000
_BYTES_BASE_MEMORY = 400 * 2**20


def estimate(scn: Scenario, video: bool) -> tuple[int, int]:
    """(bytes written, bytes of memory) a run of `scn` needs, from its steps, rows and frames
    (an upper estimate measured on the shipped scenarios; used to refuse runs that cannot fit
    before anything is created)."""
    steps = round(scn.duration / scn.timestep) + 1
    models = 2 if scn.comparison else 1
    rows = int(scn.duration / scn.output_interval) + 2
    frames = int(scn.duration / 1e-3) + 1 if video else 0
    disk = (models * steps * _BYTES_PER_STEP_DISK + rows * _BYTES_PER_ROW + _BYTES_PLOTS
            + frames * _BYTES_PER_FRAME)
    memory = _BYTES_BASE_MEMORY + models * steps * BYTES_PER_STEP
    return disk, memory


def run(scn: Scenario, out: Path | str, video: bool | None = None, progress: bool = True,
        echo=None) -> RunResult:
    """Run a scenario and write its outputs to `out`: all or nothing, and never over anything
    vom-mj did not write (vom_mj.report.outputs: `out` is refused when it is the current directory, a
    folder above it or the home directory, a folder that is not an earlier vom-mj output, a
    place that cannot be written or lacks the space; a lock refuses a second run into the same
    `out`; the outputs go to a temporary folder beside it, renamed at the end, removed on any
    failure, including SIGTERM and Ctrl-C; a killed run's temporaries are removed by the next).
    outputs.OutputError when `out` is refused; `echo` gets one line per stage."""
    from ...report import outputs, reports
    from ...report.record import Record
    from ...sim import simulate as simulate_stage

    echo = echo or (lambda text: None)
    start = time.perf_counter()
    with_video = video if video is not None else scn.video
    disk, memory = estimate(scn, with_video)
    target = outputs.check_target(out, "dir", disk)
    outputs.check_memory(memory, f"{scn.where}: a run of {scn.duration:.6g} s at a "
                                 f"{scn.timestep:.6g} s step")
    echo(f"{scn.name}: preparing (initial conditions, excitation, models)")
    prep = prepare(scn)
    with outputs.staged_dir(target, disk, checked=target) as tmp:
        steps = round(scn.duration / scn.timestep)
        how = (f"{steps} steps" if scn.tolerance is None else
               f"error-controlled steps, tolerance {scn.tolerance:g}")
        echo(f"{scn.name}: simulating {scn.duration * 1e3:.4g} ms ({how}"
             f"{', VOM and the comparison model' if prep.comparison is not None else ''})")
        traj, ctraj = simulate(prep, progress)
        # A forced coordinate that left its prescription is a failed run (exit 1), not a result.
        simulate_stage.check_prescription(prep.forcing, prep.sim.m, traj, where=scn.where)
        if ctraj is not None:
            simulate_stage.check_prescription(prep.comparison_forcing, prep.comparison.m, ctraj,
                                              where=f"{scn.where} (comparison model)")
        echo(f"{scn.name}: simulated in {time.perf_counter() - start:.1f} s; writing tables "
             "and plots")
        record = Record.of(prep, traj, ctraj)
        files = reports.write_all(record, tmp)
        note = "video skipped: disabled"
        if with_video:
            from ...report import video as video_stage

            echo(f"{scn.name}: rendering the video")
            note = video_stage.write(record, tmp / "animation.mp4", progress=progress)
            if (tmp / "animation.mp4").exists():
                files.append("animation.mp4")
        summary = reports.finish_summary(record, tmp, files, note,
                                         wall_s=time.perf_counter() - start)
    echo(f"{scn.name}: done in {time.perf_counter() - start:.1f} s")
    return RunResult(target, files, summary, time.perf_counter() - start, note)


@click.command("run")
@click.argument("scenario", required=False)
@click.option("--set", "sets", multiple=True, metavar="KEY=VALUE",
              help="Change a scenario key or an occupant parameter, e.g. duration=0.1 or "
                   'neck.nt.muscle_bending.level="16 ft*lbf". Repeatable.')
@click.option("--out", "out", type=click.Path(file_okay=False), default=None,
              help="Output directory (default: out/<scenario name>).")
@click.option("--no-video", is_flag=True, help="Skip the MP4.")
@click.option("--list", "list_only", is_flag=True, help="List the built-in scenarios and exit.")
def run_command(scenario, sets, out, no_video, list_only) -> None:
    """Run a crash SCENARIO (a built-in name or a scenario file) and write its results."""
    if list_only or not scenario:
        if not list_only:
            raise click.UsageError("give a SCENARIO: a built-in name (vom run --list) or a file")
        for name in builtin_names():
            s = load(name)
            click.echo(f"{name:24s} {s.title}")
        return
    # Errors reach the `vom` group (vom_mj.cli), which prints each as one line: bad input and
    # refused outputs exit 2, failed runs 1.
    if out is not None and not out.strip():
        raise click.BadParameter("an empty path; name the output folder", param_hint="--out")
    scn = load(scenario, sets)
    target = Path(out) if out else Path("out") / scn.name
    result = run(scn, target, video=False if no_video else None, progress=True,
                 echo=lambda text: click.echo(text, err=True))
    click.echo(f"{scn.name}: wrote {len(result.files)} files to {result.out} "
               f"in {result.wall_s:.1f} s")
    click.echo(f"  {result.video_note}")
