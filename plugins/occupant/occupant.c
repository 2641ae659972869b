/* vom.occupant: every joint moment law of Bowman's Vehicle Occupant Model (SPEC §4) as a
 * MuJoCo engine plugin. This file holds the plugin's callbacks and its registration; its config
 * and the binding of its actuators and sensors are read by config.c, the joint quantities are in
 * quantities.c, the laws in laws.c, their evaluation over the occupant in evaluate.c.
 *
 * One plugin instance covers the whole occupant (torso joints 1..n-1, N-T, N-H, H-T, neck
 * length): the laws share the body axes, angular velocities and Jacobians, so one pass over the
 * occupant per evaluation is cheapest, and one <instance> is all the MJCF needs.
 *
 *   passive  (mjPLUGIN_PASSIVE): adds the generalized force of every law to qfrc_passive;
 *   actuator (mjPLUGIN_ACTUATOR): the Maxwell muscle forces are `act` states of actuators bound
 *            to this instance (actdim 1, named <prefix>muscle_<element>); actuator_act_dot writes
 *            their rates (so RK4 integrates them with the rest of the state) and, when an actuator
 *            <prefix>dissipation is bound too, the dissipated power (its act = dissipated energy, J).
 *            The actuators apply no force of their own.
 *   sensor   (mjPLUGIN_SENSOR, velocity stage): per joint, each law's moment as the reference
 *            reports it (physics.Laws.evaluate's JointState.moments), and optionally the joint
 *            quantities and their rates, in plugin sensors bound to this instance and named
 *            <prefix>moments_<joint> / <prefix>quantities_<joint> (see SENSORS in occupant.h).
 *            An instance with no sensors skips them at once.
 *
 * The C is a line-by-line mirror of the Python reference (vom_mj/laws/kinematics.py,
 * vom_mj/laws/elements.py, vom_mj/laws/reference.py Laws.evaluate); keep the two in step. Units
 * SI, angles in radians; body axes are Bowman's (i forward, j right, k down along the body) in
 * MuJoCo world components.
 *
 * Thread safety: all per-simulation memory hangs off mjData (plugin_data, the mjData stack);
 * compute mutates nothing global, so many mjData may run in parallel (mujoco.rollout).
 */

#include "occupant.h"

#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <mujoco/mjplugin.h>
#include <mujoco/mujoco.h>

#include "config.h"
#include "evaluate.h"
#include "quantities.h"

#define PLUGIN_NAME VOM_OCCUPANT_NAME

/* ------------------------------------------------------------------------------------------ */
/* plugin callbacks */

static void snapshot(const mjModel* m, const mjData* d, mjtNum* out) {
  memcpy(out, d->qpos, sizeof(mjtNum) * (size_t)m->nq);
  memcpy(out + m->nq, d->qvel, sizeof(mjtNum) * (size_t)m->nv);
  memcpy(out + m->nq + m->nv, d->act, sizeof(mjtNum) * (size_t)m->na);
}

static int same_state(const mjModel* m, const mjData* d, const mjtNum* snap) {
  return !memcmp(snap, d->qpos, sizeof(mjtNum) * (size_t)m->nq) &&
         !memcmp(snap + m->nq, d->qvel, sizeof(mjtNum) * (size_t)m->nv) &&
         !memcmp(snap + m->nq + m->nv, d->act, sizeof(mjtNum) * (size_t)m->na);
}

static int vom_nstate(const mjModel* m, int instance) {
  (void)m;
  (void)instance;
  return 0;
}

static int vom_init(const mjModel* m, mjData* d, int instance) {
  char err[512] = "";
  Occupant* o = occupant_new(m, instance, err, sizeof(err));
  if (!o) {
    mju_error("%s", err);
    return -1;
  }
  d->plugin_data[instance] = (uintptr_t)o;
  return 0;
}

static void vom_destroy(mjData* d, int instance) {
  occupant_free((Occupant*)d->plugin_data[instance]);
  d->plugin_data[instance] = 0;
}

/* A reset keeps the config read at init, unless the model's config 'revision' differs from the
 * one read: then the whole config is read again (a sweep rewrites the laws' coefficients and
 * elastic references in m->plugin_attr of one compiled model, with a new revision, and resets
 * the same mjData for its next case). The new config must fit the same model (muscles, sensors
 * and bodies are bound again and checked); a bad one is refused with mju_error naming the
 * attribute, and the instance keeps its previous config. */
static void vom_reset(const mjModel* m, mjtNum* plugin_state, void* plugin_data, int instance) {
  (void)plugin_state;
  Occupant* o = (Occupant*)plugin_data;
  if (!o) return;
  const char* rev = mj_getPluginConfig(m, instance, "revision");
  if (strcmp(rev ? rev : "", o->revision)) {
    char err[512] = "";
    Occupant* fresh = occupant_new(m, instance, err, sizeof(err));
    if (!fresh) {
      mju_error("%s", err);
      return;
    }
    occupant_clear(o);
    *o = *fresh;  /* o's address is what d->plugin_data holds: keep it */
    free(fresh);
  }
  o->cache_valid = 0;
}

static void vom_copy(mjData* dest, const mjModel* m, const mjData* src, int instance) {
  (void)m;
  (void)src;
  Occupant* o = (Occupant*)dest->plugin_data[instance];
  if (o) o->cache_valid = 0;
}

/* Dimension of one of this instance's sensors, from its name (called when the model is made:
 * names and config are in m by then; MuJoCo turns the error into a compile error). */
static int vom_nsensordata(const mjModel* m, int instance, int sensor_id) {
  char err[512] = "";
  int dim = occupant_sensor_dim(m, instance, sensor_id, err, sizeof(err));
  if (dim < 0) {
    mju_error("%s", err);
    return 0;
  }
  return dim;
}

/* Evaluate unless the cached evaluation is of this state (the rates and, with sensors, the
 * reports are cached together). */
static void evaluate_cached(const mjModel* m, mjData* d, Occupant* o) {
  if (o->cache_valid && same_state(m, d, o->snap)) return;
  o->power = occupant_evaluate(m, d, o, NULL, o->rate, o->nsensor ? o->report : NULL);
  snapshot(m, d, o->snap);
  o->cache_valid = 1;
}

static void vom_compute(const mjModel* m, mjData* d, int instance, int capability_bit) {
  Occupant* o = (Occupant*)d->plugin_data[instance];
  if (!o) return;
  if (capability_bit & mjPLUGIN_PASSIVE) {
    o->power = occupant_evaluate(m, d, o, d->qfrc_passive, o->rate,
                                 o->nsensor ? o->report : NULL);
    snapshot(m, d, o->snap);
    o->cache_valid = 1;
  }
  if ((capability_bit & mjPLUGIN_SENSOR) && o->nsensor) {
    /* velocity stage: mj_passive has just evaluated this state, so this is a copy */
    evaluate_cached(m, d, o);
    for (int i = 0; i < o->nsensor; i++) {
      const Sensor* s = o->sens + i;
      const mjtNum* b = o->report + REPORT_WIDTH * s->block;
      mjtNum* out = d->sensordata + s->adr;
      if (s->what == SENSE_MOMENTS) {
        memcpy(out, b, sizeof(mjtNum) * (size_t)vom_report_moments[s->kind]);
      } else {
        memcpy(out, b + MOM_SLOTS, sizeof(mjtNum) * (size_t)vom_report_values[s->kind]);
        memcpy(out + vom_report_values[s->kind], b + MOM_SLOTS + VAL_SLOTS,
               sizeof(mjtNum) * (size_t)vom_report_rates[s->kind]);
      }
    }
  }
  if (capability_bit & mjPLUGIN_ACTUATOR) {
    /* the Maxwell actuators carry states only; their forces enter through qfrc_passive */
    for (int s = 0; s < o->nslot; s++) {
      if (o->mus[s].actuator >= 0) d->actuator_force[o->mus[s].actuator] = 0.0;
    }
    if (o->diss_actuator >= 0) d->actuator_force[o->diss_actuator] = 0.0;
  }
}

static void vom_act_dot(const mjModel* m, mjData* d, int instance) {
  Occupant* o = (Occupant*)d->plugin_data[instance];
  if (!o) return;
  /* passive forces were skipped or the state changed since: evaluate again */
  evaluate_cached(m, d, o);
  for (int s = 0; s < o->nslot; s++) {
    if (o->mus[s].actuator >= 0) d->act_dot[o->mus[s].adr] = o->rate[s];
  }
  if (o->diss_adr >= 0) d->act_dot[o->diss_adr] = o->power;
}

void vom_occupant_register(void) {
  mjpPlugin plugin;
  mjp_defaultPlugin(&plugin);
  plugin.name = PLUGIN_NAME;
  plugin.capabilityflags |= mjPLUGIN_PASSIVE | mjPLUGIN_ACTUATOR | mjPLUGIN_SENSOR;
  /* the moments depend on velocities (dampers) and act (muscles): velocity stage, after
   * mj_passive has evaluated the same state */
  plugin.needstage = mjSTAGE_VEL;
  plugin.nsensordata = vom_nsensordata;
  plugin.nattribute = vom_occupant_nattribute;
  plugin.attributes = vom_occupant_attributes;
  plugin.nstate = vom_nstate;
  plugin.init = vom_init;
  plugin.destroy = vom_destroy;
  plugin.copy = vom_copy;
  plugin.reset = vom_reset;
  plugin.compute = vom_compute;
  plugin.actuator_act_dot = vom_act_dot;
  mjp_registerPlugin(&plugin);
}
