/* vom.contact: ellipsoid-plane penalty contact (the occupant against the interior, as in
 * ATB/CVS and MADYMO) as a MuJoCo engine plugin. The law and its reasons are in
 * vom_mj/laws/contact.py (the Python reference this file mirrors); its equations in laws.c.
 *
 * Why not MuJoCo's own contacts: they are constraints (d->nefc > 0), which vom.forcing's exact
 * forced motion excludes, and their solref "direct stiffness" (-k, -b) is an acceleration-level
 * reference: a sphere pressed into a plane by a constant force in MuJoCo 4.0.1 settles at
 * F / (k x) = 9.11 (F = 10 N) and 15.5 (100 N) for m = 1 kg, 89.8 and 91.1 for m = 10 kg, with
 * solref = (-1e4, -200) and the default solimp. Here the force is the law's, N against m.
 *
 * One instance holds every pair. It is
 *   passive  (mjPLUGIN_PASSIVE): adds each pair's generalized force (J_E(x) - J_P(x))' F,
 *            F = F_n n + F_t at the deepest point x, to qfrc_passive; no constraint is made;
 *   actuator (mjPLUGIN_ACTUATOR): when an actuator `contact_dissipation` (actdim 1) is bound to
 *            the instance, its act is the dissipated energy (J): damping and friction as its
 *            act_dot, hysteresis added by `advance` at each step's end; the actuator applies no
 *            force. As an actuator
 *            plugin its instance must come before vom.forcing's (forcing.c checks that);
 *   sensor   (mjPLUGIN_SENSOR, velocity stage): per pair, a sensor `contact_<pair>` bound to the
 *            instance reads depth (m), normal force (N), friction force magnitude (N), stored
 *            elastic energy (J).
 * Plugin state: the largest depth reached per pair (hysteresis), held within a step and updated
 * after it by `advance` (which recomputes the kinematics of the new positions with
 * mj_kinematics, and adds the hysteresis loss of the rise to the dissipation act).
 *
 * Config (per pair, in pair order; numbers as decimal text or base64 doubles, read by
 * ../forcing/arrays.c; vom_mj/model/contact.py writes them; SI):
 *   names           pair names (whitespace-separated; sensors are contact_<name>)
 *   ellipsoid_body plane_body   body names ("world" for the fixed interior)
 *   center (3) quat (4, w x y z) semi_axes (3)       the ellipsoid in its body
 *   point (3) normal (3) axis (3) extent (2)         the plane in its body; extent 0: unbounded
 *   stiffness (3: k1 k2 k3) damping friction slip_velocity (1 each)
 *   set_fraction unload_exponent (1 each; set_fraction 0: no hysteresis)
 *   damping_ramp (1 each, optional: 0 for all; the depth over which the damping grows from 0)
 * Every config error names the attribute (and the pair).
 *
 * Thread safety: per-simulation memory hangs off mjData (plugin_data, plugin_state).
 */

#include "contact.h"

#include <ctype.h>
#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <mujoco/mjplugin.h>
#include <mujoco/mujoco.h>

#include "../forcing/arrays.h"
#include "laws.h"

#define PLUGIN_NAME VOM_CONTACT_NAME
#define DISSIPATION "contact_dissipation"
#define SENSOR_PREFIX "contact_"

static const char* const kAttributes[] = {
  "names", "ellipsoid_body", "plane_body", "center", "quat", "semi_axes", "point", "normal",
  "axis", "extent", "stiffness", "damping", "friction", "slip_velocity", "set_fraction",
  "unload_exponent", "damping_ramp",
};

/* ------------------------------------------------------------------------------------------ */
/* configuration */

static void contact_free(Contact* c) {
  if (!c) return;
  free(c->pair);
  free(c->jac);
  free(c->snap);
  free(c->report);
  free(c);
}

/* the i-th whitespace-separated word of text into buf; its count when i < 0 */
static int word(const char* text, int i, char* buf, size_t nbuf) {
  int n = 0;
  const char* p = text ? text : "";
  for (;;) {
    while (*p && isspace((unsigned char)*p)) p++;
    if (!*p) return n;
    const char* start = p;
    while (*p && !isspace((unsigned char)*p)) p++;
    if (n == i) {
      snprintf(buf, nbuf, "%.*s", (int)(p - start), start);
      return n;
    }
    n++;
  }
}

static int pair_count(const mjModel* m, int instance) {
  return word(mj_getPluginConfig(m, instance, "names"), -1, NULL, 0);
}

/* `width` numbers per pair of attribute `key` into a new array (arrays.c's read_array) */
static double* per_pair(const mjModel* m, int instance, const char* key, int width, int npair,
                        char* err, size_t nerr) {
  double* out = NULL;
  long count = 0;
  if (read_array(m, instance, key, &out, &count, err, nerr)) {
    free(out);
    return NULL;
  }
  if (count != (long)width * npair) {
    snprintf(err, nerr, PLUGIN_NAME ": config '%s' has %ld numbers, expected %d (%d per pair, "
             "%d pairs named in 'names')", key, count, width * npair, width, npair);
    free(out);
    return NULL;
  }
  return out;
}

static int body_of(const mjModel* m, int instance, const char* key, int i, const char* pair,
                   char* err, size_t nerr) {
  char name[256] = "";
  const char* text = mj_getPluginConfig(m, instance, key);
  int n = word(text, -1, NULL, 0);
  if (n != pair_count(m, instance)) {
    snprintf(err, nerr, PLUGIN_NAME ": config '%s' has %d body names for %d pairs", key, n,
             pair_count(m, instance));
    return -1;
  }
  word(text, i, name, sizeof(name));
  int id = mj_name2id(m, mjOBJ_BODY, name);
  if (id < 0) {
    snprintf(err, nerr, PLUGIN_NAME ": config '%s' of pair '%s': no body named '%s'", key, pair,
             name);
  }
  return id;
}

static double norm3(const double* a) {
  return sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]);
}

#define REFUSE(key, ...)                                                                 \
  do {                                                                                   \
    char what_[256];                                                                     \
    snprintf(what_, sizeof(what_), __VA_ARGS__);                                         \
    snprintf(err, nerr, PLUGIN_NAME ": config '%s' of pair '%s': %s", key, name, what_); \
    return -1;                                                                           \
  } while (0)

enum { C_CENTER, C_QUAT, C_AXES, C_POINT, C_NORMAL, C_AXIS, C_EXTENT, C_K, C_DAMPING,
       C_FRICTION, C_V0, C_SET, C_EXPONENT, C_RAMP, NCOL };
static const char* const kColumn[NCOL] = {
  "center", "quat", "semi_axes", "point", "normal", "axis", "extent", "stiffness", "damping",
  "friction", "slip_velocity", "set_fraction", "unload_exponent", "damping_ramp",
};
static const int kWidth[NCOL] = {3, 4, 3, 3, 3, 3, 2, 3, 1, 1, 1, 1, 1, 1};
/* columns that may be left out of the config (then 0 for every pair) */
static const int kOptional[NCOL] = {0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 1};

/* pair i's law and geometry from the config columns, validated as ContactPair validates */
static int set_pair(Pair* p, const char* name, double* const* col, int i, char* err,
                    size_t nerr) {
  const double* a = col[C_AXES] + 3 * i;
  const double* k = col[C_K] + 3 * i;
  const double* quat = col[C_QUAT] + 4 * i;
  const double* normal = col[C_NORMAL] + 3 * i;
  const double* axis = col[C_AXIS] + 3 * i;
  const double* extent = col[C_EXTENT] + 2 * i;
  if (!(a[0] > 0 && a[1] > 0 && a[2] > 0)) REFUSE("semi_axes", "%g %g %g: each must be > 0 m",
                                                  a[0], a[1], a[2]);
  if (!(k[0] >= 0 && k[1] >= 0 && k[2] >= 0 && k[0] + k[1] + k[2] > 0)) {
    REFUSE("stiffness", "%g %g %g: k1, k2, k3 must be >= 0 (N/m, N/m^2, N/m^3), not all 0", k[0],
           k[1], k[2]);
  }
  double qn = sqrt(quat[0] * quat[0] + quat[1] * quat[1] + quat[2] * quat[2] + quat[3] * quat[3]);
  if (!(qn > 1e-12)) REFUSE("quat", "a non-zero quaternion is required");
  if (!(norm3(normal) > 1e-12)) REFUSE("normal", "a non-zero vector is required");
  for (int j = 0; j < 3; j++) p->n[j] = normal[j] / norm3(normal);
  double un = axis[0] * p->n[0] + axis[1] * p->n[1] + axis[2] * p->n[2];
  for (int j = 0; j < 3; j++) p->u[j] = axis[j] - un * p->n[j];
  double ax = norm3(axis);
  if (!(norm3(p->u) > 1e-9 * (ax > 1 ? ax : 1))) {
    REFUSE("axis", "a vector not parallel to the normal is required");
  }
  double len = norm3(p->u);
  for (int j = 0; j < 3; j++) p->u[j] /= len;
  mju_cross(p->v, p->n, p->u);
  for (int j = 0; j < 2; j++) {
    if (!(extent[j] >= 0)) REFUSE("extent", "%g: each half extent must be > 0 m (0: unbounded)",
                                  extent[j]);
    p->extent[j] = extent[j] > 0 ? extent[j] : INFINITY;
  }
  p->c = col[C_DAMPING][i];
  p->mu = col[C_FRICTION][i];
  p->v0 = col[C_V0][i];
  p->s = col[C_SET][i];
  p->q = col[C_EXPONENT][i];
  p->ramp = col[C_RAMP][i];
  if (!(p->c >= 0)) REFUSE("damping", "%g: must be >= 0 N s/m", p->c);
  if (!(p->ramp >= 0)) REFUSE("damping_ramp", "%g: must be >= 0 m (0: full damping from "
                              "first touch)", p->ramp);
  if (!(p->mu >= 0)) REFUSE("friction", "%g: mu must be >= 0", p->mu);
  if (!(p->v0 > 0)) REFUSE("slip_velocity", "%g: must be > 0 m/s", p->v0);
  if (!(p->s >= 0 && p->s < 1)) REFUSE("set_fraction", "%g: allowed range is [0, 1) (0: no "
                                       "hysteresis)", p->s);
  int degree = k[2] > 0 ? 3 : (k[1] > 0 ? 2 : 1);
  if (!(p->q >= degree)) {
    REFUSE("unload_exponent", "%g: must be >= %d, the degree of the loading law", p->q, degree);
  }
  double qu[4] = {quat[0] / qn, quat[1] / qn, quat[2] / qn, quat[3] / qn};
  mju_quat2Mat(p->rot, qu);
  memcpy(p->center, col[C_CENTER] + 3 * i, sizeof(double) * 3);
  memcpy(p->axes, a, sizeof(double) * 3);
  memcpy(p->point, col[C_POINT] + 3 * i, sizeof(double) * 3);
  memcpy(p->k, k, sizeof(double) * 3);
  return 0;
}

static Contact* contact_new(const mjModel* m, int instance, char* err, size_t nerr) {
  Contact* c = (Contact*)calloc(1, sizeof(Contact));
  double* col[NCOL] = {NULL};
  if (!c) {
    snprintf(err, nerr, PLUGIN_NAME ": out of memory");
    return NULL;
  }
  c->npair = pair_count(m, instance);
  if (c->npair < 1) {
    snprintf(err, nerr, PLUGIN_NAME ": config 'names' names no pair (one name per pair)");
    goto fail;
  }
  int np = c->npair;
  c->pair = (Pair*)calloc((size_t)np, sizeof(Pair));
  c->jac = (mjtNum*)calloc((size_t)(6 * m->nv + 1), sizeof(mjtNum));
  c->report = (mjtNum*)calloc((size_t)(CONTACT_SENSOR_DIM * np), sizeof(mjtNum));
  c->nsnap = m->nq + m->nv + m->na + m->npluginstate;
  c->snap = (mjtNum*)calloc((size_t)c->nsnap + 1, sizeof(mjtNum));
  if (!c->pair || !c->jac || !c->report || !c->snap) {
    snprintf(err, nerr, PLUGIN_NAME ": out of memory");
    goto fail;
  }
  for (int j = 0; j < NCOL; j++) {
    const char* given = mj_getPluginConfig(m, instance, kColumn[j]);
    if (kOptional[j] && (!given || !given[0])) {
      col[j] = (double*)calloc((size_t)(kWidth[j] * (np > 0 ? np : 1)), sizeof(double));
    } else {
      col[j] = per_pair(m, instance, kColumn[j], kWidth[j], np, err, nerr);
    }
    if (!col[j]) goto fail;
  }
  const char* names = mj_getPluginConfig(m, instance, "names");
  for (int i = 0; i < np; i++) {
    Pair* p = c->pair + i;
    char name[256];
    word(names, i, name, sizeof(name));
    for (int j = 0; j < i; j++) {
      char other[256];
      word(names, j, other, sizeof(other));
      if (!strcmp(name, other)) {
        snprintf(err, nerr, PLUGIN_NAME ": config 'names': pair name '%s' is given twice", name);
        goto fail;
      }
    }
    p->ebody = body_of(m, instance, "ellipsoid_body", i, name, err, nerr);
    if (p->ebody < 0) goto fail;
    p->pbody = body_of(m, instance, "plane_body", i, name, err, nerr);
    if (p->pbody < 0) goto fail;
    if (p->ebody == p->pbody) {
      snprintf(err, nerr, PLUGIN_NAME ": config 'plane_body' of pair '%s': the ellipsoid and the "
               "plane are on the same body", name);
      goto fail;
    }
    if (set_pair(p, name, col, i, err, nerr)) goto fail;
    if (p->s > 0) c->hysteresis = 1;
    p->sensor_adr = -1;
  }

  c->diss_actuator = mj_name2id(m, mjOBJ_ACTUATOR, DISSIPATION);
  c->diss_adr = -1;
  if (c->diss_actuator >= 0) {
    if (m->actuator_plugin[c->diss_actuator] != instance ||
        m->actuator_actnum[c->diss_actuator] != 1) {
      c->diss_actuator = -1;  /* not ours (e.g. the reference path's): leave it alone */
    } else {
      c->diss_adr = m->actuator_actadr[c->diss_actuator];
    }
  }

  for (int s = 0; s < m->nsensor; s++) {
    if (m->sensor_type[s] != mjSENS_PLUGIN || m->sensor_plugin[s] != instance) continue;
    const char* sname = mj_id2name(m, mjOBJ_SENSOR, s);
    int found = -1;
    for (int i = 0; sname && i < np && found < 0; i++) {
      char name[256], full[300];
      word(names, i, name, sizeof(name));
      snprintf(full, sizeof(full), SENSOR_PREFIX "%s", name);
      if (!strcmp(full, sname)) found = i;
    }
    if (found < 0) {
      snprintf(err, nerr, PLUGIN_NAME ": sensor '%s': expected the name " SENSOR_PREFIX
               "<pair>, <pair> one of config 'names'", sname ? sname : "(unnamed)");
      goto fail;
    }
    c->pair[found].sensor_adr = m->sensor_adr[s];
    c->nsensor++;
  }
  for (int j = 0; j < NCOL; j++) free(col[j]);
  return c;

fail:
  for (int j = 0; j < NCOL; j++) free(col[j]);
  contact_free(c);
  return NULL;
}

/* ------------------------------------------------------------------------------------------ */
/* evaluation */

/* pair p's plane (point, normal, axes) and deepest point x in the world at the positions in d;
 * returns the depth (p - x).n, or 0 where x lies outside the rectangle or above the plane */
static double geometry(const mjData* d, const Pair* p, double point[3], double n[3],
                       double x[3]) {
  const mjtNum* re = d->xmat + 9 * p->ebody;
  const mjtNum* rp = d->xmat + 9 * p->pbody;
  double center[3], rot[9], u[3], v[3], r[3];
  mju_mulMatVec3(center, re, p->center);
  mju_addTo3(center, d->xpos + 3 * p->ebody);
  mju_mulMatMat(rot, re, p->rot, 3, 3, 3);
  mju_mulMatVec3(n, rp, p->n);
  mju_mulMatVec3(u, rp, p->u);
  mju_mulMatVec3(v, rp, p->v);
  mju_mulMatVec3(point, rp, p->point);
  mju_addTo3(point, d->xpos + 3 * p->pbody);
  contact_support_point(center, rot, p->axes, n, x);
  mju_sub3(r, x, point);
  if (!(fabs(mju_dot3(r, u)) <= p->extent[0] && fabs(mju_dot3(r, v)) <= p->extent[1])) return 0;
  double delta = -mju_dot3(r, n);
  return delta > 0 ? delta : 0;
}

/* every pair at the state in d: adds the generalized forces to qfrc (NULL: not), fills the
 * report, returns the dissipated power */
static mjtNum evaluate(const mjModel* m, mjData* d, int instance, Contact* c, mjtNum* qfrc) {
  int nv = (int)m->nv;
  const mjtNum* dmax = d->plugin_state + m->plugin_stateadr[instance];
  mjtNum power = 0;
  mjtNum* je = c->jac;
  mjtNum* jp = c->jac + 3 * nv;
  for (int i = 0; i < c->npair; i++) {
    const Pair* p = c->pair + i;
    mjtNum* rep = c->report + CONTACT_SENSOR_DIM * i;
    double point[3], n[3], x[3];
    double delta = geometry(d, p, point, n, x);
    mju_zero(rep, CONTACT_SENSOR_DIM);
    rep[0] = delta;
    if (delta <= 0) continue;
    double dm = dmax[i] > delta ? dmax[i] : delta;
    if (p->s > 0 && delta <= p->s * dm) continue;
    mj_jac(m, d, je, NULL, x, p->ebody);
    mj_jac(m, d, jp, NULL, x, p->pbody);
    double rel[3], slip[3], ft[3], force[3];
    for (int j = 0; j < 3; j++) {  /* v_E(x) - v_P(x) */
      rel[j] = 0;
      for (int k = 0; k < nv; k++) rel[j] += (je[j * nv + k] - jp[j * nv + k]) * d->qvel[k];
    }
    double rn = mju_dot3(rel, n);
    double rate = -rn;
    for (int j = 0; j < 3; j++) slip[j] = rel[j] - rn * n[j];
    double el = contact_elastic_force(p->k, p->s, p->q, delta, dmax[i]);
    double fn = contact_normal_force(el, p->c, rate, delta, p->ramp);
    contact_friction_force(p->mu, fn, slip, p->v0, ft);
    for (int j = 0; j < 3; j++) force[j] = fn * n[j] + ft[j];
    if (qfrc) {
      for (int k = 0; k < nv; k++) {
        qfrc[k] += (je[k] - jp[k]) * force[0] + (je[nv + k] - jp[nv + k]) * force[1] +
                   (je[2 * nv + k] - jp[2 * nv + k]) * force[2];
      }
    }
    double ftv = mju_dot3(ft, slip);
    rep[1] = fn;
    rep[2] = mju_norm3(ft);
    rep[3] = contact_elastic_energy(p->k, p->s, p->q, delta, dmax[i]);
    power += (fn - el) * rate - ftv;
  }
  return power;
}

static void snapshot(const mjModel* m, const mjData* d, mjtNum* out) {
  memcpy(out, d->qpos, sizeof(mjtNum) * (size_t)m->nq);
  memcpy(out + m->nq, d->qvel, sizeof(mjtNum) * (size_t)m->nv);
  memcpy(out + m->nq + m->nv, d->act, sizeof(mjtNum) * (size_t)m->na);
  memcpy(out + m->nq + m->nv + m->na, d->plugin_state, sizeof(mjtNum) * (size_t)m->npluginstate);
}

static int same_state(const mjModel* m, const mjData* d, const Contact* c) {
  mjtNum* tmp = c->snap;
  size_t at = 0;
  if (memcmp(tmp, d->qpos, sizeof(mjtNum) * (size_t)m->nq)) return 0;
  at += (size_t)m->nq;
  if (memcmp(tmp + at, d->qvel, sizeof(mjtNum) * (size_t)m->nv)) return 0;
  at += (size_t)m->nv;
  if (memcmp(tmp + at, d->act, sizeof(mjtNum) * (size_t)m->na)) return 0;
  at += (size_t)m->na;
  return !memcmp(tmp + at, d->plugin_state, sizeof(mjtNum) * (size_t)m->npluginstate);
}

static void evaluate_cached(const mjModel* m, mjData* d, int instance, Contact* c) {
  if (c->cache_valid && same_state(m, d, c)) return;
  c->power = evaluate(m, d, instance, c, NULL);
  snapshot(m, d, c->snap);
  c->cache_valid = 1;
}

/* ------------------------------------------------------------------------------------------ */
/* plugin callbacks */

static int contact_nstate(const mjModel* m, int instance) {
  return pair_count(m, instance);  /* the largest depth reached, per pair */
}

static int contact_nsensordata(const mjModel* m, int instance, int sensor_id) {
  (void)m;
  (void)instance;
  (void)sensor_id;
  return CONTACT_SENSOR_DIM;
}

static int contact_init(const mjModel* m, mjData* d, int instance) {
  char err[512] = "";
  Contact* c = contact_new(m, instance, err, sizeof(err));
  if (!c) {
    mju_error("%s", err);
    return -1;
  }
  d->plugin_data[instance] = (uintptr_t)c;
  return 0;
}

static void contact_destroy(mjData* d, int instance) {
  contact_free((Contact*)d->plugin_data[instance]);
  d->plugin_data[instance] = 0;
}

static void contact_reset(const mjModel* m, mjtNum* plugin_state, void* plugin_data,
                          int instance) {
  mju_zero(plugin_state, pair_count(m, instance));
  if (plugin_data) ((Contact*)plugin_data)->cache_valid = 0;
}

static void contact_copy(mjData* dest, const mjModel* m, const mjData* src, int instance) {
  (void)m;
  (void)src;
  Contact* c = (Contact*)dest->plugin_data[instance];
  if (c) c->cache_valid = 0;
}

static void contact_compute(const mjModel* m, mjData* d, int instance, int capability_bit) {
  Contact* c = (Contact*)d->plugin_data[instance];
  if (!c) return;
  if (capability_bit & mjPLUGIN_PASSIVE) {
    c->power = evaluate(m, d, instance, c, d->qfrc_passive);
    snapshot(m, d, c->snap);
    c->cache_valid = 1;
  }
  if ((capability_bit & mjPLUGIN_SENSOR) && c->nsensor) {
    evaluate_cached(m, d, instance, c);
    for (int i = 0; i < c->npair; i++) {
      if (c->pair[i].sensor_adr < 0) continue;
      memcpy(d->sensordata + c->pair[i].sensor_adr, c->report + CONTACT_SENSOR_DIM * i,
             sizeof(mjtNum) * CONTACT_SENSOR_DIM);
    }
  }
  if ((capability_bit & mjPLUGIN_ACTUATOR) && c->diss_actuator >= 0) {
    d->actuator_force[c->diss_actuator] = 0.0;  /* a state only: the forces are passive */
  }
}

static void contact_act_dot(const mjModel* m, mjData* d, int instance) {
  Contact* c = (Contact*)d->plugin_data[instance];
  if (!c || c->diss_adr < 0) return;
  evaluate_cached(m, d, instance, c);
  d->act_dot[c->diss_adr] = c->power;
}

/* after a step (time and state advanced): dmax = max(dmax, depth at the new positions), the
 * hysteresis loss of the rise added to the dissipated energy (ContactLaws.advance) */
static void contact_advance(const mjModel* m, mjData* d, int instance) {
  Contact* c = (Contact*)d->plugin_data[instance];
  if (!c || !c->hysteresis) return;
  mj_kinematics(m, d);
  mjtNum* dmax = d->plugin_state + m->plugin_stateadr[instance];
  mjtNum loss = 0;
  for (int i = 0; i < c->npair; i++) {
    const Pair* p = c->pair + i;
    if (p->s <= 0) continue;
    double point[3], n[3], x[3];
    double delta = geometry(d, p, point, n, x);
    if (delta > dmax[i]) {
      loss += contact_hysteresis_loss(p->k, p->s, p->q, dmax[i], delta);
      dmax[i] = delta;
    }
  }
  if (c->diss_adr >= 0) d->act[c->diss_adr] += loss;
  c->cache_valid = 0;
}

void vom_contact_register(void) {
  base64_init();
  mjpPlugin plugin;
  mjp_defaultPlugin(&plugin);
  plugin.name = PLUGIN_NAME;
  plugin.capabilityflags |= mjPLUGIN_PASSIVE | mjPLUGIN_ACTUATOR | mjPLUGIN_SENSOR;
  plugin.needstage = mjSTAGE_VEL;  /* the forces depend on velocities (damping, friction) */
  plugin.nattribute = (int)(sizeof(kAttributes) / sizeof(kAttributes[0]));
  plugin.attributes = kAttributes;
  plugin.nstate = contact_nstate;
  plugin.nsensordata = contact_nsensordata;
  plugin.init = contact_init;
  plugin.destroy = contact_destroy;
  plugin.copy = contact_copy;
  plugin.reset = contact_reset;
  plugin.compute = contact_compute;
  plugin.actuator_act_dot = contact_act_dot;
  plugin.advance = contact_advance;
  mjp_registerPlugin(&plugin);
}
