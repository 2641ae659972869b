"""The checked scenario: `Scenario` (SI), its occupant (`occupant_for`: the occupant file with
the scenario's [parameters] applied), `from_dict` (the top-level keys checked: duration,
timestep, output interval, camera, flags, the excitation kind) and `load` (a name or file,
its --set items applied). The excitation and the initial conditions are checked when the run
is prepared (vom_mj.crash.scenario.running.prepare).
"""

from __future__ import annotations

import math
import pickle
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from ...occupant import files as occ_files
from ...occupant import parameters as params_stage
from ...occupant import units as occ_units
from ...occupant.units import ParameterError
from .excitations import EXCITATIONS
from .memo import OCCUPANTS
from .settings import CAMERAS, TOP_KEYS, _apply, _flatten, _set_path, resolve, step_mode
from .values import ScenarioError, _bytes, _positive, _show_s


def occupant_for(doc: dict, base: Path | None, where: str,
                 origins: dict[str, str] | None = None) -> params_stage.Occupant:
    """The scenario's occupant: its file with the [parameters] changes applied (thesis units).

    A bad value is blamed on the file that holds it: the occupant file (or its base), the
    scenario's [parameters] table, or the --set item (origins: see `_apply`)."""
    origins = origins or {}
    name = doc.get("occupant", "default")
    if not isinstance(name, str):
        raise ScenarioError(f"{occ_files.owner('occupant', origins, where)}: occupant = "
                            f"{occ_units._show(name)}: allowed are 'default', 'legs', 'nbdl', 'seated' "
                            "or a parameter file path")
    if name == "default":
        path = occ_files.DEFAULT_FILE
    elif name == "legs":
        path = occ_files.LEGS_FILE
    elif name == "nbdl":   # the default occupant's neck fitted to NBDL 8 g (vom calibrate)
        path = occ_files.DATA / "occupant-50th-male-nbdl.toml"
    elif name == "seated":   # n = 5, hip and knee neutral frames seated (thighs forward)
        path = occ_files.DATA / "occupant-50th-male-seated.toml"
    else:
        path = Path(name)
        if not path.is_absolute() and base is not None:
            path = base / path
        if not path.is_file():
            raise ScenarioError(f"{occ_files.owner('occupant', origins, where)}: occupant = "
                                f"{name!r}: no such parameter file ({path})")
    try:
        odoc, blame = occ_files.read_occupant(path)
    except ParameterError as exc:
        raise ScenarioError(f"{exc} (the occupant of {where})") from None
    changes = doc.get("parameters", {})
    if not isinstance(changes, dict):
        raise ScenarioError(f"{where}: parameters = {occ_units._show(changes)}: a table of "
                            "dotted keys is required")
    blame = dict(blame)
    for key, value in _flatten(changes).items():
        source = occ_files.owner(f"parameters.{key}", origins, f"{where}: [parameters]")
        _set_path(source, odoc, key, value)
        blame[key] = source
    def build() -> bytes:
        try:
            occ = params_stage.occupant_from_dict(odoc, source=str(path), origins=blame)
        except ParameterError as exc:
            text = str(exc)
            if not text.startswith(("--set", where)):
                text += f" (the occupant of {where})"
            raise ScenarioError(text) from None
        return pickle.dumps(occ)

    # each caller its own copy (unpickling is 20x faster than deepcopy)
    return pickle.loads(OCCUPANTS.get(pickle.dumps(odoc), build))


@dataclass
class Scenario:
    """A parsed, checked scenario (SI)."""

    name: str
    title: str
    section: str
    source: str
    path: Path | None
    doc: dict
    occupant: params_stage.Occupant
    duration: float
    timestep: float
    output_interval: float
    camera: str
    comparison: bool
    video: bool
    origins: dict = field(default_factory=dict)  # {dotted key: '--set key=value'}
    # timestep = "auto": the error-controlled steps' tolerance (timestep is then the nominal
    # step, settings.NOMINAL_TIMESTEP); None: fixed steps of timestep
    tolerance: float | None = None

    @property
    def where(self) -> str:
        return str(self.path) if self.path is not None else f"<scenario {self.name}>"


# Largest run `vom run` takes: steps of the VOM (and comparison) integration, each recorded.
MAX_STEPS = 10_000_000
# Memory a run holds per recorded step, estimated (bytes): the VOM and comparison states
# recorded at every step (qpos, qvel, act: ~60 numbers), their per-step results (joint
# quantities, moments per law, energies: ~20 numbers per joint and body...) and the report
# columns. Measured on the side scenario: peak RSS grows by about 9 kB a step (0.1 -> 0.8 s of
# 0.1 ms steps); 16 kB a step leaves a margin for n = 5 occupants and the video.
BYTES_PER_STEP = 16_000


def _origin(key: str, origins: dict[str, str], where: str) -> str:
    """Who wrote a scenario key: its --set item, else the scenario file."""
    return occ_files.owner(key, origins, where)


def from_dict(doc: dict, path: Path | None = None, where: str | None = None,
              origins: dict[str, str] | None = None) -> Scenario:
    """Check a scenario document and return the Scenario (excitation and initial conditions
    are checked when the run is prepared: see `prepare`).

    origins: {dotted key: '--set key=value'} of the values set on the command line (`load`
    passes them), so their errors name the --set item instead of the file."""
    where = where or (str(path) if path is not None else "<scenario>")
    origins = dict(origins or {})
    if not isinstance(doc, dict):
        raise ScenarioError(f"{where}: a TOML table is required")
    unknown = sorted(set(doc) - TOP_KEYS)
    if unknown:
        src = _origin(unknown[0], origins, where)
        raise ScenarioError(f"{src}: unknown key(s) {', '.join(unknown)}; allowed keys are "
                            f"{', '.join(sorted(TOP_KEYS))}")

    def at(key: str) -> str:
        return f"{_origin(key, origins, where)}: {key}"

    for key in ("excitation",):
        if key not in doc:
            raise ScenarioError(f"{where}: missing key '{key}' (the forcing that drives the "
                                f"occupant; kinds: {', '.join(EXCITATIONS)})")
    for key in ("name", "title", "section", "source"):
        if key in doc and not isinstance(doc[key], str):
            raise ScenarioError(f"{at(key)} = {occ_units._show(doc[key])}: text is required")
    base = path.parent if path is not None else None
    occ = occupant_for(doc, base, where, origins)
    duration = _positive(at("duration"), doc.get("duration", "150 ms"), "s")
    raw_step, tolerance = step_mode(doc, lambda key: _origin(key, origins, where))
    timestep = _positive(at("timestep"), raw_step, "s")
    if timestep > duration:
        raise ScenarioError(f"{at('timestep')} = {occ_units._show(doc.get('timestep'))}: "
                            f"allowed range is <= duration ({_show_s(duration)})")
    steps = duration / timestep
    if steps > MAX_STEPS:
        src = origins.get("timestep") or origins.get("duration") or where
        raise ScenarioError(
            f"{src}: duration = {occ_units._show(doc.get('duration', '150 ms'))} with "
            f"timestep = {occ_units._show(doc.get('timestep', '0.1 ms'))}: {steps:.3g} steps; "
            f"allowed at most {MAX_STEPS:.0e} steps (a run records every step: about "
            f"{_bytes(steps * BYTES_PER_STEP)}); shorten the run or take a longer step")
    try:
        from ...report.outputs import check_memory

        check_memory(int(steps * BYTES_PER_STEP),
                     f"{at('duration')} = {occ_units._show(doc.get('duration', '150 ms'))} "
                     f"({steps:.3g} steps of {_show_s(timestep)})")
    except OSError as exc:
        raise ScenarioError(str(exc)) from None
    interval = _positive(at("output_interval"), doc.get("output_interval", "1 ms"), "s")
    shown = occ_units._show(doc.get("output_interval", "1 ms"))
    if not timestep * (1 - 1e-9) <= interval <= duration * (1 + 1e-9):
        raise ScenarioError(f"{at('output_interval')} = {shown}: allowed range is from the "
                            f"timestep ({_show_s(timestep)}) to the duration "
                            f"({_show_s(duration)})")
    ratio = interval / timestep
    if abs(ratio - round(ratio)) > 1e-6 * ratio:
        lo, hi = math.floor(ratio) * timestep, math.ceil(ratio) * timestep
        raise ScenarioError(f"{at('output_interval')} = {shown}: a whole number of timesteps "
                            f"({_show_s(timestep)}) is required, like {_show_s(lo)} or "
                            f"{_show_s(hi)}")
    camera = doc.get("camera", "side")
    if not isinstance(camera, str) or camera not in CAMERAS:
        raise ScenarioError(f"{at('camera')} = {occ_units._show(camera)}: allowed values are "
                            f"{', '.join(CAMERAS)}")
    flags = {}
    for key in ("comparison", "video"):
        value = doc.get(key, True)
        if not isinstance(value, bool):
            raise ScenarioError(f"{at(key)} = {occ_units._show(value)}: allowed values are "
                                "true, false")
        flags[key] = value
    exc = doc["excitation"]
    if not isinstance(exc, dict) or not isinstance(exc.get("kind"), str) \
            or exc.get("kind") not in EXCITATIONS:
        kind = exc.get("kind") if isinstance(exc, dict) else exc
        key = "excitation.kind" if isinstance(exc, dict) else "excitation"
        raise ScenarioError(f"{at(key)} = {occ_units._show(kind)}: allowed values are "
                            f"{', '.join(EXCITATIONS)}")
    name = doc.get("name") or (path.stem if path is not None else "scenario")
    return Scenario(name=name, title=doc.get("title", name), section=doc.get("section", ""),
                    source=doc.get("source", ""), path=path, doc=doc, occupant=occ,
                    duration=duration, timestep=timestep, output_interval=interval,
                    camera=camera, comparison=flags["comparison"], video=flags["video"],
                    origins=origins, tolerance=tolerance)


def load(name_or_path, sets=()) -> Scenario:
    """Read a built-in scenario name or a scenario file, apply --set items, check it."""
    path = resolve(name_or_path)
    try:
        doc = occ_files.read_toml(path)  # parsed once per process while unchanged
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"{path}: cannot read scenario file: not UTF-8 text (byte "
                            f"{exc.start}); TOML files are UTF-8") from None
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise ScenarioError(f"{path}: cannot read scenario file ({exc})") from None
    doc, origins = _apply(doc, sets, where=f"{path}: --set")
    return from_dict(doc, path, origins=origins)
