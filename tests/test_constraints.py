"""The constraint pipeline skipped where a model can form no constraint (vom_mj.sim.constraints):
which models qualify, the flags set only inside the block and only for those, and the same
trajectory to the bit as with the pipeline running."""

from __future__ import annotations

import contextlib

import mujoco
import numpy as np
import pytest

from vom_mj.crash import scenario as scenario_lib
from vom_mj.sim import constraints

BASE = """
<mujoco>
  <option gravity="0 0 -9.81">{flags}</option>
  <worldbody>
    <body pos="0 0 1">
      <joint name="j" type="hinge" axis="0 1 0"{joint}/>
      <geom name="a" type="capsule" fromto="0 0 0 0.3 0 -0.4" size="0.05"{geom}/>
    </body>
    <body pos="0.5 0 1">
      <joint name="k" type="slide" axis="1 0 0"/>
      <geom name="b" type="sphere" size="0.05"{geom}/>
    </body>
  </worldbody>
  {extra}
</mujoco>
"""


def model(flags="", joint="", geom=' contype="0" conaffinity="0"', extra=""):
    return mujoco.MjModel.from_xml_string(BASE.format(flags=flags, joint=joint, geom=geom,
                                                      extra=extra))


def test_which_models_can_form_no_constraint():
    assert constraints.constraint_free(model())
    # geoms that may collide, unless contact is disabled
    assert not constraints.constraint_free(model(geom=""))
    assert constraints.constraint_free(model(geom=' contype="1" conaffinity="2"'))  # never meet
    assert constraints.constraint_free(model(geom="", flags='<flag contact="disable"/>'))
    # an explicit contact pair between geoms that would not collide otherwise
    assert not constraints.constraint_free(model(extra='<contact><pair geom1="a" geom2="b"/>'
                                                       '</contact>'))
    assert not constraints.constraint_free(model(joint=' range="-1 1"'))
    assert not constraints.constraint_free(model(joint=' frictionloss="0.1"'))
    assert not constraints.constraint_free(
        model(extra='<equality><joint joint1="j" joint2="k"/></equality>'))


def test_flags_are_set_inside_the_block_only_and_only_where_no_constraint_can_form():
    free, limited = model(), model(joint=' range="-1 1"')
    own_free, own_limited = int(free.opt.disableflags), int(limited.opt.disableflags)
    with constraints.skipped(free), constraints.skipped(limited):
        assert free.opt.disableflags == own_free | constraints.SKIP
        assert limited.opt.disableflags == own_limited
    assert free.opt.disableflags == own_free and limited.opt.disableflags == own_limited
    with pytest.raises(RuntimeError), constraints.skipped(free):
        raise RuntimeError("the flags come back after an error too")
    assert free.opt.disableflags == own_free


@pytest.mark.parametrize("auto", [False, True], ids=["fixed", "auto"])
def test_a_library_crash_is_the_same_to_the_bit_with_the_pipeline_skipped(monkeypatch, auto):
    sets = ["duration=0.03", "comparison=false", "video=false"]
    if auto:
        sets += ['timestep="auto"', "tolerance=1e-7"]
    runs = []
    for skip in (True, False):
        if not skip:
            monkeypatch.setattr(constraints, "skipped", lambda m: contextlib.nullcontext())
        prep = scenario_lib.prepare(scenario_lib.load("side", sets))
        assert constraints.constraint_free(prep.sim.m)
        traj = prep.sim.run(0.03)
        runs.append(np.column_stack([traj.time, traj.qpos, traj.qvel, traj.act]))
    np.testing.assert_array_equal(runs[0], runs[1])
