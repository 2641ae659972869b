"""The C-level tests of the plugin library (plugins/tests/test_plugins.c), driven from pytest so
that `make test` (and `make ctest`, these alone) runs them and fails when they fail.

The C program is compiled here with the system C compiler (`$CC`, else `cc`) against the
headers and libmujoco of the installed mujoco wheel, the same ones the library is built with
(setup.py). It loads vom_mj/libvom_joints.so with mj_loadPluginLibrary and a model written here
from the `side-muscle` scenario: vom.occupant with active Maxwell muscles and its moment and
quantity sensors, vom.forcing with its force sensors, and a keyframe on the prescription. It
checks determinism after mj_copyData, that mjd_transitionFD leaves the state alone, and that bad
config attributes are refused with errors that name them (see the C file's header).
plugins/tests/test_contact.c makes the same checks of vom.contact on a model written here: a
ball with two ellipsoids against the floor (hysteresis, damping, friction) and a moving pad.
"""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import mujoco
import pytest

from vom_mj.model import registration

ROOT = Path(__file__).resolve().parent.parent
SOURCE = ROOT / "plugins" / "tests" / "test_plugins.c"
CONTACT_SOURCE = ROOT / "plugins" / "tests" / "test_contact.c"
HORIZON = 0.01  # s: the forcing tables' reach; the C tests run to 0.0045 s (h = 1e-4 s)
CHECKS = ["determinism", "fd", "config"]


def mujoco_paths() -> tuple[Path, str]:
    """The mujoco wheel's directory (include/, libmujoco.so.<version>) and the library's name."""
    directory = Path(mujoco.__file__).resolve().parent
    found = sorted(p.name for p in directory.glob("libmujoco.so.*"))
    assert (directory / "include" / "mujoco" / "mujoco.h").exists(), directory
    assert len(found) == 1, f"{directory}: expected one libmujoco.so.<version>, found {found}"
    return directory, found[0]


@pytest.fixture(scope="module")
def workdir(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("ctests")


def compile_test(source: Path, out: Path) -> Path:
    compiler = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
    assert compiler, f"no C compiler (cc) to build {source}"
    directory, library = mujoco_paths()
    command = [compiler, "-std=c99", "-O2", "-Wall", "-Wextra", "-I", str(directory / "include"),
               str(source), "-o", str(out), "-L", str(directory), f"-l:{library}",
               f"-Wl,-rpath,{directory}", "-lm"]
    done = subprocess.run(command, capture_output=True, text=True, timeout=300, check=False)
    assert done.returncode == 0, f"{' '.join(command)}\n{done.stdout}{done.stderr}"
    return out


@pytest.fixture(scope="module")
def binary(workdir) -> Path:
    return compile_test(SOURCE, workdir / "test_plugins")


@pytest.fixture(scope="module")
def model_xml(workdir) -> Path:
    """side-muscle's plugin-path model, as Simulation._use_plugin builds it, with every plugin
    sensor and a keyframe 0 at the scenario's initial state (on the prescription)."""
    from vom_mj.crash import scenario
    from vom_mj.model import mjcf, plugin

    sim = scenario.prepare(scenario.load("side-muscle")).sim
    spec = mjcf.build_spec(sim.occ, forces="plugin", refs=sim.laws.refs, **sim._options)
    plugin.add_sensors(spec, sim.occ, moments=True, quantities=True)
    plugin.add_forcing(spec, sim.forcing, HORIZON, model=sim.m, sensors=True)
    d = sim.d
    spec.add_key(name="start", time=d.time, qpos=d.qpos, qvel=d.qvel, act=d.act)
    path = workdir / "side_muscle.xml"
    path.write_text(spec.to_xml())
    return path


@pytest.mark.parametrize("check", CHECKS)
def test_c_plugins(binary, model_xml, workdir, check):
    library = registration.library_path()
    assert library.exists(), f"{library}: not built (make install)"
    # cwd: a failed mju_error may write MUJOCO_LOG.TXT there
    done = subprocess.run([str(binary), str(library), str(model_xml), check], cwd=workdir,
                          capture_output=True, text=True, timeout=300, check=False)
    assert done.returncode == 0, f"test_plugins {check} failed:\n{done.stdout}{done.stderr}"
    assert f"ok {check}" in done.stdout, done.stdout


# ---------------------------------------------------------------------------------------------
# vom.contact (plugins/tests/test_contact.c)


@pytest.fixture(scope="module")
def contact_binary(workdir) -> Path:
    return compile_test(CONTACT_SOURCE, workdir / "test_contact")


@pytest.fixture(scope="module")
def contact_xml(workdir) -> Path:
    """A free ball with two ellipsoids (a rotated one against the floor with hysteresis,
    damping and friction; a small one against a pad on a slide moving towards it), gravity,
    RK4, and a keyframe 0 with both pairs 1 mm deep and closing."""
    from vom_mj.laws.contact import ContactPair
    from vom_mj.model.contact import add_contacts

    spec = mujoco.MjSpec()
    spec.option.timestep = 1e-4
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_RK4
    ball = spec.worldbody.add_body(name="ball", pos=[0, 0, 0.049])
    ball.add_freejoint(name="ball")
    pad = spec.worldbody.add_body(name="pad", pos=[0.149, 0, 0.05])
    pad.add_joint(name="pad_x", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[1, 0, 0])
    for body, size, mass in ((ball, [0.08, 0.065, 0.05], 1.5), (pad, [0.01, 0.1, 0.1], 3.0)):
        # visual only (no MuJoCo contact: contype = conaffinity = 0), for the mass and inertia
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_ELLIPSOID, size=size, mass=mass, contype=0,
                      conaffinity=0)
    pairs = [
        ContactPair("floor", "ball", "world", semi_axes=(0.08, 0.065, 0.05),
                    stiffness=(2e4, 1e5, 1e7), quat=(0.99, 0.05, 0.1, 0.02), damping=20.0,
                    friction=0.4, slip_velocity=0.02, set_fraction=0.3, unload_exponent=3.0),
        ContactPair("wall", "ball", "pad", semi_axes=(0.05, 0.05, 0.05), stiffness=(3e4, 0, 0),
                    center=(0.1, 0.0, 0.0), normal=(-1.0, 0.0, 0.0), axis=(0.0, 1.0, 0.0),
                    extent=(0.3, 0.3), damping=10.0, friction=0.3, slip_velocity=0.01),
    ]
    add_contacts(spec, pairs)
    m = spec.compile()
    qvel = [0.3, 0.2, -1.0, 1.0, -2.0, 0.5, -0.5]
    spec.add_key(name="start", time=0.0, qpos=m.qpos0, qvel=qvel, act=[0.0])
    path = workdir / "contact.xml"
    path.write_text(spec.to_xml())
    return path


@pytest.mark.parametrize("check", CHECKS)
def test_c_contact(contact_binary, contact_xml, workdir, check):
    library = registration.library_path()
    assert library.exists(), f"{library}: not built (make install)"
    done = subprocess.run([str(contact_binary), str(library), str(contact_xml), check],
                          cwd=workdir, capture_output=True, text=True, timeout=300, check=False)
    assert done.returncode == 0, f"test_contact {check} failed:\n{done.stdout}{done.stderr}"
    assert f"ok {check}" in done.stdout, done.stdout
