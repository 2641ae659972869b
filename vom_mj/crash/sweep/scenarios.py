"""What a sweep needs from a scenario: one case ready to roll out (CaseSetup, with the summary
sensors), the built-in scenario `free` (its FreeRelease lives in free.py), the adapter of
vom_mj.crash.scenario's scenarios (LibraryScenario: forced motion, natively in C by
vom.forcing or through the Python mjcb_control), the case-model builders they share (setup_from_occupant, setup_forced,
setup_from_simulation; a cache of occupant specs), the scenario registry (scenario_object)."""

from __future__ import annotations

import contextlib
import dataclasses
import json
import pickle
import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from types import SimpleNamespace

import mujoco
import numpy as np

from ...occupant.kept import Kept, inputs_key


@dataclass
class CaseSetup:
    """One case ready to roll out: a compiled model carrying the summary sensors (see
    add_summary_sensors), its initial full-physics state, the number of steps, and the
    callbacks context for the Python reference path (None on the plugin path)."""

    model: mujoco.MjModel
    state: np.ndarray
    nstep: int
    l_eq: float
    muscles: list[str] = field(default_factory=list)
    callbacks: Callable[[], contextlib.AbstractContextManager] | None = None
    laws: object = None  # physics.Laws of the case (per-law moments after the run)
    path: str = "plugin"
    data: mujoco.MjData | None = None  # an MjData of `model` to roll out on (None: make one)
    forcing: object = None  # the vom_mj.sim.forcing.Forcing the case follows (checked after)
    # error-controlled steps (timestep = "auto"): their tolerance, and the run's end time (s);
    # None: nstep fixed steps through mujoco.rollout
    tolerance: float | None = None
    duration: float | None = None
    # check(rows): raise vom_mj.sim.simulate.SimulationDiverged when the run's full physics
    # states break a condition of the model beyond divergence (a vehicle's contacts too deep)
    check: Callable[[np.ndarray], None] | None = None


SENSOR_PREFIX = "sweep_"


def add_summary_sensors(spec: mujoco.MjSpec) -> None:
    """Sensors the summary reads (computed in C at every step, so rollout records them):
    head angular velocity (head frame) and acceleration (world), head orientation in the
    chest frame, and the neck vector (N-H from N-T: its norm is the neck length)."""
    s = mujoco.mjtSensor
    o = mujoco.mjtObj

    def add(name, kind, objtype, objname, **extra):
        sensor = spec.add_sensor(name=SENSOR_PREFIX + name, type=kind, objtype=objtype,
                                 objname=objname)
        for key, value in extra.items():
            setattr(sensor, key, value)

    add("head_omega", s.mjSENS_GYRO, o.mjOBJ_SITE, "head_com")
    add("head_alpha", s.mjSENS_FRAMEANGACC, o.mjOBJ_BODY, "head")
    add("head_quat", s.mjSENS_FRAMEQUAT, o.mjOBJ_BODY, "head")
    add("head_rel_quat", s.mjSENS_FRAMEQUAT, o.mjOBJ_BODY, "head", reftype=o.mjOBJ_BODY,
        refname="element1")
    # N-H relative to N-T (chest frame): the neck vector, whose norm is the neck length (no
    # tendon: the models leave the drawn one out)
    add("neck_vector", s.mjSENS_FRAMEPOS, o.mjOBJ_SITE, "nh_site", reftype=o.mjOBJ_SITE,
        refname="nt")


def _start(occ, posture, root: int, root_joint: str, equilibrium=None, key: bytes | None = None):
    """(elastic references, qpos, qvel) of a posture, as a Simulation takes them: the
    references are those of `equilibrium` (a posture: a start at rest under gravity, the
    Drive's `references`) when given, else the posture's own (SPEC §4.3: the posture at t = 0
    is the elastic equilibrium). These depend on the tree and the postures only, so they are
    computed on the model vom_mj.model.mjcf.kinematic_model compiles once per tree and shares
    (read-only) with every case that has it. key: the key of the inputs that made the
    postures (the batch path's Forcing.inputs_key: the occupant without its muscles, the
    excitation and [initial] tables...), by which they are kept (STARTS: a sweep over the
    muscles repeats them); None: computed afresh."""
    def compute():
        from ...laws.reference import Layout, References
        from ...model.mjcf import kinematic_model
        from ...sim import state as state_stage
        from ...sim.simulate import kinematic_data

        m = kinematic_model(occ, root=root, root_joint=root_joint)
        d = kinematic_data(m)
        layout = Layout.of(m, occ)
        if equilibrium is not None:
            state_stage.apply(m, d, occ, equilibrium)
            refs = References.of(m, d, layout)
        state_stage.apply(m, d, occ, posture)
        if equilibrium is None:
            refs = References.of(m, d, layout)
        return refs, d.qpos.copy(), d.qvel.copy()

    if key is None:
        return compute()
    return pickle.loads(STARTS.get(inputs_key(key, int(root), str(root_joint)),
                                   lambda: pickle.dumps(compute())))


STARTS = Kept(64)  # _start's (references, qpos, qvel), pickled: each caller its own copy


def setup_from_occupant(occ, posture, duration: float, timestep: float, path: str = "plugin",
                        root: int = 1, root_joint: str = "free", build=None,
                        tolerance: float | None = None) -> CaseSetup:
    """A free-motion case (no forced coordinates) of an occupant from a posture; the elastic
    equilibrium is the starting posture (SPEC §4.3). build: a setup_forced-like builder of
    the plugin path's model (sweep.compiled's; default: this compile). tolerance: run with
    error-controlled steps (timestep is then the first step tried), the plugin path only."""
    if tolerance is not None:
        if path != "plugin":
            raise ValueError(f"timestep = \"auto\": error-controlled steps run in C, on the "
                             f"plugin path only (path = {path!r})")
        fixed = setup_from_occupant(occ, posture, duration, timestep, path, root, root_joint,
                                    build)
        return dataclasses.replace(fixed, tolerance=float(tolerance), duration=float(duration))
    from ...laws.reference import Laws
    from ...model import mjcf as model_stage
    from ...occupant.geometry import muscle_elements
    from ...sim import state as state_stage

    steps = round(duration / timestep)
    if steps < 1:
        raise ValueError(f"duration = {duration!r}: shorter than one step of {timestep!r} s")
    callbacks, laws = None, None
    if path == "reference":
        spec = model_stage.build_spec(occ, root=root, root_joint=root_joint, timestep=timestep,
                                      forces="reference", drawn=False)
        add_summary_sensors(spec)
        m = spec.compile()
        d = mujoco.MjData(m)
        state_stage.apply(m, d, occ, posture)
        laws = Laws(m, occ)
        laws.set_references(d)
        callbacks = laws.install
    elif path == "plugin":
        refs, qpos, qvel = _start(occ, posture, root, root_joint)
        if build is not None:
            from ...model.mjcf import kinematic_model

            return build(occ, refs, qpos, qvel, None, steps, path, timestep=timestep, root=root,
                         root_joint=root_joint, joints=kinematic_model(occ, root=root,
                                                                      root_joint=root_joint))
        spec = model_stage.build_spec(occ, root=root, root_joint=root_joint, timestep=timestep,
                                      forces="plugin", refs=refs, drawn=False)
        add_summary_sensors(spec)
        _add_moment_sensors(spec, occ)
        m = spec.compile()
        d = mujoco.MjData(m)
        d.qpos[:], d.qvel[:] = qpos, qvel  # same joints as the reference-path model
        laws = _LazyLaws(m, occ, refs)
    else:
        raise ValueError(f"path = {path!r}: allowed values are plugin, reference")
    return CaseSetup(model=m, state=full_state(m, d), nstep=steps, l_eq=occ.neck.l_eq,
                     muscles=[name for name, _ in muscle_elements(occ)], callbacks=callbacks,
                     laws=laws, path=path, data=d)


class _LazyLaws:
    """physics.Laws of a plugin-path case, built only if per-law moments are asked for."""

    def __init__(self, m, occ, refs):
        self.args = (m, occ, refs)
        self._laws = None

    def evaluate(self, d):
        if self._laws is None:
            from ...laws.reference import Laws

            self._laws = Laws(*self.args)
        return self._laws.evaluate(d)


FULL = mujoco.mjtState.mjSTATE_FULLPHYSICS


def full_state(m: mujoco.MjModel, d: mujoco.MjData) -> np.ndarray:
    out = np.empty(mujoco.mj_stateSize(m, FULL))
    mujoco.mj_getState(m, d, out, FULL)
    return out


def full_states(m: mujoco.MjModel, start: np.ndarray, time, qpos, qvel, act) -> np.ndarray:
    """Rows of full-physics states at `time` (s) with these qpos, qvel and act, their other
    parts (plugin state and the like) those of the full state `start`."""
    nq, nv, na = m.nq, m.nv, m.na
    rows = np.repeat(np.asarray(start)[None], len(time), axis=0)
    rows[:, 0] = time
    rows[:, 1:1 + nq] = qpos
    rows[:, 1 + nq:1 + nq + nv] = qvel
    rows[:, 1 + nq + nv:1 + nq + nv + na] = act
    return rows


def sensors_at(m: mujoco.MjModel, d: mujoco.MjData, states: np.ndarray, roller) -> np.ndarray:
    """The model's sensors at each full-physics state (rows): one mujoco.rollout call
    (`roller`) of one explicit Euler step from every state. rollout records the sensors of
    the forward dynamics at the state a step starts from, and Euler's step is one evaluation;
    the model's integrator is put back after. d: scratch data of m (overwritten)."""
    integrator = m.opt.integrator
    m.opt.integrator = mujoco.mjtIntegrator.mjINT_EULER
    try:
        _, sensors = roller.rollout(m, d, states, nstep=1)
    finally:
        m.opt.integrator = integrator
    return sensors[:, 0]


class LibraryScenario:
    """Sweep adapter of a vom_mj.crash.scenario scenario (a built-in name or a file): settings are
    its `--set` keys (scenario keys such as duration or excitation.delta_v, or occupant
    parameters such as neck.nt.muscle_bending.level, with units as text: "16 ft*lbf").

    On the plugin path the laws and the forced motion run in C (vom.occupant, vom.forcing:
    no Python callback, so cases run side by side); without vom.forcing, or on the reference
    path, the forcing is vom_mj.sim.forcing's mjcb_control and cases take turns (see run_case)."""

    def hooked(self, path: str) -> bool:
        """Every library scenario is forced: natively on the plugin path when the plugin has
        vom.forcing, else through the Python mjcb_control (a process-global hook)."""
        return path != "plugin" or not native_forcing()

    def __init__(self, name: str):
        self.lib = _library()
        self.name = name

    @staticmethod
    def _set(key: str, value) -> str:
        if isinstance(value, bool):
            text = "true" if value else "false"
        elif isinstance(value, str):
            text = json.dumps(value)  # a TOML basic string
        else:
            text = repr(value)
        return f"{key}={text}"

    def load(self, settings: dict):
        # The sweep needs neither the comparison model nor a video.
        sets = ["comparison=false", "video=false"] + [self._set(k, v) for k, v in settings.items()]
        return self.lib.load(self.name, sets)

    def check(self, settings: dict) -> tuple[str, str] | None:
        errors = (self.lib.ScenarioError, ValueError)
        try:
            self.lib.prepare(self.load(settings))
            return None
        except errors as exc:
            whole = str(exc)
        for key, value in settings.items():  # which one?
            try:
                self.lib.prepare(self.load({key: value}))
            except errors as exc:
                return key, str(exc)
        return next(iter(settings), "set"), whole

    def tolerance(self, settings: dict) -> float | None:
        """The error-controlled steps' tolerance of a case with these settings (None: fixed
        steps), from the scenario file and settings alone (nothing built)."""
        return self.load(settings).tolerance

    def builds_own_model(self, scn) -> bool:
        """Whether the loaded scenario's excitation builds its own model (the vehicle kind:
        its cases are sweep.vehicle's: a start kept, a model compiled once per start)."""
        table = scn.doc.get("excitation")
        return isinstance(table, dict) and table.get("kind") in self.lib.OWN_MODEL

    def setup(self, settings: dict, path: str = "plugin", build=None,
              own_model=None) -> CaseSetup:
        # The scenario's checks and initial posture, without its Simulation; build (default
        # setup_forced: a compile per case) makes the case's model with the forcing tables.
        # own_model(adapter, scenario, path): the case of a scenario whose excitation builds
        # its own model (sweep.vehicle.setup_case; this module cannot import it: it builds
        # on this one).
        from ...model.mjcf import kinematic_model

        doc = self.load(settings)
        if self.builds_own_model(doc):
            if own_model is None:
                raise ValueError(f"scenario {self.name!r}: its excitation builds its own "
                                 "model; its cases are vom_mj.crash.sweep.vehicle's "
                                 "(own_model=vehicle.setup_case)")
            return own_model(self, doc, path)
        prep = self.lib.prepare(doc, simulation=False)
        scn, occ = prep.scenario, prep.scenario.occupant
        options = {"root": 1, "root_joint": "free", **prep.forcing.model_options()}
        # a start at rest under gravity takes the rest solve's elastic references (as the
        # scenario's Simulation does: running._prepare), not the posture's own
        refs, qpos, qvel = _start(occ, prep.posture, options["root"], options["root_joint"],
                                  equilibrium=prep.drive.references,
                                  key=prep.forcing.inputs_key)
        steps = round(scn.duration / scn.timestep)
        auto = {}
        if scn.tolerance is not None:  # timestep = "auto": tables on the variable steps' knots
            from ...sim import adaptive

            if path != "plugin":
                raise ValueError(f"timestep = \"auto\": error-controlled steps run in C, on the "
                                 f"plugin path only (path = {path!r})")
            auto = {"spacing": adaptive.knot_spacing}
        setup = (build or setup_forced)(occ, refs, qpos, qvel, prep.forcing, steps, path,
                                        timestep=scn.timestep,
                                        joints=kinematic_model(occ, **options), **options, **auto)
        if scn.tolerance is None:
            return setup
        return dataclasses.replace(setup, tolerance=float(scn.tolerance),
                                   duration=float(scn.duration))


def setup_from_simulation(sim, forcing, steps: int, path: str = "plugin") -> CaseSetup:
    """A case from a prepared Simulation (its occupant, state, elastic references, forcing):
    the same model rebuilt with the summary sensors, on the plugin or the reference path."""
    from ...sim.forcing import root_element

    jid = mujoco.mj_name2id(sim.m, mujoco.mjtObj.mjOBJ_JOINT, "root_x")
    return setup_forced(sim.occ, sim.laws.refs, sim.d.qpos, sim.d.qvel, forcing, steps, path,
                        timestep=float(sim.m.opt.timestep), joints=sim.m,
                        root=root_element(sim.m), root_joint="bowman" if jid >= 0 else "free")


def setup_forced(occ, refs, qpos, qvel, forcing, steps: int, path: str = "plugin", *,
                 timestep: float, root: int, root_joint: str,
                 joints: mujoco.MjModel, spacing=None) -> CaseSetup:
    """A forced case: the occupant's model with the summary sensors (and, on the plugin path,
    its laws with the elastic references `refs` and the forcing `forcing` in C, tabulated for
    the nstep + 1 steps rollout takes) at the state qpos, qvel (t = 0, on the prescription).
    joints: a compiled model with the same joints (the forced dofs are looked up in it).
    spacing: the native tables' knot spacing (s, or a function of the prescription: as
    model.plugin.add_forcing takes it), default h/2."""
    from ...laws.reference import Laws
    from ...occupant.geometry import muscle_elements

    options = {"root": root, "root_joint": root_joint, "timestep": timestep}
    spec = _case_spec(occ, refs if path == "plugin" else None, path, options)
    native = forcing is not None and path == "plugin" and native_forcing()
    if native:
        # vom.forcing after the occupant's actuator plugin; tables cover the nstep + 1 steps.
        from ...model.plugin import add_forcing

        add_forcing(spec, forcing, horizon=(steps + 1) * timestep, timestep=timestep,
                    model=joints, spacing=spacing)
    m = spec.compile()
    d = mujoco.MjData(m)
    if (m.nq, m.nv) != (joints.nq, joints.nv):
        raise RuntimeError("the rebuilt model does not match the simulation's joints")
    d.qpos[:], d.qvel[:], d.time = qpos, qvel, 0.0
    mujoco.mj_kinematics(m, d)
    laws = Laws(m, occ, refs) if path == "reference" else _LazyLaws(m, occ, refs)
    hooks = []
    if path == "reference":
        hooks.append(laws.install)
    if forcing is not None and not native:
        holder = SimpleNamespace(m=m, d=d)  # what Forcing.install reads of a simulation
        from .stage_table import tabulated

        table = tabulated(forcing, float(m.opt.timestep), steps + 1)
        hooks.append(lambda: table.install(holder))

    @contextlib.contextmanager
    def callbacks():
        with contextlib.ExitStack() as stack:
            for hook in hooks:
                stack.enter_context(hook())
            yield

    return CaseSetup(model=m, state=full_state(m, d), nstep=steps, l_eq=occ.neck.l_eq,
                     muscles=[name for name, _ in muscle_elements(occ)],
                     callbacks=callbacks if hooks else None, laws=laws, path=path, data=d,
                     forcing=forcing)


_SPECS: dict[bytes, mujoco.MjSpec] = {}
_SPECS_LOCK = threading.Lock()


def _case_spec(occ, refs, path: str, options: dict) -> mujoco.MjSpec:
    """A fresh copy of the occupant's spec (model.build_spec: its laws and elastic references
    in the plugin config on the plugin path) with the summary sensors. Building a spec costs
    ~1.5 ms in Python and copying one ~0.03 ms, and the cases of a sweep share a few
    occupants (a muscle level, a stop stiffness), so each distinct one is built once per
    process; the copy is the case's to extend (forcing) and compile."""
    from ...model import mjcf as model_stage

    key = pickle.dumps((occ, refs, path, sorted(options.items())))
    with _SPECS_LOCK:
        base = _SPECS.get(key)
    if base is None:
        base = model_stage.build_spec(occ, forces="plugin" if path == "plugin" else "reference",
                                      refs=refs, drawn=False, **options)
        add_summary_sensors(base)
        if path == "plugin":
            _add_moment_sensors(base, occ)
        with _SPECS_LOCK:
            if len(_SPECS) > 64:
                _SPECS.clear()
            _SPECS[key] = base
    return base.copy()


def _add_moment_sensors(spec: mujoco.MjSpec, occ) -> None:
    """The engine plugin's per-law moment sensors, so plugin-path cases report peak moments
    natively (about 1% of a step; see plugins/README.md)."""
    from ...model.plugin import add_sensors

    add_sensors(spec, occ)


def native_forcing() -> bool:
    """Whether the engine plugin library has the C forced motion (vom.forcing)."""
    try:
        from ...model.plugin import add_forcing  # noqa: F401
    except ImportError:
        return False
    return True


def _free():
    """The built-in `free` (free.py). free.py builds on this module (setup_from_occupant), so
    the registry finds it by name when first asked, as it finds the scenario library."""
    import importlib

    return importlib.import_module(f"{__package__}.free").FreeRelease()


_BUILTINS: dict[str, Callable[[], object]] = {"free": _free}


def is_builtin(name: str) -> bool:
    """Whether `name` is a built-in scenario (not a scenario file)."""
    return name in _BUILTINS or name in builtin_names()


def builtin_names() -> list[str]:
    names = list(_BUILTINS)
    lib = _library()
    if lib is not None and hasattr(lib, "builtin_names"):
        names += [n for n in lib.builtin_names() if n not in names]
    return names


def _library():
    """The scenario library (vom_mj.crash.scenario), or None while it is not there."""
    import importlib

    try:
        return importlib.import_module("vom_mj.crash.scenario")
    except ModuleNotFoundError as exc:
        if exc.name != "vom_mj.crash.scenario":
            raise
        return None


_SCENARIOS: dict[str, object] = {}


def scenario_object(name: str):
    """The sweep adapter of a scenario (cached per process: workers reuse it)."""
    if name not in _SCENARIOS:
        if name in _BUILTINS:
            _SCENARIOS[name] = _BUILTINS[name]()
        else:
            if _library() is None:
                raise ValueError(f"scenario {name!r}: the scenario library is not available")
            _SCENARIOS[name] = LibraryScenario(name)
    return _SCENARIOS[name]
