"""The verification suite: every problem passes on both force paths; the closed forms it
compares with are themselves right; the checks can fail; `vom verify` prints what it should."""

import json
import math
import subprocess
import sys

import numpy as np
import pytest
from click.testing import CliRunner
from scipy.integrate import solve_ivp

from vom_mj.cli import main
from vom_mj.laws import elements as laws
from vom_mj.verify import appendix_d
from vom_mj.verify import problems as verify

PROBLEMS = list(verify.problems())


@pytest.mark.parametrize("path", verify.PATHS)
@pytest.mark.parametrize("name", PROBLEMS)
def test_problem_passes(name, path):
    out = verify.run_problem(verify.problems()[name], path)
    assert out.passed, f"{name} on {path}: error {out.error:.3e} > {out.tolerance:.1e}: {out.detail}"
    assert out.error >= 0 and out.tolerance > 0


def test_every_issue_problem_is_registered():
    expected = {"D.1-gravity", "D.2-twist-angle", "D.2-twist-dissipation", "D.3-pitch-momentum",
                "D.4-stop-damping-ramp", "D.5-planes", "D.6-mass-matrix", "D.7-maxwell",
                "D.7-three-parameter-solid", "windup", "windup-muscles", "fd-stop-bending",
                "fd-twist-stop", "fd-elastic-bending", "fd-elastic-twist", "fd-kelvin",
                "fd-muscles", "rotation-invariance", "convergence-order", "convergence-order-apex"}
    assert expected <= set(PROBLEMS)
    for p in verify.problems().values():
        assert p.doc, f"{p.name} has no docstring"


def test_closed_form_problems_state_their_step_sizes():
    for p in verify.problems().values():
        if p.name.startswith(("D.1", "D.2", "D.3", "D.4", "D.5", "D.7", "windup", "rotation",
                              "convergence")):
            assert "h = " in p.doc.replace("\n", " "), p.name


# -- the closed forms themselves, against a tight numerical integration ------------------------

def test_d2_closed_form_solves_its_ode():
    """psi of I psi'' + c psi' + k psi = 0 and the dissipation of both joints, D' = 2 c psi'^2."""
    d2 = appendix_d.D2
    big_i, k, c = d2["I"], d2["k"], d2["c"]
    t = np.linspace(0, d2["duration"], 200)
    sol = solve_ivp(lambda _t, y: [y[1], -(c * y[1] + k * y[0]) / big_i, 2 * c * y[1] ** 2],
                    (0, t[-1]), [d2["psi0"], 0.0, 0.0], t_eval=t, rtol=1e-12, atol=1e-14,
                    method="DOP853")
    psi, diss = appendix_d.d2_closed_form(t)
    assert np.max(np.abs(psi - sol.y[0])) < 1e-9 * d2["psi0"]
    assert np.max(np.abs(diss - sol.y[2])) < 1e-9 * diss[-1]


def test_d4_closed_form_solves_its_ode():
    d4 = appendix_d.D4
    a = d4["J"] + d4["m"] * d4["length"] ** 2 / 4

    def rhs(_t, y):
        return [y[1], -d4["C"] * y[1] * min(1.0, y[0] / d4["ramp"]) / a]

    t = np.linspace(0, d4["duration"], 301)
    sol = solve_ivp(rhs, (0, t[-1]), [d4["theta0"], d4["omega0"]], t_eval=t, rtol=1e-12,
                    atol=1e-14, method="DOP853")
    theta, t_r = appendix_d.d4_closed_form(t)
    assert 0 < t_r < t[-1]
    assert np.max(np.abs(theta - sol.y[0])) < 1e-9 * theta[-1]


def test_d7_closed_form_solves_its_ode():
    mass, k, c, x0, v0, f0 = 7.0, 8e4, 6e3, 0.001, 0.3, -50.0

    def rhs(_t, y):  # X, X', F with F = m X''
        return [y[1], y[2] / mass, -(k / c) * y[2] - k * y[1]]

    t = np.linspace(0, 0.05, 101)
    sol = solve_ivp(rhs, (0, t[-1]), [x0, v0, f0], t_eval=t, rtol=1e-12, atol=1e-15,
                    method="DOP853")
    x, w = appendix_d.d7_closed_form(t, mass, k, c, x0, v0, f0)
    assert w > 0
    assert np.max(np.abs(x - sol.y[0])) < 1e-9 * np.max(np.abs(x))


# -- the checks can fail ------------------------------------------------------------------------

def test_stop_force_check_fails_without_the_cone_slope_term(monkeypatch):
    """Dropping f'(Theta) from the stop's generalized force (4.6.22) must be caught."""
    cone = laws.cone
    monkeypatch.setattr(laws, "cone", lambda *a: (cone(*a)[0], 0.0))
    out = verify.run_problem(verify.problems()["fd-stop-bending"], "reference")
    assert not out.passed and out.error > 1e-3


def test_ramp_problem_fails_without_the_ramp(monkeypatch):
    monkeypatch.setattr(laws, "ramp", lambda delta, length: 1.0)
    out = verify.run_problem(verify.problems()["D.4-stop-damping-ramp"], "reference")
    assert not out.passed and out.error > 1e-3


def test_twist_problem_fails_with_a_wrong_damper_sign(monkeypatch):
    """Energy balances cannot see a damper's sign (the dissipation flips with it); the D.2
    closed form does."""
    damper = laws.damper
    monkeypatch.setattr(laws, "damper", lambda c, xdot: -damper(c, xdot))
    appendix_d._d2_run.cache_clear()
    try:
        out = verify.run_problem(verify.problems()["D.2-twist-angle"], "reference")
    finally:
        appendix_d._d2_run.cache_clear()
    assert not out.passed and out.error > 1e-3


def test_a_raising_problem_is_a_failed_row(monkeypatch):
    def boom(path="reference"):
        raise RuntimeError("set-up broke")

    monkeypatch.setitem(verify._REGISTRY, "zz-raises", verify.Problem("zz-raises", boom))
    out = verify.run_problem(verify.problems()["zz-raises"])
    assert not out.passed and math.isnan(out.error) and "set-up broke" in out.detail


# -- registry and command line ------------------------------------------------------------------

def test_registry_selects_by_name_or_prefix():
    names = [p.name for p in verify.select(["D.2"])]
    assert names == ["D.2-twist-angle", "D.2-twist-dissipation"]
    assert [p.name for p in verify.select(["D.6-mass-matrix"])] == ["D.6-mass-matrix"]
    with pytest.raises(KeyError, match="no-such"):
        verify.select(["no-such"])


def test_registering_a_name_twice_is_refused():
    with pytest.raises(ValueError, match="twice"):
        verify.problem("D.1-gravity")(lambda path="reference": verify.Check(0, 1))


def test_every_group_module_registers_its_problems():
    modules = {p.func.__module__ for p in verify.problems().values()}
    assert modules == set(verify.MODULES)
    assert any(name.startswith("forcing") for name in verify.problems())


def test_problem_order_does_not_depend_on_import_order():
    """Importing group modules first, in any order, gives the same 29 problems in the same order
    (what `vom verify` lists), and importing the package loads nothing."""
    code = ("import sys, vom_mj.verify; "
            "assert not any(m.startswith(('mujoco', 'numpy', 'vom_mj.sim')) for m in sys.modules);"
            "import vom_mj.verify.forcing, vom_mj.verify.invariance, vom_mj.verify.energy; "
            "from vom_mj.verify import problems; print(' '.join(problems.problems()))")
    out = subprocess.run([sys.executable, "-W", "error", "-c", code], capture_output=True,
                         text=True, check=True)
    assert out.stderr == ""
    assert out.stdout.split() == PROBLEMS
    assert len(PROBLEMS) == 32


def test_cli_table():
    result = CliRunner().invoke(main, ["verify", "--only", "D.6-mass-matrix", "--only", "fd-kelvin"])
    assert result.exit_code == 0, result.output
    lines = result.stdout.splitlines()
    assert lines[0].split()[:5] == ["problem", "error", "tolerance", "pass", "detail"]
    rows = [ln for ln in lines if ln.startswith(("D.6-mass-matrix", "fd-kelvin"))]
    assert len(rows) == 2
    for row in rows:
        _, err, tol, ok = row.split()[:4]
        assert float(err) <= float(tol) and ok == "yes"
    assert "2/2 passed" in result.stdout


@pytest.mark.parametrize("path", verify.PATHS)
def test_cli_json(path):
    result = CliRunner().invoke(main, ["verify", "--json", "--path", path, "--only", "D.1",
                                       "--only", "D.6"])
    assert result.exit_code == 0, result.output
    rows = json.loads(result.stdout)
    assert [r["name"] for r in rows] == ["D.1-gravity", "D.6-mass-matrix"]
    for r in rows:
        assert {"name", "error", "tolerance", "passed"} <= set(r)
        assert r["passed"] is True and r["error"] <= r["tolerance"] and r["path"] == path


def test_cli_exit_status_on_failure(monkeypatch):
    monkeypatch.setitem(verify._REGISTRY, "zz-fails", verify.Problem(
        "zz-fails", lambda path="reference": verify.Check(2.0, 1.0, "made to fail")))
    result = CliRunner().invoke(main, ["verify", "--only", "zz-fails"])
    assert result.exit_code == 1
    assert "NO" in result.stdout and "made to fail" in result.stdout
    result = CliRunner().invoke(main, ["verify", "--json", "--only", "zz-fails"])
    assert result.exit_code == 1
    assert json.loads(result.stdout)[0]["passed"] is False


def test_cli_rejects_an_unknown_problem():
    result = CliRunner().invoke(main, ["verify", "--only", "no-such-problem"])
    assert result.exit_code == 2
    assert "no-such-problem" in result.output


def test_cli_list():
    result = CliRunner().invoke(main, ["verify", "--list"])
    assert result.exit_code == 0
    assert len(result.stdout.splitlines()) == len(PROBLEMS)
