"""Sweeps that compile once: one compiled model per structure, each case's laws and forcing
written into it instead of a compile.

What a case changes splits in two. The structure (the tree, masses, inertias, joint points,
neutral frames, which Maxwell elements are active, the forced coordinates, the number of
table knots, the step, the sensors) is the compiled model; everything else a sweep varies
(the laws' coefficients, muscle levels, stop angles, elastic references, the forcing tables of
a pulse) lives only in the two plugins' config (vom.occupant, vom.forcing), which they read
into their own memory. So each thread keeps, per structure, one compiled model and one MjData
(a Template): a case writes its config text into the model's `plugin_attr` (every attribute
in a slot padded with spaces to a width fixed by its count of numbers, so any value fits)
with a new `revision`, its forcing tables as doubles into the model's numeric elements
(`forcing_time`, `forcing_q`, `forcing_qdot`, `forcing_qacc`, which the config names as
"numeric:<name>": no text is built or decoded for them), and `mj_resetData` makes both plugins
read it again (their reset re-reads the whole config when the revision changed: plugins/
occupant/occupant.c vom_reset, plugins/forcing/forcing.c forcing_reset). No spec, no
compile, no MjData per case.

The structure key is the occupant with every law-only field blanked (so any field that is not
a law coefficient, known or added later, keys a new model: never a wrong one), the model
options, the forced coordinates, the count of numbers of every config attribute and the
size of every table.
tests/test_sweep_compile_once.py holds the tables of both ways equal, bit for bit.

A template is the thread's: the CaseSetup it returns is valid until that thread's next case of
the same structure (run_case runs, checks and summarises a case before the next one).
"""

from __future__ import annotations

import contextlib
import pickle
import threading
from collections import OrderedDict

import mujoco
import numpy as np

from ...occupant.kept import Kept, inputs_key
from .scenarios import CaseSetup, _case_spec, _LazyLaws, full_state, native_forcing

# The plugins' config attributes in the order MuJoCo stores them (the plugins' kAttributes:
# plugins/occupant/occupant.c, plugins/forcing/forcing.c); Template checks the order.
OCCUPANT_ATTRIBUTES = (
    "n", "prefix", "element_length", "element_offset",
    "stop_front", "stop_back", "stop_side", "stop_twist", "ramp",
    "stop_bending_k", "stop_bending_c", "stop_twist_k", "stop_twist_c",
    "elastic_bending_k", "elastic_bending_c", "elastic_twist_k", "elastic_twist_c",
    "muscle_bending", "muscle_twist",
    "neck_l_eq", "neck_k", "neck_c", "neck_muscle", "slide_origin",
    "ref_w0", "ref_psi0", "ref_s0", "ref_c0", "ref_psih0", "neutral", "revision",
)
FORCING_ATTRIBUTES = ("knots", "time", "q", "qdot", "qacc", "qpos_offset", "tolerance",
                      "revision")
NUMBER_WIDTH = 25     # characters per number of a decimal attribute (repr of a double: <= 24)
REVISION_WIDTH = 20   # characters of the revision slot
TEMPLATES_PER_THREAD = 8

_state = {"on": True}
_local = threading.local()


@contextlib.contextmanager
def compile_per_case():
    """Within the block (process-wide: every thread), sweep cases compile their own model as
    before (the independent answer the tests and scripts/bench_sweep.py compare with)."""
    was = _state["on"]
    _state["on"] = False
    try:
        yield
    finally:
        _state["on"] = was


def enabled(path: str) -> bool:
    """Whether cases on this force path are compiled once (the plugin path with native
    forcing; the reference path and Python forcing hooks compile per case)."""
    return _state["on"] and path == "plugin" and native_forcing()


def _slot_width(text: str) -> int:
    t = text.strip()
    if t.startswith("base64:"):
        return len(t)
    return max(len(t), NUMBER_WIDTH * len(t.split()))


def _shape(cfg: dict[str, str]) -> tuple:
    return tuple((k, _slot_width(v)) for k, v in sorted(cfg.items()))


def structure_key(occ, options: dict, forcing_names: tuple, shapes: tuple) -> bytes:
    """What the compiled model depends on: the occupant's structure (occupant.geometry.
    structure: without its law-only fields, with which Maxwell elements are active), the model
    options, the forced coordinates and the config attributes' widths."""
    from ...occupant.geometry import structure

    return pickle.dumps((structure(occ), sorted(options.items()), forcing_names, shapes))


# The numeric elements of a template that hold the forcing tables (vom.forcing's time, q,
# qdot, qacc: each the concatenation over the forced coordinates, in actuator order).
NUMERIC = {"time": "forcing_time", "q": "forcing_q", "qdot": "forcing_qdot",
           "qacc": "forcing_qacc"}


def forcing_tables(forcing, joints: mujoco.MjModel, steps: int, timestep: float,
                   spacing=None) -> tuple[dict[str, str], dict[str, np.ndarray]]:
    """vom.forcing's config for `steps` + 1 steps of h and its tables: (config, tables by
    numeric element name). The tables are model.plugin.add_forcing's (its default sampling:
    analytic prescriptions at the stage times k h/2), except that a table whose q, qdot and
    qacc are each constant is one row: the plugin's interpolation v_i + w (v_(i+1) - v_i) of
    a constant column is v_0 + 0.0 at every time, which is the row (side impacts hold five of
    their six forced coordinates: the tables shrink sixfold). The config names them as
    "numeric:<name>" (plugins/forcing/arrays.c); its knots give each coordinate's rows.
    spacing: knots every `spacing` s instead, or spacing(p) s for prescription p
    (error-controlled steps: adaptive.knot_spacing, as add_forcing takes it)."""
    from ...model.plugin import forcing_config as config

    offsets = [f.offset for f in forcing.dofs(joints)]

    def make():
        tables = [_one_row(t)
                  for t in forcing.native_tables((steps + 1) * timestep, timestep, spacing)]
        cfg, numeric = config(tables, offsets, numeric=NUMERIC)
        for data in numeric.values():
            data.setflags(write=False)  # shared by the cases that keep them (TABLES)
        return cfg, numeric

    if forcing.inputs_key is None:
        return make()
    spacing_key = spacing if spacing is None or not callable(spacing) else \
        f"{spacing.__module__}.{spacing.__qualname__}"
    cfg, numeric = TABLES.get(inputs_key(forcing.inputs_key, offsets, int(steps),
                                         float(timestep), spacing_key), make)
    return dict(cfg), numeric


# A sweep's forcing tables, kept by the inputs their forcing was made from (Forcing.
# inputs_key: a sweep over the muscles repeats its excitation, and its tables, every case);
# each caller gets its own config, and the tables read-only (Template copies them in).
TABLES = Kept(16)


def _one_row(table: tuple) -> tuple:
    t, *cols = (np.asarray(c, dtype=float) for c in table)
    if t.size < 2 or any(c.size != t.size or not np.all(c == c[0]) for c in cols):
        return table
    return (t[:1].copy(), *(c[:1] + 0.0 for c in cols))


def _padded(cfg: dict[str, str], shapes: dict[str, int], revision: str) -> dict[str, str]:
    out = {k: v.strip().ljust(shapes[k]) for k, v in cfg.items()}
    out["revision"] = revision.ljust(REVISION_WIDTH)
    return out


class Template:
    """One compiled model of a structure and one MjData of it (this thread's), with the byte
    ranges of both plugins' config slots in m.plugin_attr."""

    def __init__(self, spec: mujoco.MjSpec, configs: dict[str, dict[str, str]],
                 tables: dict[str, np.ndarray]):
        self.shapes = {name: dict(_shape(cfg)) for name, cfg in configs.items()}
        self.revision = 0
        padded = {name: _padded(cfg, self.shapes[name], self._revision())
                  for name, cfg in configs.items()}
        for p in spec.plugins:
            if p.name in padded:
                p.config = padded[p.name]
        for name, data in tables.items():
            spec.add_numeric(name=name, data=data)
        self.m = spec.compile()
        self.d = mujoco.MjData(self.m)
        self.regions = {name: self._region(name, padded[name]) for name in padded}
        self.tables = {}  # numeric element name: its slice of m.numeric_data
        for name in tables:
            k = mujoco.mj_name2id(self.m, mujoco.mjtObj.mjOBJ_NUMERIC, name)
            adr = int(self.m.numeric_adr[k])
            self.tables[name] = slice(adr, adr + int(self.m.numeric_size[k]))

    def _revision(self) -> str:
        return f"r{self.revision}"

    def _region(self, name: str, padded: dict[str, str]) -> tuple[int, int, tuple]:
        """(start, end, attribute order) of instance `name`'s attributes in plugin_attr; checks
        that each holds what was written (the plugins' attribute order)."""
        order = OCCUPANT_ATTRIBUTES if name == "occupant" else FORCING_ATTRIBUTES
        instance = mujoco.mj_name2id(self.m, mujoco.mjtObj.mjOBJ_PLUGIN, name)
        raw = self.m.plugin_attr.tobytes()
        start = pos = int(self.m.plugin_attradr[instance])
        for attr in order:
            end = raw.index(b"\0", pos)
            if raw[pos:end].decode() != padded.get(attr, ""):
                raise RuntimeError(f"plugin instance {name!r}: config '{attr}' is not where "
                                   "the plugin's attribute order puts it; update "
                                   "vom_mj/crash/sweep/compiled.py's attribute lists")
            pos = end + 1
        return start, pos, order

    def write(self, configs: dict[str, dict[str, str]], tables: dict[str, np.ndarray]) -> None:
        """Write a case's configs and tables into the model (same shapes) and reset the data,
        which makes the plugins read them."""
        self.revision += 1
        rev = self._revision()
        attr = self.m.plugin_attr
        for name, cfg in configs.items():
            start, end, order = self.regions[name]
            padded = _padded(cfg, self.shapes[name], rev)
            text = b"\0".join(padded.get(a, "").encode() for a in order) + b"\0"
            if len(text) != end - start:
                raise RuntimeError(f"plugin instance {name!r}: the case's config does not fit "
                                   "the template (a structure key missed a change)")
            attr[start:end] = np.frombuffer(text, dtype=np.int8)
        if tables.keys() != self.tables.keys():
            raise RuntimeError("the case's tables are not the template's (a structure key "
                               "missed a change)")
        for name, data in tables.items():
            where = self.tables[name]
            if data.size != where.stop - where.start:
                raise RuntimeError(f"numeric element {name!r}: a table of {data.size} values "
                                   "does not fit the template (a structure key missed a change)")
            self.m.numeric_data[where] = data
        mujoco.mj_resetData(self.m, self.d)


def config_shapes(configs: dict[str, dict[str, str]], tables: dict[str, np.ndarray]) -> tuple:
    """The widths of every config attribute and the size of every table: what a template's
    slots hold (part of its key)."""
    return (tuple((k, _shape(c)) for k, c in configs.items())
            + tuple((name, data.size) for name, data in tables.items()))


def template(key: bytes, build, configs: dict[str, dict[str, str]],
             tables: dict[str, np.ndarray]) -> Template:
    """This thread's template kept by `key` (build(): a new one, made with these configs and
    tables), with the case's configs and tables written into it when it was made before."""
    cache = getattr(_local, "templates", None)
    if cache is None:
        cache = _local.templates = OrderedDict()
    found = cache.get(key)
    if found is not None:
        cache.move_to_end(key)
        found.write(configs, tables)
        return found
    found = cache[key] = build()
    if len(cache) > TEMPLATES_PER_THREAD:
        cache.popitem(last=False)
    return found


def setup_forced_once(occ, refs, qpos, qvel, forcing, steps: int, path: str = "plugin", *,
                      timestep: float, root: int, root_joint: str,
                      joints: mujoco.MjModel, spacing=None) -> CaseSetup:
    """scenarios.setup_forced on the plugin path (forcing None or native), from this thread's
    template of the case's structure: the same model and state, with no compile."""
    from ...model.plugin import add_forcing, config
    from ...occupant.geometry import muscle_elements

    if path != "plugin":
        raise ValueError("compiled once: the plugin path only")
    options = {"root": root, "root_joint": root_joint, "timestep": timestep}
    configs = {"occupant": config(occ, refs)}
    tables: dict[str, np.ndarray] = {}
    if forcing is not None:
        configs["forcing"], tables = forcing_tables(forcing, joints, steps, timestep, spacing)
    names = tuple(forcing.names) if forcing is not None else ()
    key = structure_key(occ, options, names, config_shapes(configs, tables))

    def build():
        spec = _case_spec(occ, refs, path, options)
        if forcing is not None:
            add_forcing(spec, forcing, horizon=(steps + 1) * timestep, timestep=timestep,
                        model=joints, spacing=spacing)
        return Template(spec, configs, tables)

    tpl = template(key, build, configs, tables)
    m, d = tpl.m, tpl.d
    if (m.nq, m.nv) != (joints.nq, joints.nv):
        raise RuntimeError("the compiled model does not match the simulation's joints")
    d.qpos[:], d.qvel[:], d.time = qpos, qvel, 0.0
    return CaseSetup(model=m, state=full_state(m, d), nstep=steps, l_eq=occ.neck.l_eq,
                     muscles=[name for name, _ in muscle_elements(occ)], callbacks=None,
                     laws=_LazyLaws(m, occ, refs), path=path, data=d, forcing=forcing)


def templates_here() -> int:
    """The templates this thread holds (for tests and the benchmark)."""
    return len(getattr(_local, "templates", ()))
