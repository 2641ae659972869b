"""Sweeps that compile once (vom_mj.crash.sweep.compiled) against the independent answer, the
same sweep with a compile per case: the tables are equal byte for byte on the library
scenarios sweeps use, a reused model has the structure of the case's own compile, and the
structure key separates what changes the model from what the plugins read."""

from __future__ import annotations

import copy
import pathlib
import threading
import tomllib

import mujoco
import numpy as np
import pytest

from vom_mj.crash import sweep as sw
from vom_mj.crash.sweep import compiled

EXAMPLES = pathlib.Path(__file__).resolve().parent.parent / "examples" / "sweeps"


def _sweep(name: str, samples: int, duration: float = 0.03) -> sw.Sweep:
    doc = tomllib.loads((EXAMPLES / name).read_text())
    doc.setdefault("set", {})["duration"] = duration
    if doc.get("method") == "random":
        doc["samples"] = samples
    return sw.parse_sweep(doc, base=EXAMPLES)


def _table(sweep: sw.Sweep, out: pathlib.Path, threads: int) -> bytes:
    w = sw.run_sweep(sweep, out, threads=threads, progress=False)
    assert w.failed == 0
    return out.read_bytes()


@pytest.mark.parametrize("name,samples,threads", [
    ("side-200.toml", 10, 2),          # delta-v, pulse, two muscle levels (4 structures)
    ("side-stops-random.toml", 6, 1),  # side-no-elastic: stop stiffness, pulse, N-H level
    ("free-200.toml", 10, 2),          # free release: n 2 or 3, stops, levels, posture
    ("side-muscle-grid.toml", 0, 1),   # a grid, per-law moments by the reference laws
    ("sled-pulse.toml", 4, 2),         # vehicle-driven: pulse length, two muscle levels
])
def test_table_equals_compile_per_case(tmp_path, name, samples, threads):
    sweep = _sweep(name, samples)
    once = _table(sweep, tmp_path / "once.csv", threads)
    with compiled.compile_per_case():
        each = _table(sweep, tmp_path / "each.csv", threads)
    rows = once.count(b"\n") - 1
    print(f"{name}: {rows} cases, tables of {len(once)} bytes equal: {once == each}")
    assert rows == sweep.size
    assert once == each


# what differs by design: the plugin config, and the template's numeric elements holding the
# forcing tables (a compile per case writes the tables into the config) with their names,
# which move the other names' addresses (name_*adr)
_NOT_COMPARED = ("plugin_attr", "npluginattr", "plugin_attradr", "nbuffer", "signature",
                 "nnumeric", "nnumericdata", "names", "nnames", "names_map", "nnames_map")


def _fields(m: mujoco.MjModel) -> dict[str, np.ndarray]:
    out = {}
    for name in dir(m):
        if name.startswith(("_", "numeric_", "name_")) or name in _NOT_COMPARED:
            continue
        value = getattr(m, name)
        if isinstance(value, np.ndarray):
            out[name] = value.copy()
        elif isinstance(value, (int, float)):
            out[name] = np.asarray(value)
    opt = m.opt
    out["opt"] = np.array([opt.timestep, opt.integrator, *opt.gravity])
    return out


def test_reused_model_has_the_case_structure():
    """A case that runs on another case's template: every model array but the plugin config
    and the tables' numeric elements equals that of the case's own compile, and so do its
    initial state and its config."""
    sweep = _sweep("side-200.toml", 40)
    adapter = sw.scenario_object(sweep.scenario)
    keys, reused = [], 0
    for i in range(12):
        before = compiled.templates_here()
        once = adapter.setup(sweep.settings(i), build=compiled.setup_forced_once)
        reused += compiled.templates_here() == before
        own = adapter.setup(sweep.settings(i))
        a, b = _fields(once.model), _fields(own.model)
        assert a.keys() == b.keys()
        for name in a:
            assert np.array_equal(a[name], b[name]), name
        np.testing.assert_array_equal(once.state, own.state)
        keys.append(i)
    print(f"12 cases, {reused} on a template made by an earlier case")
    assert reused >= 8


def _read_config(m: mujoco.MjModel, name: str, attrs) -> dict[str, str]:
    raw = m.plugin_attr.tobytes()
    pos = int(m.plugin_attradr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_PLUGIN, name)])
    out = {}
    for attr in attrs:
        end = raw.index(b"\0", pos)
        out[attr] = raw[pos:end].decode().strip()
        pos = end + 1
    return out


def test_written_config_reads_as_the_case_config():
    """The numbers in the template's slots after a case is written are that case's config
    (model.plugin.config, unpadded), parsed as floats: equal to the last bit."""
    from vom_mj.model.plugin import unpack

    sweep = _sweep("side-200.toml", 40)
    adapter = sw.scenario_object(sweep.scenario)
    for i in (0, 1, 2, 3):
        once = adapter.setup(sweep.settings(i), build=compiled.setup_forced_once)
        own = adapter.setup(sweep.settings(i))
        for name, attrs in (("occupant", compiled.OCCUPANT_ATTRIBUTES),
                            ("forcing", compiled.FORCING_ATTRIBUTES)):
            got = _read_config(once.model, name, attrs)
            want = _read_config(own.model, name, attrs)
            for attr in attrs:
                if attr == "revision":
                    continue
                if attr in ("knots", "time", "q", "qdot", "qacc") and name == "forcing":
                    continue  # constant tables are one row here (test_one_row_tables)
                if attr == "prefix":
                    assert got[attr] == want[attr]
                    continue
                np.testing.assert_array_equal(unpack(got[attr]) if got[attr] else [],
                                              unpack(want[attr]) if want[attr] else [],
                                              err_msg=f"{name}.{attr}")


def test_one_row_tables():
    """A constant forcing column is one row, with the value the interpolation gives (v + 0.0);
    a moving one keeps every knot."""
    t = np.arange(5) * 0.5e-4
    moving = (t, t * 2, np.full(5, 2.0), np.zeros(5))
    held = (t, np.full(5, -0.0), np.zeros(5), np.zeros(5))
    assert compiled._one_row(moving) is moving
    row = compiled._one_row(held)
    assert [c.size for c in row] == [1, 1, 1, 1]
    assert np.signbit(row[1][0]) == np.signbit(-0.0 + 0.0 * 0.5)


def test_structure_key():
    """Law coefficients and muscle levels between nonzero values keep the key; geometry, a
    muscle switched on or off, the step, the root and the config widths change it."""
    from vom_mj.occupant import parameters as params

    occ = params.default_occupant()
    opts = {"root": 1, "root_joint": "free", "timestep": 1e-4}

    def key(o, **kw):
        return compiled.structure_key(o, {**opts, **kw}, (), ())

    base = key(occ)
    laws = copy.deepcopy(occ)
    laws.nt.stop_bending_k = [2 * c for c in laws.nt.stop_bending_k]
    laws.neck.k = [3 * c for c in laws.neck.k]
    laws.joints[0].stop_front *= 1.1
    assert key(laws) == base
    on = copy.deepcopy(occ)
    on.nt.muscle_bending.level = 5.0
    on2 = copy.deepcopy(on)
    on2.nt.muscle_bending.level = 9.0
    assert key(on) != base and key(on) == key(on2)
    heavy = copy.deepcopy(occ)
    heavy.head.mass *= 1.01
    assert key(heavy) != base
    assert key(occ, timestep=2e-4) != base
    assert key(occ, root_joint="bowman") != base
    assert compiled.structure_key(occ, opts, (), (("occupant", (("n", 25),)),)) != base


def test_templates_are_per_thread():
    """Each thread compiles its own template (it writes its model's config), once per
    structure: two structures on two threads are four compiles, whatever the case count."""
    sweep = _sweep("side-200.toml", 40)
    counts = {}

    def work(tag, cases):
        for i in cases:
            row = sw.run_case(sweep, i)
            assert row["status"] == "ok"
        counts[tag] = compiled.templates_here()

    levels = [sweep.case(i)["neck.nt.muscle_bending.level"] == 0.0 for i in range(40)]
    pick = [i for i in range(40) if levels[i]][:3] + [i for i in range(40) if not levels[i]][:3]
    threads = [threading.Thread(target=work, args=(k, pick)) for k in range(2)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    print(f"templates per thread: {counts}")
    assert all(2 <= c <= 4 for c in counts.values())
