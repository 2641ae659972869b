"""Joints with their own neutral frames (Joint.neutral, issue 12 item 1).

The plugin against the reference laws at random states with rotated neutral frames; the seated
occupant file (hip and knee neutral at 90 deg) in its default posture and in a free fall; the
parameter key's validation; the identity case unchanged.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from test_plugin import assert_close, loaded, plugin_model, randomize, reference_rates

from vom_mj.laws import kinematics as kin
from vom_mj.laws import reference as physics
from vom_mj.model import mjcf as model
from vom_mj.occupant import geometry
from vom_mj.occupant import parameters as params
from vom_mj.occupant.files import DATA, read_occupant
from vom_mj.sim import simulate

SEATED = DATA / "occupant-50th-male-seated.toml"
NEUTRAL = {1: (0.0, -20.0, 5.0), 3: (15.0, 80.0, -10.0), 4: (-5.0, -85.0, 5.0)}  # deg


def with_neutral(occ: params.Occupant, frames=NEUTRAL) -> params.Occupant:
    occ = occ.copy()
    for i, angles in frames.items():
        occ.joints[i - 1].neutral = [math.radians(x) for x in angles]
    return occ.validate()


def test_neutral_matrix_is_bowman_a_matrix():
    """N = A of the given yaw, pitch, roll (SPEC §2); pitch +90 deg turns k to +i (forward)."""
    rng = np.random.default_rng(3)
    for _ in range(10):
        a = rng.uniform(-1.5, 1.5, 3)
        lib = Rotation.from_euler("ZYX", a).as_matrix().T  # scipy: intrinsic z-y-x, transposed
        assert np.max(np.abs(kin.neutral_matrix(a) - lib)) < 1e-15
    n = kin.neutral_matrix([0.0, math.pi / 2, 0.0])
    np.testing.assert_allclose(n[2], [1.0, 0.0, 0.0], atol=1e-16)


@pytest.mark.parametrize("root, root_joint", [(1, "free"), (3, "bowman"), (5, "free"),
                                              (4, "bowman")])
def test_plugin_equals_reference_with_neutral_frames(root, root_joint):
    """Random states deep in the stops with every law on and neutral frames at joints 1, 3, 4:
    generalized force, Maxwell rates and dissipated power of the plugin equal the reference
    to 1e-10 relative, whatever the root."""
    occ = with_neutral(loaded(legs=True))
    rng = np.random.default_rng(17 * root + len(root_joint))
    m, refs = plugin_model(occ, rng, root=root, root_joint=root_joint)
    d = mujoco.MjData(m)
    laws = physics.Laws(m, occ, refs)
    for _ in range(20):
        randomize(m, d, rng)
        mujoco.mj_forward(m, d)
        ev = laws.evaluate(d)
        assert_close(d.qfrc_passive, ev.qfrc, "qfrc_passive")
        rates = reference_rates(ev)
        assert_close(d.act_dot[:-1], rates[:-1], "Maxwell force rates")
        assert_close(d.act_dot[-1:], rates[-1:], "dissipated power")


def test_neutral_frame_changes_the_forces():
    """The same random states with the frames dropped give forces that differ by far more
    than the tolerance (so the equality above tests the neutral frames)."""
    occ = with_neutral(loaded(legs=True))
    rng = np.random.default_rng(5)
    m, refs = plugin_model(occ, rng)
    d = mujoco.MjData(m)
    straight = physics.Laws(m, loaded(legs=True), refs)
    for _ in range(5):
        randomize(m, d, rng)
        mujoco.mj_forward(m, d)
        a, b = d.qfrc_passive, straight.evaluate(d).qfrc
        assert np.max(np.abs(a - b)) / np.max(np.abs(a)) > 1e-2


def test_identity_neutral_is_the_straight_model():
    """All-zero neutral frames: the same MJCF text (no 'neutral' config) and geometry."""
    occ = loaded(legs=True)
    refs = model.straight_references(occ)
    explicit = occ.copy()
    for j in explicit.joints:
        j.neutral = [0.0, 0.0, 0.0]
    assert model.to_xml(occ, forces="plugin", refs=refs) == \
        model.to_xml(explicit, forces="plugin", refs=refs)
    assert 'key="neutral"' not in model.to_xml(occ, forces="plugin", refs=refs)
    geo = geometry.geometry(occ)
    assert np.array_equal(geo.rotation, np.tile(np.eye(3), (occ.n, 1, 1)))


def test_seated_default_posture():
    """The seated file: thigh axis k forward (+x), lower leg k down (+z), hip and knee points
    coinciding, the thigh's mass centre level with the hip, every joint quantity 0 at qpos0 on
    both paths."""
    occ = params.load_occupant(SEATED)
    assert occ.n == 5
    np.testing.assert_allclose(occ.joints[2].neutral, [0.0, math.pi / 2, 0.0], atol=1e-15)
    np.testing.assert_allclose(occ.joints[3].neutral, [0.0, -math.pi / 2, 0.0], atol=1e-15)
    geo = geometry.geometry(occ)
    for path in ("reference", "plugin"):
        sim = simulate.Simulation(occ, path=path)
        m, d = sim.m, sim.d
        assert np.max(np.abs(d.qpos - m.qpos0)) < 1e-15
        mujoco.mj_forward(m, d)
        el = sim.laws.layout.elements
        axes = [kin.bowman_matrix(d.xmat[b]) for b in el]
        for k in range(3):
            np.testing.assert_allclose(axes[k], np.eye(3), atol=1e-15)
        np.testing.assert_allclose(axes[3][2], [1.0, 0.0, 0.0], atol=1e-15)  # thigh forward
        np.testing.assert_allclose(axes[4][2], [0.0, 0.0, 1.0], atol=1e-15)  # lower leg down
        pos = [kin.C @ d.xpos[b] for b in el]
        for i in (2, 3):  # hip and knee: the two bodies' joint points coincide
            pa = pos[i] + axes[i].T @ geo.joint_lower[i]
            pb = pos[i + 1] + axes[i + 1].T @ geo.joint_upper[i]
            np.testing.assert_allclose(pa, pb, atol=1e-15)
        hip = pos[2] + geo.joint_lower[2]
        np.testing.assert_allclose(pos[3], hip + [occ.elements[3].length / 2, 0, 0], atol=1e-15)
        ev = sim.laws.evaluate(d)
        for js in ev.joints:
            for key, value in js.values.items():
                if key != "l":
                    assert abs(value) < 1e-15, (path, js.name, key, value)
        assert np.max(np.abs(ev.qfrc)) < 1e-9  # no law acts in the neutral posture


def test_seated_free_fall_agrees_between_paths():
    """0.1 s under gravity, no contact: finite, the legs swing (the knee flexes, the hip's
    quantities move off 0), and the two force paths agree to 1e-9."""
    occ = params.load_occupant(SEATED)
    runs = {}
    for path in ("reference", "plugin"):
        sim = simulate.Simulation(occ, path=path, timestep=1e-4)
        runs[path] = sim.run(0.1)
        assert np.all(np.isfinite(runs[path].qpos))
    a, b = runs["reference"], runs["plugin"]
    motion = float(np.max(np.ptp(a.qpos, axis=0)))
    assert motion > 1e-3
    assert np.max(np.abs(a.qpos - b.qpos)) < 1e-9 * max(1.0, motion)
    assert np.max(np.abs(a.qvel - b.qvel)) < 1e-9 * max(1.0, float(np.max(np.abs(a.qvel))))


def test_seated_stops_are_measured_from_neutral():
    """At the seated neutral, lower-leg rotations from the thigh: 30 deg of extension (foot
    forward) reads R = 30 deg at heading 0 (front) and stays inside the 80 deg front stop;
    50 deg of further flexion reads heading 180 deg (back) and is 10 deg into the 40 deg back
    stop."""
    occ = params.load_occupant(SEATED)
    sim = simulate.Simulation(occ, path="reference")
    m, d = sim.m, sim.d
    j4 = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "joint4")
    adr = m.jnt_qposadr[j4]
    for angle, heading, inside in ((30.0, 0.0, True), (-50.0, 180.0, False)):
        d.qpos[:] = m.qpos0
        # ball rotation about the lower leg's j axis (MuJoCo's -y) by +angle of Bowman pitch
        half = math.radians(angle) / 2
        d.qpos[adr:adr + 4] = [math.cos(half), 0.0, -math.sin(half), 0.0]
        mujoco.mj_forward(m, d)
        ev = sim.laws.evaluate(d)
        knee = next(js for js in ev.joints if js.name == "joint4")
        assert knee.values["R"] == pytest.approx(math.radians(abs(angle)), abs=1e-12)
        assert abs(knee.values["Theta"]) == pytest.approx(math.radians(heading), abs=1e-9)
        assert (knee.moments["stop"] == 0.0) == inside
        foot = kin.bowman_matrix(d.xmat[sim.laws.layout.elements[4]])[2]
        assert (foot[0] > 0) == (angle > 0)  # extension swings the foot forward


def test_neutral_key_refused_with_its_range():
    doc, origins = read_occupant(SEATED)
    doc["joint"][3]["neutral"] = ["0 deg", "-95 deg", "0 deg"]
    with pytest.raises(params.ParameterError, match=r"joint\[4\]\.neutral\[2\] = '-95 deg': "
                       r"allowed range is \[-90, 90\] deg \(pitch\)"):
        params.occupant_from_dict(doc, str(SEATED), origins)
    doc["joint"][3]["neutral"] = ["0 deg", "90 deg"]
    with pytest.raises(params.ParameterError, match=r"joint\[4\]\.neutral = .*three angles"):
        params.occupant_from_dict(doc, str(SEATED), origins)
    doc["joint"][3]["neutral"] = ["0 deg", "90", "0 deg"]
    with pytest.raises(params.ParameterError, match=r"joint\[4\]\.neutral\[2\] = '90': the unit "
                       "must be an angle"):
        params.occupant_from_dict(doc, str(SEATED), origins)
    doc["joint"][3]["neutral"] = ["0 deg", "90 deg", "0 deg"]
    doc["neck"]["nt"] = {"neutral": ["0 deg", "10 deg", "0 deg"]}
    with pytest.raises(params.ParameterError, match=r"neck\.nt: unknown key 'neutral'"):
        params.occupant_from_dict(doc, str(SEATED), origins)
    occ = params.load_occupant(SEATED)
    occ.nt.neutral = [0.0, 0.1, 0.0]
    with pytest.raises(params.ParameterError, match="only torso joints"):
        occ.validate()
