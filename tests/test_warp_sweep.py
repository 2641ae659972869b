"""`vom sweep --engine warp` (vom_mj.crash.sweep.warp_engine) against the CPU engine.

On Warp's CPU device: a small grid of free-occupant cases (two model structures, so two
batches, each world with its own head roll rate) gives the local engine's table, same columns
in the same order, same cases, statuses and inputs, and every output within a float32
tolerance (MuJoCo Warp 4.0.0 is float32 only, so the issue's 1e-8 is out of reach; measured:
1.1e-6 of each column's scale) that is far below how much the outputs differ between cases,
so a world run with another world's parameters fails it. Blocks of fewer worlds give the
same rows. --precision float64 (CPU MuJoCo with the laws as the Warp kernels) gives the local
table to 1e-8 (measured: 5.6e-16). What the engine cannot run is refused before --out is touched. A GPU run is
skipped (with the reason) where there is no CUDA device.
"""

from __future__ import annotations

import csv
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest
from click.testing import CliRunner

from vom_mj.cli import main
from vom_mj.crash import sweep as sw
from vom_mj.crash.sweep.command import sweep_identity
from vom_mj.crash.sweep.table import TableWriter
from vom_mj.crash.sweep.warp_engine import run_warp
from vom_mj.model import registration

wp = pytest.importorskip("warp", reason="warp-lang is not installed (the test extra has it)")
pytest.importorskip("mujoco_warp", reason="mujoco-warp is not installed (the test extra has it)")
wp.config.quiet = True

pytestmark = pytest.mark.skipif(not registration.library_path().exists(),
                                reason="the engine plugin library is not built (make plugins)")

GRID = """scenario = "free"
method = "grid"
[set]
duration = 0.01
[parameters]
muscle_level = { values = [0.0, 1.0] }
head_roll_rate = { low = 20.0, high = 40.0, num = 2 }
"""
RTOL = 2e-5   # of each output column's largest magnitude over the cases (float32 MuJoCo Warp)
ATOL = 1e-9   # SI units: outputs that are zero but for rounding (a neck that never compresses)
STEP = 1e-4   # s, the free scenario's step


def read_table(path: Path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def numeric_columns(rows: list[dict]) -> dict[str, np.ndarray]:
    """The output columns as numbers (an empty cell, an output a case does not have: NaN)."""
    out = {}
    for key in rows[0]:
        if key in ("case", "status", "reason") or key.startswith("in."):
            continue
        out[key] = np.array([float(r[key]) if r[key] else np.nan for r in rows])
    return out


@pytest.fixture(scope="module")
def tables(tmp_path_factory):
    """The grid's table from the local engine (API) and from the warp engine (the CLI)."""
    tmp = tmp_path_factory.mktemp("warp_sweep")
    spec = tmp / "grid.toml"
    spec.write_text(GRID)
    sw.run_sweep(sw.load_sweep(spec), tmp / "local.csv", threads=1, progress=False)
    res = CliRunner().invoke(main, ["sweep", str(spec), "--engine", "warp", "--out",
                                    str(tmp / "warp.csv")])
    assert res.exit_code == 0, res.output
    return spec, read_table(tmp / "local.csv"), read_table(tmp / "warp.csv")


def test_warp_table_equals_the_local_engine(tables):
    _, local, warp = tables
    assert list(warp[0]) == list(local[0])           # the same columns in the same order
    assert len(warp) == len(local) == 4
    for a, b in zip(local, warp):
        assert {k: v for k, v in a.items() if k in ("case", "status", "reason")
                or k.startswith("in.")} == \
            {k: v for k, v in b.items() if k in ("case", "status", "reason")
             or k.startswith("in.")}
        assert b["status"] == "ok"
    a, b = numeric_columns(local), numeric_columns(warp)
    assert len(a) > 20
    worst = 0.0
    for key in a:
        assert np.array_equal(np.isnan(a[key]), np.isnan(b[key])), key   # the same cells empty
        have = ~np.isnan(a[key])
        if not have.any():
            continue
        diff = np.max(np.abs(a[key][have] - b[key][have]))
        if key.startswith("t_peak."):
            # a peak's time: float32 may move a flat peak by a step of the run
            assert diff <= STEP * 1.001, (key, a[key], b[key])
            continue
        err = max(diff - ATOL, 0.0) / max(np.max(np.abs(a[key][have])), 1e-300)
        worst = max(worst, err)
        assert err <= RTOL, (key, a[key], b[key])
    print(f"warp vs local engine: largest difference {worst:.2g} of a column's scale")


def test_summary_of_a_trajectory_is_run_cases_row():
    """The engine's summary (warp_engine._row: the recorded states set into the plugin-path
    model, the sensors from one-step rollouts) given the local engine's own trajectory gives
    run_case's row exactly: every difference between the tables is the Warp run's."""
    from mujoco import rollout

    from vom_mj.crash.sweep import cases, warp_engine

    s = sw.parse_sweep({"scenario": "free", "set": {"duration": 0.02},
                        "parameters": {"muscle_level": {"values": [0.7]},
                                       "stop_scale": {"values": [0.6]}}})
    want = cases.run_case(s, 0)
    setup = cases._setup_case(s, 0, "plugin")
    m = setup.model
    m.opt.disableflags |= cases._RUN_FLAGS
    states, _ = rollout.rollout(m, mujoco.MjData(m), setup.state[None], nstep=setup.nstep)
    traj = np.vstack([setup.state[None], states[0]])
    q, v = traj[:, 1:1 + m.nq], traj[:, 1 + m.nq:1 + m.nq + m.nv]
    a = traj[:, 1 + m.nq + m.nv:1 + m.nq + m.nv + m.na]
    got = warp_engine._row(s, 0, q, v, a)
    assert want["status"] == "ok" and got == want
    assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4   # the template is as it was
    # and a trajectory that is not the case's gives another row
    assert warp_engine._row(s, 0, q, v * 1.01, a) != want


def test_the_comparison_is_sensitive(tables):
    """The outputs differ between the cases by far more than RTOL, so a world that ran with
    another case's parameters (or the structure groups mixed up) would fail the comparison."""
    _, local, _ = tables
    a = numeric_columns(local)
    spread = {k: np.ptp(v) / np.max(np.abs(v)) for k, v in a.items()
              if not np.isnan(v).any() and np.max(np.abs(v)) > 0}
    peaks = [k for k in spread if k.startswith("peak.head")]
    assert peaks and min(spread[k] for k in peaks) > 1e3 * RTOL, spread


def test_smaller_blocks_give_the_same_rows(tables, tmp_path):
    """Blocks of 3 worlds (cases 0-2, then 3; batches of 1 and 2 worlds) give the rows of one
    block of 4 (batches of 2): a world's numbers do not depend on the others in its batch."""
    spec, _, warp = tables
    sw.run_sweep(sw.load_sweep(spec), tmp_path / "w3.csv", engine="warp", progress=False,
                 device="cpu", worlds=3)
    rows = read_table(tmp_path / "w3.csv")
    assert [r["case"] for r in rows] == ["0", "1", "2", "3"]
    a, b = numeric_columns(rows), numeric_columns(warp)
    for key in a:
        np.testing.assert_allclose(a[key], b[key], rtol=RTOL, atol=ATOL, err_msg=key)
    # the library call: rows in the order asked (two batches, the later case first)
    rows = [r for part in run_warp(sw.load_sweep(spec), indices=[3, 0]) for r in part]
    assert [r["case"] for r in rows] == [3, 0] and {r["status"] for r in rows} == {"ok"}


def test_float64_warp_laws_give_the_local_table_to_1e8(tables, tmp_path):
    """--precision float64: CPU MuJoCo in float64 with the laws as the Warp kernels (on Warp's
    CPU device) gives the local engine's table (the C plugin's laws) to 1e-8 of each column's
    scale, the issue's figure; peak times equal."""
    spec, local, _ = tables
    res = CliRunner().invoke(main, ["sweep", str(spec), "--engine", "warp", "--precision",
                                    "float64", "--out", str(tmp_path / "f64.csv")])
    assert res.exit_code == 0, res.output
    rows = read_table(tmp_path / "f64.csv")
    assert list(rows[0]) == list(local[0]) and [r["status"] for r in rows] == ["ok"] * 4
    a, b = numeric_columns(local), numeric_columns(rows)
    worst = 0.0
    for key in a:
        assert np.array_equal(np.isnan(a[key]), np.isnan(b[key])), key
        have = ~np.isnan(a[key])
        if not have.any():
            continue
        diff = np.max(np.abs(a[key][have] - b[key][have]))
        if key.startswith("t_peak."):
            assert diff == 0.0, key
            continue
        err = max(diff - 1e-15, 0.0) / max(np.max(np.abs(a[key][have])), 1e-300)
        worst = max(worst, err)
        assert err <= 1e-8, (key, a[key], b[key])
    print(f"float64 warp laws vs local engine: largest difference {worst:.2g} of a column's "
          "scale")


def test_resume_does_not_mix_float32_rows_into_a_float64_table(tables, tmp_path):
    """A journal of the local engine (float64) is not continued by the float32 warp engine."""
    spec, _, _ = tables
    out = tmp_path / "t.csv"
    journal = out.parent / f".{out.name}.partial.jsonl"
    s = sw.load_sweep(spec)
    TableWriter(out, identity=sweep_identity(s), total=4).write([sw.run_case(s, 0)])
    assert journal.exists()   # what an interrupted local run leaves
    res = CliRunner().invoke(main, ["sweep", str(spec), "--engine", "warp", "--resume",
                                    "--out", str(out)])
    assert res.exit_code == 2 and "belongs to a different sweep" in res.output, res.output
    assert "float32 MuJoCo Warp" in res.output


def _refused(args, tmp_path, *words):
    out = tmp_path / "never" / "t.csv"
    res = CliRunner().invoke(main, ["sweep", *args, "--out", str(out)])
    assert res.exit_code == 2, res.output
    for w in words:
        assert w in res.output, res.output
    assert not out.parent.exists()      # refused before --out was touched


def test_refusals(tmp_path, monkeypatch):
    spec = tmp_path / "grid.toml"
    spec.write_text(GRID)
    _refused([str(spec), "--engine", "warp", "--path", "reference"], tmp_path,
             "--path reference", "--engine local")
    _refused([str(spec), "--device", "cpu"], tmp_path, "--device cpu", "--engine warp")
    _refused([str(spec), "--precision", "float64"], tmp_path, "--precision float64",
             "--engine warp")
    _refused([str(spec), "--engine", "warp", "--device", "cuda:7"], tmp_path,
             "--device cuda:7", "not a Warp device", "cpu")
    monkeypatch.setitem(sys.modules, "mujoco_warp", None)     # as if not installed
    _refused([str(spec), "--engine", "warp"], tmp_path, "mujoco_warp is not installed",
             "pip install 'vom-mj[gpu]'")
    monkeypatch.delitem(sys.modules, "mujoco_warp")
    with pytest.raises(ValueError, match="worlds"):
        run_warp(sw.load_sweep(spec), worlds=0)
    with pytest.raises(ValueError, match="float32, float64"):
        run_warp(sw.load_sweep(spec), precision="float16")


@pytest.mark.skipif(not wp.is_cuda_available(), reason="no CUDA device: the GPU sweep is not run")
def test_gpu_sweep_equals_the_cpu_device(tables, tmp_path):
    spec, _, warp = tables
    sw.run_sweep(sw.load_sweep(spec), tmp_path / "gpu.csv", engine="warp", progress=False,
                 device="cuda:0")
    rows = read_table(tmp_path / "gpu.csv")
    assert [r["status"] for r in rows] == ["ok"] * 4
    a, b = numeric_columns(rows), numeric_columns(warp)
    for key in a:
        np.testing.assert_allclose(a[key], b[key], rtol=RTOL, atol=ATOL, err_msg=key)
