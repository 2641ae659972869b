"""Build hook: compile the engine plugins in plugins/ (vom.occupant, plugins/occupant/; vom.forcing,
plugins/forcing/; both registered by plugins/register.c) into one library, vom_mj/libvom_joints.so.

pyproject.toml holds the metadata; this file only adds the plugin to the build. The library is
plain C linked against the MuJoCo shared library of the `mujoco` wheel (a build requirement, the
same release as the runtime dependency: the plugin's ABI and the library's SONAME are tied to
it). It is not a Python extension module: vom_mj.model.plugin loads it with mj_loadPluginLibrary.
Built by `pip install .` (into the wheel) and `pip install -e .` (next to vom_mj/model/plugin.py).
"""

from __future__ import annotations

import importlib.util
import sysconfig
import warnings
from pathlib import Path

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext

try:  # setuptools' notes that are not warnings: "Editable installation. Please be careful with
    # folders in your working directory with the same name as your package" (every `pip install
    # -e`); pip prints them as pages of build-backend warnings. Real warnings still show.
    from setuptools.warnings import InformationOnly

    warnings.filterwarnings("ignore", category=InformationOnly)
except ImportError:
    pass

LIBRARY = "libvom_joints.so"
# One library, two plugins, laid out as MuJoCo's plugin/<kind>/ are: one unit per concern with
# its header, and one registration file (register.c, the library's mjPLUGIN_LIB_INIT).
SOURCES = [
    "plugins/register.c",
    "plugins/occupant/occupant.c",  # vom.occupant: the callbacks and registration
    "plugins/occupant/config.c",  # its config, actuator and sensor binding
    "plugins/occupant/evaluate.c",  # the laws over the occupant at one state
    "plugins/occupant/laws.c",  # the joint moment laws
    "plugins/occupant/quantities.c",  # the joint quantities with their gradients
    "plugins/contact/contact.c",  # vom.contact: ellipsoid-plane contact; its laws in laws.c
    "plugins/contact/laws.c",
    "plugins/forcing/forcing.c",  # vom.forcing: config, actuator binding, the solve, callbacks
    "plugins/forcing/arrays.c",  # its config's number arrays (decimal or base64)
    "plugins/forcing/solve.c",  # its solve for the forcing forces (general, top of the tree)
    "plugins/stepper/stepper.c",  # error-controlled RK4 (called through ctypes, not a plugin)
]
HEADERS = [
    "plugins/occupant/occupant.h",
    "plugins/occupant/config.h",
    "plugins/occupant/evaluate.h",
    "plugins/occupant/laws.h",
    "plugins/occupant/quantities.h",
    "plugins/contact/contact.h",
    "plugins/contact/laws.h",
    "plugins/forcing/forcing.h",
    "plugins/forcing/arrays.h",
    "plugins/forcing/solve.h",
    "plugins/stepper/stepper.h",
]


def mujoco_dir() -> Path:
    """The mujoco package directory of the build environment (headers and libmujoco.so.X)."""
    spec = importlib.util.find_spec("mujoco")
    if spec is None or not spec.submodule_search_locations:
        raise RuntimeError("building vom-mj needs the mujoco wheel (see [build-system] requires)")
    for location in spec.submodule_search_locations:
        path = Path(location)
        if (path / "include" / "mujoco" / "mjplugin.h").exists():
            return path
    raise RuntimeError(f"mujoco at {list(spec.submodule_search_locations)} has no C headers")


def mujoco_library(directory: Path) -> str:
    """File name of the versioned MuJoCo library (the wheel has no unversioned symlink)."""
    found = sorted(p.name for p in directory.glob("libmujoco.so.*"))
    if len(found) != 1:
        raise RuntimeError(f"{directory}: expected one libmujoco.so.<version>, found {found}")
    return found[0]


class BuildPlugin(build_ext):
    """build_ext for a plain shared library: MuJoCo paths found at build time, no ABI suffix."""

    def finalize_options(self):
        super().finalize_options()
        m = mujoco_dir()
        lib = mujoco_library(m)
        # At run time libmujoco is normally already loaded (by `import mujoco`, or by the C
        # program), and the dynamic linker matches it by SONAME; the run paths cover loading
        # the plugin first: next to an installed mujoco, or the environment's site-packages.
        target = Path(sysconfig.get_paths()["purelib"]) / "mujoco"
        for ext in self.extensions:
            ext.include_dirs.append(str(m / "include"))
            ext.library_dirs.append(str(m))
            ext.libraries.extend([":" + lib, "m"])
            ext.runtime_library_dirs.extend(["$ORIGIN/../mujoco", str(target)])

    def get_ext_filename(self, fullname):
        return str(Path(*fullname.split(".")[:-1]) / LIBRARY)

    def get_export_symbols(self, ext):
        return []  # a MuJoCo plugin, not a Python module: no PyInit_ symbol


setup(
    ext_modules=[
        Extension(
            "vom_mj.libvom_joints",
            sources=SOURCES,
            # hidden: the units share functions, but the library exports nothing (MuJoCo finds
            # the plugins through the registration its constructor makes when it is loaded)
            extra_compile_args=["-std=c99", "-O2", "-fexceptions", "-Wall", "-Wextra",
                                "-fvisibility=hidden"],
            depends=SOURCES + HEADERS,
        )
    ],
    cmdclass={"build_ext": BuildPlugin},
)
