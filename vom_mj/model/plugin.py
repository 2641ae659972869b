"""The native path: every SPEC §4 joint law as the MuJoCo engine plugin `vom.occupant`.

The C sources are in plugins/occupant/ (plugins/register.c registers both plugins); the
package's build compiles them into vom_mj/libvom_joints.so (setup.py) against the mujoco wheel it
depends on. `load()` (vom_mj.model.registration) registers it with MuJoCo once; it also runs on `import mujoco` through the `mujoco.plugins` entry point, so
any MuJoCo tool started from this environment (python -m mujoco.viewer, mujoco.rollout) knows the
plugin.

One plugin instance covers the whole occupant. It adds every law's generalized force to
qfrc_passive (mjPLUGIN_PASSIVE) and, as an actuator plugin, writes the rates of the Maxwell
muscle forces (act states of actuators `muscle_<element>`, actdim 1) and the dissipated power
(act of actuator `dissipation`, J) into act_dot, so RK4 integrates them with the rest of the state.
Everything it needs is in the MJCF: plugin config attributes (strings of numbers written at full
precision: SI, radians) name the occupant's laws, geometry and elastic references, so the emitted
MJCF is self-contained.

As a sensor plugin (velocity stage) it reports, when asked (`add_plugin(..., sensors=True)` or
`add_sensors`), each joint's per-law moments exactly as the reference `physics.Laws.evaluate`
reports them in JointState.moments, and optionally the joint quantities and their rates, in
sensors `moments_<joint>` and `quantities_<joint>`; `sensor_channels` and `quantity_channels`
read them back from sensordata (mujoco.rollout records it at every step) under the keys of
`results.histories`. Without sensors (the default) the instance skips them at once.

Loading the plugin from C (any program linked with the same MuJoCo release):

    mj_loadPluginLibrary("/path/to/site-packages/vom_mj/libvom_joints.so");  // once, first
    mjModel* m = mj_loadXML("occupant.xml", NULL, error, sizeof(error));   // vom model --forces plugin
    mjData* d = mj_makeData(m);
    while (d->time < 0.2) mj_step(m, d);

`python -c "import vom_mj.model.registration as r; print(r.library_path())"` prints the path. The library is
built for one MuJoCo release (its SONAME carries the full version); `load()` refuses a mismatch.

The same library holds `vom.forcing` (plugins/forcing/): exact forced motion as actuator
forces computed in C at every RK4 stage, so a forced crash runs with no Python callback
(`add_forcing`; see plugins/README.md).
"""

from __future__ import annotations

import base64
import math
import re

import mujoco
import numpy as np

from .registration import PluginError, load

NAME = "vom.occupant"
INSTANCE = "occupant"


def _numbers(values) -> str:
    """Full-precision text of a list of floats (repr round-trips exactly)."""
    floats = [float(v) for v in values]
    bad = next((v for v in floats if not math.isfinite(v)), None)
    if bad is not None:
        raise ValueError(f"plugin config value {bad!r} is not finite")
    return " ".join(map(repr, floats))


def config(occ, refs) -> dict[str, str]:
    """The plugin's config attributes for an occupant and its elastic references
    (vom_mj.laws.reference.References; those of the straight posture:
    vom_mj.model.mjcf.straight_references)."""
    from ..occupant.geometry import geometry

    n = occ.n
    if len(refs.w0) != n - 1 or len(refs.psi0) != n - 1:
        raise ValueError(f"refs: {len(refs.w0)} torso references given for {n - 1} torso joints")
    blocks = list(occ.joints) + [occ.nt, occ.nh, occ.ht]

    def per_block(attr):
        return _numbers(getattr(b, attr) for b in blocks)

    def coeffs(attr):
        return _numbers(x for b in blocks for x in getattr(b, attr))

    def muscles(attr):
        return _numbers(x for b in blocks for mu in [getattr(b, attr)]
                        for x in (mu.a1, mu.a2, mu.a3, mu.level))

    mu = occ.neck.muscle
    cfg = {
        "n": str(n),
        "element_length": _numbers(e.length for e in occ.elements),
        "element_offset": _numbers(e.offset for e in occ.elements),
    }
    for attr in ("stop_front", "stop_back", "stop_side", "stop_twist", "ramp"):
        cfg[attr] = per_block(attr)
    for attr in ("stop_bending_k", "stop_bending_c", "stop_twist_k", "stop_twist_c",
                 "elastic_bending_k", "elastic_bending_c", "elastic_twist_k", "elastic_twist_c"):
        cfg[attr] = coeffs(attr)
    cfg["muscle_bending"] = muscles("muscle_bending")
    cfg["muscle_twist"] = muscles("muscle_twist")
    cfg.update({
        "neck_l_eq": _numbers([occ.neck.l_eq]),
        "neck_k": _numbers(occ.neck.k),
        "neck_c": _numbers(occ.neck.c),
        "neck_muscle": _numbers([mu.a1, mu.a2, mu.a3, mu.level]),
        "slide_origin": _numbers(geometry(occ).s0),
        "ref_w0": _numbers(x for w in refs.w0 for x in w),
        "ref_psi0": _numbers(refs.psi0),
        "ref_s0": _numbers(refs.s0),
        "ref_c0": _numbers(refs.c0),
        "ref_psih0": _numbers([refs.psih0]),
    })
    if any(not j.straight for j in occ.joints):
        # Bowman yaw, pitch, roll (rad) of each torso joint's neutral frame (Joint.neutral);
        # left out when every joint is straight (the plugin's default), so that MJCF is as before
        cfg["neutral"] = _numbers(x for j in occ.joints for x in j.neutral)
    return cfg


def add_plugin(spec: mujoco.MjSpec, occ, refs, sensors: bool = False,
               quantities: bool = False) -> mujoco.MjsPlugin:
    """Configure the plugin on an occupant spec (model.build_spec with forces="plugin"):
    one instance for the whole occupant, a state-only actuator per active Maxwell element
    (`muscle_<element>`, in model.muscle_elements order) and the `dissipation` accumulator.
    sensors: also every joint's per-law moment sensor; quantities: also its joint-quantity
    sensor (add_sensors). Both off by default, so a plain run computes no reports."""
    from ..occupant.geometry import muscle_elements

    load()
    spec.activate_plugin(NAME)
    instance = spec.add_plugin(name=INSTANCE, plugin_name=NAME, active=True)
    instance.config = config(occ, refs)
    for name in [f"muscle_{name}" for name, _ in muscle_elements(occ)] + ["dissipation"]:
        act = spec.add_actuator(name=name, target="neck_x")
        act.trntype = mujoco.mjtTrn.mjTRN_JOINT
        act.gainprm[0] = 0.0
        act.biastype = mujoco.mjtBias.mjBIAS_NONE
        act.actdim = 1
        act.plugin.plugin_name = NAME
        act.plugin.name = INSTANCE
        act.plugin.active = True
        if name == "muscle_neck_length":
            # Same clamp as the reference path: the pull-only force never turns positive.
            # (MuJoCo allows actrange only with dynamics; "user" has no built-in rate, and the
            # plugin's act_dot replaces whatever a global mjcb_act_dyn would return.)
            act.dyntype = mujoco.mjtDyn.mjDYN_USER
            act.actlimited = True
            act.actrange = [-1e12, 0.0]
    if sensors or quantities:
        add_sensors(spec, occ, moments=sensors, quantities=quantities)
    return instance


# ---------------------------------------------------------------------------------------------
# Sensors of vom.occupant: per-joint moments by law, joint quantities and rates

# Per joint kind, in the plugin's order (plugins/occupant/occupant.c, SENSORS): the laws of
# JointState.moments, then JointState.values and JointState.rates (physics.Laws.evaluate).
LAWS = {"torso": ("stop", "twist_stop", "elastic", "elastic_twist", "muscle", "muscle_twist"),
        "nt": ("stop", "elastic", "muscle"), "nh": ("stop", "elastic", "muscle"),
        "ht": ("twist_stop", "elastic_twist", "muscle"), "length": ("kelvin", "muscle")}
VALUES = {"torso": ("R", "Theta", "psi", "S"), "nt": ("R", "Theta", "S"),
          "nh": ("R", "Theta", "S"), "ht": ("psi",), "length": ("l",)}
RATES = {"torso": ("R", "psi", "S"), "nt": ("R", "Theta", "S"), "nh": ("R", "Theta", "S"),
         "ht": ("psi",), "length": ("l",)}
NECK_JOINTS = ("nt", "nh", "ht", "length")
_SENSOR_NAME = re.compile(r"^(?P<prefix>.*?)(?P<what>moments|quantities)_"
                          r"(?P<joint>joint[1-9][0-9]*|nt|nh|ht|length)$")


def joint_names(n: int) -> list[str]:
    """The reported joints of an n-element occupant, in the plugin's order."""
    return [f"joint{i}" for i in range(1, n)] + list(NECK_JOINTS)


def _kind(joint: str) -> str:
    return joint if joint in NECK_JOINTS else "torso"


def _muscle_element(joint: str, law: str) -> str:
    """The Maxwell element (model.muscle_elements name) behind a muscle law of a joint."""
    if joint.startswith("joint"):
        return f"{joint}_{'twist' if law == 'muscle_twist' else 'bending'}"
    return {"nt": "nt_bending", "nh": "nh_bending", "ht": "ht_twist",
            "length": "neck_length"}[joint]


def add_sensors(spec: mujoco.MjSpec, occ, moments: bool = True,
                quantities: bool = False) -> list[str]:
    """Add vom.occupant's sensors to a spec that has the plugin instance (add_plugin): per
    joint (joint1..joint<n-1>, nt, nh, ht, length) `moments_<joint>` (each law's moment, N m,
    N for the length, in LAWS order; an inactive muscle reads 0) and, with quantities,
    `quantities_<joint>` (VALUES then RATES: rad, m, and per second). Velocity stage, so
    mj_forward computes them and rollout records them at every step. Returns the names."""
    names = []
    for joint in joint_names(occ.n):
        for what, on in (("moments", moments), ("quantities", quantities)):
            if on:
                sensor = spec.add_sensor(name=f"{what}_{joint}",
                                         type=mujoco.mjtSensor.mjSENS_PLUGIN)
                sensor.plugin.plugin_name = NAME
                sensor.plugin.name = INSTANCE
                sensor.plugin.active = True
                names.append(sensor.name)
    return names


def _sensors(m: mujoco.MjModel, what: str) -> list[tuple[str, str, int]]:
    """(name prefix, joint, sensordata address) of the model's vom.occupant sensors of one
    kind ("moments" or "quantities"), recognised by name and dimension."""
    out = []
    for i in np.flatnonzero(np.asarray(m.sensor_type) == mujoco.mjtSensor.mjSENS_PLUGIN):
        found = _SENSOR_NAME.match(mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_SENSOR, i) or "")
        if found is None or found["what"] != what:
            continue
        kind = _kind(found["joint"])
        want = len(LAWS[kind]) if what == "moments" else len(VALUES[kind]) + len(RATES[kind])
        if int(m.sensor_dim[i]) == want:
            out.append((found["prefix"], found["joint"], int(m.sensor_adr[i])))
    return out


def _rows(m: mujoco.MjModel, sensordata) -> np.ndarray:
    data = np.asarray(sensordata, dtype=float)
    if data.ndim not in (1, 2) or data.shape[-1] != m.nsensordata:
        raise ValueError(f"sensordata has shape {data.shape}; expected (nsensordata,) or "
                         f"(k, nsensordata) with nsensordata = {m.nsensordata}")
    return data


def sensor_channels(m: mujoco.MjModel, sensordata) -> dict[str, np.ndarray]:
    """Per-joint, per-law moments from the `moments_<joint>` sensors: '<joint>.M_<law>' (the
    keys of results.histories) -> value (N m; N for the length) per row of sensordata: shape
    (k,) for (k, nsensordata), 0-d for one row (nsensordata,). The laws of inactive Maxwell
    elements are left out, as physics.Laws.evaluate leaves them out. {} without the sensors.
    A prefixed occupant's keys start with its prefix."""
    data = _rows(m, sensordata)
    out: dict[str, np.ndarray] = {}
    for prefix, joint, adr in _sensors(m, "moments"):
        for k, law in enumerate(LAWS[_kind(joint)]):
            if law.startswith("muscle"):
                act = f"{prefix}muscle_{_muscle_element(joint, law)}"
                if mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, act) < 0:
                    continue  # inactive element: the plugin reads 0, the reference has no key
            out[f"{prefix}{joint}.M_{law}"] = data[..., adr + k].copy()
    return out


def quantity_channels(m: mujoco.MjModel, sensordata) -> dict[str, np.ndarray]:
    """Joint quantities '<joint>.<name>' (rad, m) and their rates '<joint>.<name>_dot' (per
    second) from the `quantities_<joint>` sensors, named as results.histories names them;
    rows as in sensor_channels."""
    data = _rows(m, sensordata)
    out: dict[str, np.ndarray] = {}
    for prefix, joint, adr in _sensors(m, "quantities"):
        kind = _kind(joint)
        keys = [f"{joint}.{q}" for q in VALUES[kind]] + [f"{joint}.{q}_dot" for q in RATES[kind]]
        for k, key in enumerate(keys):
            out[prefix + key] = data[..., adr + k].copy()
    return out


# ---------------------------------------------------------------------------------------------
# Exact forced motion in C: the plugin vom.forcing (plugins/forcing/forcing.c, same library)

FORCING_NAME = "vom.forcing"
FORCING_INSTANCE = "forcing"
FORCING_PREFIX = "forcing_"
PACK_ABOVE = 16  # longer arrays are written as base64 doubles (exact, compact, fast to read)


def _packed(values) -> str:
    """Exact text of a float array: decimal repr when short, else "base64:" and the base64 of
    its little-endian IEEE-754 doubles (plugins/forcing/arrays.c reads both)."""
    a = np.ascontiguousarray(values, dtype="<f8").ravel()
    if a.size <= PACK_ABOVE:
        return _numbers(a.tolist())
    return "base64:" + base64.b64encode(a.tobytes()).decode("ascii")


def unpack(text: str) -> np.ndarray:
    """The numbers of a config string written by `_packed` or `_numbers`."""
    text = text.strip()
    if text.startswith("base64:"):
        return np.frombuffer(base64.b64decode(text[len("base64:"):]), dtype="<f8").copy()
    return np.array([float(x) for x in text.replace(",", " ").split()])


FORCING_TABLES = ("time", "q", "qdot", "qacc")


def forcing_config(tables, offsets, tolerance: float | None = None,
                   numeric: dict[str, str] | None = None):
    """The config attributes of vom.forcing: `tables` per forced coordinate (actuator order)
    (t, q, qdot, qacc) of equal lengths (SI; one row: constant), `offsets` qpos - q per
    coordinate, `tolerance` of the initial-state check (relative, default 1e-9).
    numeric: {"time": name, "q": ..., "qdot": ..., "qacc": ...}: the tables are not written
    into the config but named as the model's numeric elements ("numeric:<name>", plugins/
    forcing/arrays.c), and (config, {name: the concatenated doubles}) is returned, for the
    caller to put into the model (crash/sweep/compiled.py's templates)."""
    if len(tables) != len(offsets) or not tables:
        raise ValueError(f"forcing config: {len(tables)} tables for {len(offsets)} offsets")
    cols = [[np.asarray(tab[k], dtype=float).ravel() for tab in tables] for k in range(4)]
    for j, tab in enumerate(zip(*cols)):
        if len({c.size for c in tab}) != 1 or tab[0].size < 1:
            raise ValueError(f"forcing config: table {j} has columns of lengths "
                             f"{[c.size for c in tab]}; t, q, qdot, qacc must be equally long")
    cfg = {"knots": " ".join(str(c.size) for c in cols[0])}
    data = {}
    for key, col in zip(FORCING_TABLES, cols):
        values = np.concatenate(col)
        if not np.all(np.isfinite(values)):
            raise ValueError("plugin config: the forcing tables must be finite")
        if numeric is None:
            cfg[key] = _packed(values)
        else:
            data[numeric[key]] = values
            cfg[key] = "numeric:" + numeric[key]
    cfg["qpos_offset"] = _numbers(offsets)
    if tolerance is not None:
        cfg["tolerance"] = _numbers([tolerance])
    return cfg if numeric is None else (cfg, data)


def add_forcing(spec: mujoco.MjSpec, forcing, horizon: float, timestep: float | None = None,
                model: mujoco.MjModel | None = None, sensors: bool = False,
                spacing=None) -> list[str]:
    """Make a spec's forced motion native: one vom.forcing instance and one actuator per forced
    coordinate (`forcing_<name>`: joint transmission on the forced joint, gear 1, no state,
    no limits), whose force is the generalized force giving the prescribed acceleration at every
    RK4 stage, solved in C. The compiled model is then self-contained (MJCF) and runs with no
    Python callback: in mujoco.rollout threads, the viewer, C programs.

    forcing: a vom_mj.sim.forcing.Forcing. horizon: the last time (s) a run will reach (a rollout
    of nstep steps from t = 0 reaches nstep * h); analytic prescriptions are tabulated up to
    it (Forcing.native_tables), tables must cover it. timestep: h (default the spec's).
    model: a compiled model with the same joints (e.g. the one the state was set on) to find
    the forced dofs and offsets; None compiles the spec as it is. Add this after every other
    actuator plugin (model.build_spec adds vom.occupant first). Returns the actuator names.
    The state at t = 0 must be on the prescription (Forcing.initial_posture): the plugin
    warns once per mjData when it is not (vom_mj.sim.simulate raises ForcingError).
    sensors: also an actuator-force sensor `forcing_<name>` per coordinate, so rollout records
    the forcing loads (N, N m: Forcing.force_history's Q_<name>) in its sensor data.
    spacing: the knot spacing (s) of sampled analytic prescriptions, or a function of the
    prescription giving it; default h/2, the stage times of fixed RK4 steps. Variable steps
    (vom_mj.sim.adaptive) meet the knots nowhere in particular, so they take a finer grid
    (adaptive.knot_spacing), over which the linear interpolation stays within
    check_prescription's tolerance."""
    load()
    h = float(timestep if timestep is not None else spec.option.timestep)
    dofs = forcing.dofs(model if model is not None else spec.compile())
    # native_tables samples on a grid of half its step
    tables = forcing.native_tables(horizon, h, spacing)
    spec.activate_plugin(FORCING_NAME)
    instance = spec.add_plugin(name=FORCING_INSTANCE, plugin_name=FORCING_NAME, active=True)
    instance.config = forcing_config(tables, [f.offset for f in dofs])
    names = []
    for f in dofs:
        act = spec.add_actuator(name=FORCING_PREFIX + f.name, target=f.joint)
        act.trntype = mujoco.mjtTrn.mjTRN_JOINT
        act.gear[0] = 1.0
        act.gainprm[0] = 0.0
        act.biastype = mujoco.mjtBias.mjBIAS_NONE
        act.dyntype = mujoco.mjtDyn.mjDYN_NONE
        act.actdim = 0
        act.forcelimited = mujoco.mjtLimited.mjLIMITED_FALSE
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE
        act.plugin.plugin_name = FORCING_NAME
        act.plugin.name = FORCING_INSTANCE
        act.plugin.active = True
        names.append(act.name)
        if sensors:
            spec.add_sensor(name=act.name, type=mujoco.mjtSensor.mjSENS_ACTUATORFRC,
                            objtype=mujoco.mjtObj.mjOBJ_ACTUATOR, objname=act.name)
    return names


def forcing_outputs(m: mujoco.MjModel) -> np.ndarray | None:
    """actuator_force addresses of the native forcing's actuators (forced-coordinate order),
    None when the model has no vom.forcing instance. After mj_forward, d.actuator_force there is
    the generalized force on each forced coordinate (N or N m)."""
    instance = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_PLUGIN, FORCING_INSTANCE)
    if instance < 0:
        return None
    ids = np.flatnonzero(np.asarray(m.actuator_plugin) == instance)
    return np.asarray(m.actuator_outadr)[ids]


# Importing the native path makes the plugin available.
try:
    load()
except PluginError:
    pass  # raised again, with its reason, by the first add_plugin / load call
