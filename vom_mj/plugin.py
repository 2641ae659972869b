"""The native path: every SPEC §4 joint law as the MuJoCo engine plugin `vom.occupant`.

The C source is plugins/vom_joints.c; the package's build compiles it into
vom_mj/libvom_joints.so (setup.py) against the mujoco wheel it depends on. `load()` registers it
with MuJoCo once; it also runs on `import mujoco` through the `mujoco.plugins` entry point, so
any MuJoCo tool started from this environment (python -m mujoco.viewer, mujoco.rollout) knows the
plugin.

One plugin instance covers the whole occupant. It adds every law's generalized force to
qfrc_passive (mjPLUGIN_PASSIVE) and, as an actuator plugin, writes the rates of the Maxwell
muscle forces (act states of actuators `muscle_<element>`, actdim 1) and the dissipated power
(act of actuator `dissipation`, J) into act_dot, so RK4 integrates them with the rest of the state.
Everything it needs is in the MJCF: plugin config attributes (strings of numbers written at full
precision: SI, radians) name the occupant's laws, geometry and elastic references, so the emitted
MJCF is self-contained.

Loading the plugin from C (any program linked with the same MuJoCo release):

    mj_loadPluginLibrary("/path/to/site-packages/vom_mj/libvom_joints.so");  // once, first
    mjModel* m = mj_loadXML("occupant.xml", NULL, error, sizeof(error));   // vom model --forces plugin
    mjData* d = mj_makeData(m);
    while (d->time < 0.2) mj_step(m, d);

`python -c "import vom_mj.plugin as p; print(p.library_path())"` prints the path. The library is
built for one MuJoCo release (its SONAME carries the full version); `load()` refuses a mismatch.
"""

from __future__ import annotations

import math
import re
import threading
from pathlib import Path

import mujoco

NAME = "vom.occupant"
INSTANCE = "occupant"
LIBRARY = "libvom_joints.so"

_lock = threading.Lock()
_loaded: str | None = None


class PluginError(RuntimeError):
    """The plugin library is missing, stale, or built for another MuJoCo."""


def library_path() -> Path:
    """Where the package build puts the compiled plugin."""
    return Path(__file__).with_name(LIBRARY)


def linked_mujoco(path: Path) -> str | None:
    """The MuJoCo release a plugin library was linked against (from its libmujoco.so.X
    dependency), read without loading it."""
    found = re.search(rb"libmujoco\.so\.(\d+\.\d+\.\d+)", path.read_bytes())
    return found.group(1).decode() if found else None


def load() -> str:
    """Register the plugin with MuJoCo (idempotent, thread-safe); return the library path."""
    global _loaded
    with _lock:
        if _loaded is not None:
            return _loaded
        path = library_path()
        if not path.exists():
            raise PluginError(f"{path}: the plugin library is not built; reinstall the package "
                              "(pip install -e .) to compile plugins/vom_joints.c")
        built, running = linked_mujoco(path), mujoco.mj_versionString()
        if built != running:
            raise PluginError(f"{path} was built for MuJoCo {built} but MuJoCo {running} is "
                              "running; reinstall the package to rebuild it")
        mujoco.mj_loadPluginLibrary(str(path))
        _loaded = str(path)
        return _loaded


def _numbers(values) -> str:
    """Full-precision text of a list of floats (repr round-trips exactly)."""
    out = []
    for v in values:
        v = float(v)
        if not math.isfinite(v):
            raise ValueError(f"plugin config value {v!r} is not finite")
        out.append(repr(v))
    return " ".join(out)


def _straight_references(occ):
    """Elastic references of the straight reference posture (qpos0)."""
    from . import model as model_stage
    from .physics import Layout, References

    m = model_stage.build_model(occ, forces="reference")
    d = mujoco.MjData(m)
    return References.of(m, d, Layout.of(m, occ))


def config(occ, refs=None) -> dict[str, str]:
    """The plugin's config attributes for an occupant and its elastic references
    (physics.References; None: those of the straight reference posture)."""
    from .model import geometry

    if refs is None:
        refs = _straight_references(occ)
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
    return cfg


def add_plugin(spec: mujoco.MjSpec, occ, refs=None) -> mujoco.MjsPlugin:
    """Configure the plugin on an occupant spec (model.build_spec with forces="plugin"):
    one instance for the whole occupant, a state-only actuator per active Maxwell element
    (`muscle_<element>`, in model.muscle_elements order) and the `dissipation` accumulator."""
    from .model import muscle_elements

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
    return instance


# Importing the native path makes the plugin available.
try:
    load()
except PluginError:
    pass  # raised again, with its reason, by the first add_plugin / load call
