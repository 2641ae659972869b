"""Ellipsoid-plane contact on a spec: the engine plugin `vom.contact` (plugins/contact/) or the
state the Python reference needs (vom_mj.laws.contact.ContactLaws), and reading its sensors.

`add_contacts(spec, pairs)` adds one vom.contact instance holding every pair (config attributes
in SI, written at full precision: the MJCF is self-contained), the actuator
`contact_dissipation` whose act is the dissipated energy (J), and per pair the sensor
`contact_<pair>` (depth m, normal force N, friction force magnitude N, stored energy J). With
forces="reference" it adds only the `user`-dynamics actuator `contact_dissipation`, whose rate
ContactLaws.act_dyn gives. Add the contacts after the occupant (model.build_spec) and before
vom.forcing (plugin.add_forcing): the forcing must be the last actuator plugin.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from ..laws.contact import ContactLaws, ContactPair
from .plugin import _numbers
from .registration import load

NAME = "vom.contact"
INSTANCE = "contact"
DISSIPATION = ContactLaws.ACTUATOR
SENSOR_PREFIX = "contact_"
CHANNELS = ("depth", "normal_force", "friction_force", "energy")   # per pair sensor, in order


def contact_config(pairs) -> dict[str, str]:
    """The config attributes of vom.contact for a list of ContactPair (plugins/contact/
    contact.c's header; an unbounded extent is written 0)."""
    pairs = list(pairs)
    if not pairs:
        raise ValueError("contact config: no pairs")
    names = [p.name for p in pairs]
    if len(set(names)) != len(names):
        raise ValueError(f"contact config: pair names {names} are not unique")
    cfg = {"names": " ".join(names),
           "ellipsoid_body": " ".join(p.ellipsoid_body for p in pairs),
           "plane_body": " ".join(p.plane_body for p in pairs)}
    for key in ("center", "quat", "semi_axes", "point", "normal", "axis", "stiffness"):
        cfg[key] = _numbers(x for p in pairs for x in getattr(p, key))
    cfg["extent"] = _numbers(0.0 if math.isinf(e) else e for p in pairs for e in p.extent)
    for key in ("damping", "friction", "slip_velocity", "set_fraction", "unload_exponent",
                "damping_ramp"):
        cfg[key] = _numbers(getattr(p, key) for p in pairs)
    return cfg


def _state_actuator(spec: mujoco.MjSpec, target: str) -> mujoco.MjsActuator:
    act = spec.add_actuator(name=DISSIPATION, target=target)
    act.trntype = mujoco.mjtTrn.mjTRN_JOINT
    act.gainprm[0] = 0.0
    act.biastype = mujoco.mjtBias.mjBIAS_NONE
    return act


def add_contacts(spec: mujoco.MjSpec, pairs, forces: str = "plugin",
                 sensors: bool = True) -> list[str]:
    """Add the contact pairs (a list of vom_mj.laws.contact.ContactPair) to a spec whose bodies
    they name. forces="plugin": one vom.contact instance, the dissipation actuator bound to it
    and, with sensors, one sensor `contact_<pair>` per pair; forces="reference": the
    `user`-dynamics dissipation actuator only (ContactLaws supplies the forces). Returns the
    sensor names. The actuators' transmission is the spec's first named joint (gain 0: no
    force)."""
    pairs = list(pairs)
    for p in pairs:
        if not isinstance(p, ContactPair):
            raise TypeError(f"add_contacts: {p!r} is not a ContactPair")
    bodies = {b.name for b in spec.bodies} | {"world"}
    for p in pairs:
        for key in ("ellipsoid_body", "plane_body"):
            if getattr(p, key) not in bodies:
                raise ValueError(f"contact pair {p.name}: {key} = {getattr(p, key)!r}: no such "
                                 "body in the spec")
    joints = [j.name for j in spec.joints if j.name]
    if not joints:
        raise ValueError("add_contacts: the spec has no named joint for the dissipation "
                         "actuator's transmission")
    if forces == "reference":
        contact_config(pairs)  # the same checks
        act = _state_actuator(spec, joints[0])
        act.dyntype = mujoco.mjtDyn.mjDYN_USER
        return []
    if forces != "plugin":
        raise ValueError(f"forces = {forces!r}: allowed values are reference, plugin")
    load()
    spec.activate_plugin(NAME)
    instance = spec.add_plugin(name=INSTANCE, plugin_name=NAME, active=True)
    instance.config = contact_config(pairs)
    act = _state_actuator(spec, joints[0])
    act.actdim = 1
    act.plugin.plugin_name = NAME
    act.plugin.name = INSTANCE
    act.plugin.active = True
    names = []
    if sensors:
        for p in pairs:
            sensor = spec.add_sensor(name=SENSOR_PREFIX + p.name,
                                     type=mujoco.mjtSensor.mjSENS_PLUGIN)
            sensor.plugin.plugin_name = NAME
            sensor.plugin.name = INSTANCE
            sensor.plugin.active = True
            names.append(sensor.name)
    return names


def contact_channels(m: mujoco.MjModel, sensordata) -> dict[str, np.ndarray]:
    """'<pair>.<channel>' (CHANNELS: depth m, normal_force N, friction_force N, energy J) ->
    values per row of sensordata ((k, nsensordata) -> (k,); (nsensordata,) -> 0-d), from the
    model's vom.contact sensors; {} without them."""
    data = np.asarray(sensordata, dtype=float)
    if data.shape[-1] != m.nsensordata:
        raise ValueError(f"sensordata has shape {data.shape}; expected (..., {m.nsensordata})")
    instance = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_PLUGIN, INSTANCE)
    out: dict[str, np.ndarray] = {}
    for i in range(m.nsensor):
        if (m.sensor_type[i] != mujoco.mjtSensor.mjSENS_PLUGIN or instance < 0
                or m.sensor_plugin[i] != instance):
            continue
        pair = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_SENSOR, i)[len(SENSOR_PREFIX):]
        adr = int(m.sensor_adr[i])
        for k, channel in enumerate(CHANNELS):
            out[f"{pair}.{channel}"] = data[..., adr + k].copy()
    return out


def dissipated(m: mujoco.MjModel, d: mujoco.MjData) -> float:
    """The contacts' dissipated energy (J): the act of `contact_dissipation` (0 without it)."""
    act = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, DISSIPATION)
    return float(d.act[m.actuator_actadr[act]]) if act >= 0 else 0.0


def largest_depths(m: mujoco.MjModel, d: mujoco.MjData) -> np.ndarray:
    """The plugin's hysteresis state: the largest depth reached per pair (m), a view into
    d.plugin_state (writable)."""
    instance = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_PLUGIN, INSTANCE)
    if instance < 0:
        raise ValueError("the model has no vom.contact instance")
    adr, n = int(m.plugin_stateadr[instance]), int(m.plugin_statenum[instance])
    return d.plugin_state[adr:adr + n]
