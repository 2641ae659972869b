/* vom.occupant: every joint moment law of Bowman's Vehicle Occupant Model (SPEC §4) as a
 * MuJoCo engine plugin.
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
 *            <prefix>moments_<joint> / <prefix>quantities_<joint> (see SENSORS below). An
 *            instance with no sensors skips them at once.
 *
 * This is a line-by-line mirror of the Python reference (vom_mj/kinematics.py, vom_mj/laws.py,
 * vom_mj/physics.py Laws.evaluate); keep the two in step. Units SI, angles in radians; body
 * axes are Bowman's (i forward, j right, k down along the body) in MuJoCo world components.
 *
 * Configuration (all strings of whitespace-separated numbers, written by vom_mj/plugin.py with
 * full precision). Joint blocks are, in order, torso joints 1..n-1, then nt, nh, ht (n + 2):
 *   n                     number of torso elements
 *   prefix                prefix of body/joint/actuator names (default "")
 *   element_length, element_offset                     n values (l_i, t_i)
 *   stop_front stop_back stop_side stop_twist ramp    one value per joint block
 *   stop_bending_k stop_bending_c stop_twist_k stop_twist_c
 *   elastic_bending_k elastic_bending_c elastic_twist_k elastic_twist_c
 *                         3 per block (linear, quadratic, cubic)
 *   muscle_bending muscle_twist                        4 per block (a1 a2 a3 level)
 *   neck_l_eq (1), neck_k (3), neck_c (3), neck_muscle (4)
 *   slide_origin (3)      neck vector (e_1 components) where the neck slides read 0
 *   ref_w0 (3(n-1)), ref_psi0 (n-1), ref_s0 (3), ref_c0 (3), ref_psih0 (1): elastic references
 *
 * Thread safety: all per-simulation memory hangs off mjData (plugin_data, the mjData stack);
 * compute mutates nothing global, so many mjData may run in parallel (mujoco.rollout).
 */

#include <math.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <mujoco/mjplugin.h>
#include <mujoco/mujoco.h>

#define PLUGIN_NAME "vom.occupant"
#define TINY 1e-14
#define HALF_PI (3.14159265358979323846 / 2)
#define NCOEF 3
#define NMUSCLE 4

/* ------------------------------------------------------------------------------------------ */
/* SENSORS: per-joint reports. Joints (report blocks) are joint1..joint<n-1>, nt, nh, ht, length.
 * A moments_<joint> sensor holds that joint's moments (N m; N for the length) in this order
 * (the keys of JointState.moments; a muscle whose element is inactive reads 0, where the
 * reference has no key):
 *   torso joint  stop twist_stop elastic elastic_twist muscle muscle_twist      (6)
 *   nt, nh       stop elastic muscle                                            (3)
 *   ht           twist_stop elastic_twist muscle                                (3)
 *   length       kelvin muscle                                                  (2)
 * A quantities_<joint> sensor holds JointState.values then JointState.rates (rad, m; /s):
 *   torso joint  R Theta psi S, R_dot psi_dot S_dot                             (7)
 *   nt, nh       R Theta S, R_dot Theta_dot S_dot                               (6)
 *   ht           psi, psi_dot                                                   (2)
 *   length       l, l_dot                                                       (2)
 * Each block of the report buffer is [moments (MOM_SLOTS) | values (VAL_SLOTS) | rates]. */
enum { KIND_TORSO, KIND_NT, KIND_NH, KIND_HT, KIND_LENGTH };
enum { SENSE_MOMENTS, SENSE_QUANTITIES };
#define MOM_SLOTS 6
#define VAL_SLOTS 4
#define RATE_SLOTS 3
#define REPORT_WIDTH (MOM_SLOTS + VAL_SLOTS + RATE_SLOTS)
static const int kMoments[] = {6, 3, 3, 3, 2};
static const int kValues[] = {4, 3, 3, 1, 1};
static const int kRates[] = {3, 3, 3, 1, 1};

/* ------------------------------------------------------------------------------------------ */
/* configuration */

static const char* const kAttributes[] = {
  "n", "prefix", "element_length", "element_offset",
  "stop_front", "stop_back", "stop_side", "stop_twist", "ramp",
  "stop_bending_k", "stop_bending_c", "stop_twist_k", "stop_twist_c",
  "elastic_bending_k", "elastic_bending_c", "elastic_twist_k", "elastic_twist_c",
  "muscle_bending", "muscle_twist",
  "neck_l_eq", "neck_k", "neck_c", "neck_muscle", "slide_origin",
  "ref_w0", "ref_psi0", "ref_s0", "ref_c0", "ref_psih0",
};

typedef struct {
  double front, back, side, twist, ramp;
  double sbk[NCOEF], sbc[NCOEF], stk[NCOEF], stc[NCOEF];
  double ebk[NCOEF], ebc[NCOEF], etk[NCOEF], etc[NCOEF];
  double mb[NMUSCLE], mt[NMUSCLE];  /* a1 a2 a3 level */
} Block;

/* one Maxwell element: where its force lives and its coefficients */
typedef struct {
  int actuator;  /* actuator id, -1: inactive */
  int adr;       /* act address */
  double k, c;
} Maxwell;

/* one plugin sensor bound to the instance */
typedef struct {
  int adr;               /* sensordata address */
  int what;              /* SENSE_MOMENTS or SENSE_QUANTITIES */
  int block;             /* report block: torso joint i-1, then nt, nh, ht, length */
  int kind;              /* KIND_* of the block */
} Sensor;

typedef struct {
  int n, nbody;          /* torso elements; bodies = elements then head */
  int* body;             /* body ids (nbody) */
  double* length;        /* element lengths (n) */
  double* offset;        /* element joint offsets (n) */
  Block* blk;            /* n-1 torso joints, then nt, nh, ht */
  double l_eq, nk[NCOEF], nc[NCOEF];
  double origin[3];
  double* w0;            /* 3(n-1) */
  double* psi0;          /* n-1 */
  double s0[3], c0[3], psih0;
  int slide_qpos, slide_dof;
  int nslot;             /* 2(n-1) torso slots, then nt bending, nh bending, ht twist, length */
  Maxwell* mus;
  int diss_actuator, diss_adr;
  /* act_dot cache: the passive pass evaluates everything once; actuator_act_dot reuses it when
   * the state is unchanged (it always is inside mj_forward / an RK4 stage) */
  int cache_valid;
  int nsnap;
  mjtNum* snap;          /* qpos, qvel, act at the cached evaluation */
  mjtNum* rate;          /* act_dot per slot */
  mjtNum power;
  int nsensor;           /* plugin sensors bound to this instance (0: reports are skipped) */
  Sensor* sens;
  mjtNum* report;        /* REPORT_WIDTH per block (n + 3 blocks), cached with the rates */
} Occupant;

static void occupant_free(Occupant* o) {
  if (!o) return;
  free(o->body);
  free(o->length);
  free(o->offset);
  free(o->blk);
  free(o->w0);
  free(o->psi0);
  free(o->mus);
  free(o->snap);
  free(o->rate);
  free(o->sens);
  free(o->report);
  free(o);
}

/* Parse exactly `count` numbers of attribute `key` into out; message into err on failure. */
static int read_numbers(const mjModel* m, int instance, const char* key, double* out, int count,
                        char* err, size_t nerr) {
  const char* text = mj_getPluginConfig(m, instance, key);
  if (!text) text = "";
  const char* p = text;
  int got = 0;
  for (;;) {
    while (*p == ' ' || *p == '\t' || *p == '\n' || *p == '\r' || *p == ',') p++;
    if (!*p) break;
    char* end;
    double v = strtod(p, &end);
    if (end == p) {
      snprintf(err, nerr, PLUGIN_NAME ": config '%s' = '%.60s': not a number at '%.20s'",
               key, text, p);
      return -1;
    }
    if (got < count) out[got] = v;
    got++;
    p = end;
  }
  if (got != count) {
    snprintf(err, nerr, PLUGIN_NAME ": config '%s' has %d numbers, expected %d", key, got, count);
    return -1;
  }
  return 0;
}

/* Read one per-block field (stride `width` doubles within Block) for all blocks. */
static int read_blocks(const mjModel* m, int instance, const char* key, Occupant* o,
                       size_t field, int width, char* err, size_t nerr) {
  int nblk = o->n + 2;
  double* tmp = (double*)malloc(sizeof(double) * (size_t)(nblk * width + 1));
  if (!tmp) {
    snprintf(err, nerr, PLUGIN_NAME ": out of memory");
    return -1;
  }
  if (read_numbers(m, instance, key, tmp, nblk * width, err, nerr)) {
    free(tmp);
    return -1;
  }
  for (int b = 0; b < nblk; b++) {
    memcpy((char*)(o->blk + b) + field, tmp + b * width, sizeof(double) * (size_t)width);
  }
  free(tmp);
  return 0;
}

static int name_id(const mjModel* m, int type, const char* prefix, const char* name) {
  char full[512];
  snprintf(full, sizeof(full), "%s%s", prefix, name);
  return mj_name2id(m, type, full);
}

static const char* slot_name(int slot, int njoint, char* buf, size_t nbuf) {
  if (slot < 2 * njoint) {
    snprintf(buf, nbuf, "joint%d_%s", slot / 2 + 1, slot % 2 ? "twist" : "bending");
  } else {
    static const char* const neck[] = {"nt_bending", "nh_bending", "ht_twist", "neck_length"};
    snprintf(buf, nbuf, "%s", neck[slot - 2 * njoint]);
  }
  return buf;
}

/* config 'n': the number of torso elements, or -1 with a message */
static int read_n(const mjModel* m, int instance, char* err, size_t nerr) {
  double nval;
  if (read_numbers(m, instance, "n", &nval, 1, err, nerr)) return -1;
  if (!(nval >= 1 && nval <= 1000 && nval == floor(nval))) {
    snprintf(err, nerr, PLUGIN_NAME ": config 'n' = %g: allowed range is 1..1000 elements", nval);
    return -1;
  }
  return (int)nval;
}

/* What a sensor name asks for: <prefix>moments_<joint> or <prefix>quantities_<joint>, <joint>
 * one of joint1..joint<n-1>, nt, nh, ht, length. Returns 0, or -1 with a message in err. */
static int sensor_target(const char* name, const char* prefix, int n, Sensor* out, char* err,
                         size_t nerr) {
  static const char* const neck[] = {"nt", "nh", "ht", "length"};
  int nj = n - 1;
  size_t np = strlen(prefix);
  if (name && !strncmp(name, prefix, np)) {
    const char* rest = name + np;
    int ok = 1;
    if (!strncmp(rest, "moments_", 8)) {
      out->what = SENSE_MOMENTS;
      rest += 8;
    } else if (!strncmp(rest, "quantities_", 11)) {
      out->what = SENSE_QUANTITIES;
      rest += 11;
    } else {
      ok = 0;
    }
    for (int k = 0; ok && k < 4; k++) {
      if (!strcmp(rest, neck[k])) {
        out->block = nj + k;
        out->kind = KIND_NT + k;
        return 0;
      }
    }
    if (ok && !strncmp(rest, "joint", 5) && rest[5] >= '1' && rest[5] <= '9') {
      char* end;
      long i = strtol(rest + 5, &end, 10);
      if (*end == '\0' && i >= 1 && i <= nj) {
        out->block = (int)i - 1;
        out->kind = KIND_TORSO;
        return 0;
      }
    }
  }
  char torso[64] = "";
  if (nj >= 1) snprintf(torso, sizeof(torso), "joint1..joint%d, ", nj);
  snprintf(err, nerr, PLUGIN_NAME ": sensor '%s': expected the name %smoments_<joint> or "
           "%squantities_<joint>, <joint> one of %snt, nh, ht, length",
           name ? name : "(unnamed)", prefix, prefix, torso);
  return -1;
}

static int sensor_dim(const Sensor* s) {
  return s->what == SENSE_MOMENTS ? kMoments[s->kind] : kValues[s->kind] + kRates[s->kind];
}

static Occupant* occupant_new(const mjModel* m, int instance, char* err, size_t nerr) {
  Occupant* o = (Occupant*)calloc(1, sizeof(Occupant));
  if (!o) {
    snprintf(err, nerr, PLUGIN_NAME ": out of memory");
    return NULL;
  }
  o->n = read_n(m, instance, err, nerr);
  if (o->n < 0) goto fail;
  int n = o->n, nj = n - 1, nblk = n + 2;
  o->nbody = n + 1;
  o->body = (int*)calloc((size_t)o->nbody, sizeof(int));
  o->length = (double*)calloc((size_t)n, sizeof(double));
  o->offset = (double*)calloc((size_t)n, sizeof(double));
  o->blk = (Block*)calloc((size_t)nblk, sizeof(Block));
  o->w0 = (double*)calloc((size_t)(3 * nj + 1), sizeof(double));
  o->psi0 = (double*)calloc((size_t)(nj + 1), sizeof(double));
  o->nslot = 2 * nj + 4;
  o->mus = (Maxwell*)calloc((size_t)o->nslot, sizeof(Maxwell));
  o->rate = (mjtNum*)calloc((size_t)o->nslot, sizeof(mjtNum));
  o->nsnap = m->nq + m->nv + m->na;
  o->snap = (mjtNum*)calloc((size_t)o->nsnap + 1, sizeof(mjtNum));
  if (!o->body || !o->length || !o->offset || !o->blk || !o->w0 || !o->psi0 || !o->mus ||
      !o->rate || !o->snap) {
    snprintf(err, nerr, PLUGIN_NAME ": out of memory");
    goto fail;
  }

  const char* prefix = mj_getPluginConfig(m, instance, "prefix");
  if (!prefix) prefix = "";

  if (read_numbers(m, instance, "element_length", o->length, n, err, nerr)) goto fail;
  if (read_numbers(m, instance, "element_offset", o->offset, n, err, nerr)) goto fail;

#define BLOCK(key, member, width) \
  if (read_blocks(m, instance, key, o, offsetof(Block, member), width, err, nerr)) goto fail;
  BLOCK("stop_front", front, 1)
  BLOCK("stop_back", back, 1)
  BLOCK("stop_side", side, 1)
  BLOCK("stop_twist", twist, 1)
  BLOCK("ramp", ramp, 1)
  BLOCK("stop_bending_k", sbk, NCOEF)
  BLOCK("stop_bending_c", sbc, NCOEF)
  BLOCK("stop_twist_k", stk, NCOEF)
  BLOCK("stop_twist_c", stc, NCOEF)
  BLOCK("elastic_bending_k", ebk, NCOEF)
  BLOCK("elastic_bending_c", ebc, NCOEF)
  BLOCK("elastic_twist_k", etk, NCOEF)
  BLOCK("elastic_twist_c", etc, NCOEF)
  BLOCK("muscle_bending", mb, NMUSCLE)
  BLOCK("muscle_twist", mt, NMUSCLE)
#undef BLOCK

  double neck_muscle[NMUSCLE];
  if (read_numbers(m, instance, "neck_l_eq", &o->l_eq, 1, err, nerr)) goto fail;
  if (read_numbers(m, instance, "neck_k", o->nk, NCOEF, err, nerr)) goto fail;
  if (read_numbers(m, instance, "neck_c", o->nc, NCOEF, err, nerr)) goto fail;
  if (read_numbers(m, instance, "neck_muscle", neck_muscle, NMUSCLE, err, nerr)) goto fail;
  if (read_numbers(m, instance, "slide_origin", o->origin, 3, err, nerr)) goto fail;
  if (read_numbers(m, instance, "ref_w0", o->w0, 3 * nj, err, nerr)) goto fail;
  if (read_numbers(m, instance, "ref_psi0", o->psi0, nj, err, nerr)) goto fail;
  if (read_numbers(m, instance, "ref_s0", o->s0, 3, err, nerr)) goto fail;
  if (read_numbers(m, instance, "ref_c0", o->c0, 3, err, nerr)) goto fail;
  if (read_numbers(m, instance, "ref_psih0", &o->psih0, 1, err, nerr)) goto fail;

  /* bodies: element1..n, head */
  for (int i = 0; i < o->nbody; i++) {
    char name[64];
    if (i < n) snprintf(name, sizeof(name), "element%d", i + 1);
    else snprintf(name, sizeof(name), "head");
    o->body[i] = name_id(m, mjOBJ_BODY, prefix, name);
    if (o->body[i] < 0) {
      snprintf(err, nerr, PLUGIN_NAME ": no body named '%s%s'", prefix, name);
      goto fail;
    }
  }

  /* neck slides neck_x, neck_y, neck_z: consecutive slide joints */
  static const char* const slides[] = {"neck_x", "neck_y", "neck_z"};
  for (int k = 0; k < 3; k++) {
    int jid = name_id(m, mjOBJ_JOINT, prefix, slides[k]);
    if (jid < 0 || m->jnt_type[jid] != mjJNT_SLIDE) {
      snprintf(err, nerr, PLUGIN_NAME ": no slide joint named '%s%s'", prefix, slides[k]);
      goto fail;
    }
    if (k == 0) {
      o->slide_qpos = m->jnt_qposadr[jid];
      o->slide_dof = m->jnt_dofadr[jid];
    } else if (m->jnt_qposadr[jid] != o->slide_qpos + k || m->jnt_dofadr[jid] != o->slide_dof + k) {
      snprintf(err, nerr, PLUGIN_NAME ": slides neck_x, neck_y, neck_z must be consecutive");
      goto fail;
    }
  }

  /* Maxwell elements: active where c = a1 |level| > 0 (params.Muscle) */
  for (int s = 0; s < o->nslot; s++) {
    const double* mp;
    if (s < 2 * nj) mp = (s % 2) ? o->blk[s / 2].mt : o->blk[s / 2].mb;
    else if (s == 2 * nj) mp = o->blk[nj].mb;          /* nt bending */
    else if (s == 2 * nj + 1) mp = o->blk[nj + 1].mb;  /* nh bending */
    else if (s == 2 * nj + 2) mp = o->blk[nj + 2].mt;  /* ht twist */
    else mp = neck_muscle;
    Maxwell* w = o->mus + s;
    w->actuator = -1;
    w->adr = -1;
    w->c = mp[0] * fabs(mp[3]);
    w->k = mp[1] + mp[2] * fabs(mp[3]);
    if (!(w->c > 0.0)) continue;
    char name[64], full[80];
    slot_name(s, nj, name, sizeof(name));
    snprintf(full, sizeof(full), "muscle_%s", name);
    if (!(w->k > 0.0)) {
      snprintf(err, nerr, PLUGIN_NAME ": muscle %s: a2 + a3 |level| must be > 0", name);
      goto fail;
    }
    int id = name_id(m, mjOBJ_ACTUATOR, prefix, full);
    if (id < 0 || m->actuator_plugin[id] != instance || m->actuator_actnum[id] != 1) {
      snprintf(err, nerr, PLUGIN_NAME ": muscle %s is active (level != 0) and needs an actuator "
               "'%s%s' bound to this plugin instance with actdim 1", name, prefix, full);
      goto fail;
    }
    w->actuator = id;
    w->adr = m->actuator_actadr[id];
  }
  o->diss_actuator = name_id(m, mjOBJ_ACTUATOR, prefix, "dissipation");
  o->diss_adr = -1;
  if (o->diss_actuator >= 0) {
    if (m->actuator_plugin[o->diss_actuator] != instance || m->actuator_actnum[o->diss_actuator] != 1) {
      o->diss_actuator = -1;  /* someone else's accumulator: leave it alone */
    } else {
      o->diss_adr = m->actuator_actadr[o->diss_actuator];
    }
  }

  /* plugin sensors bound to this instance (their dimensions were set by vom_nsensordata) */
  for (int i = 0; i < m->nsensor; i++) {
    if (m->sensor_type[i] == mjSENS_PLUGIN && m->sensor_plugin[i] == instance) o->nsensor++;
  }
  if (o->nsensor) {
    o->sens = (Sensor*)calloc((size_t)o->nsensor, sizeof(Sensor));
    o->report = (mjtNum*)calloc((size_t)((n + 3) * REPORT_WIDTH), sizeof(mjtNum));
    if (!o->sens || !o->report) {
      snprintf(err, nerr, PLUGIN_NAME ": out of memory");
      goto fail;
    }
    int k = 0;
    for (int i = 0; i < m->nsensor; i++) {
      if (m->sensor_type[i] != mjSENS_PLUGIN || m->sensor_plugin[i] != instance) continue;
      Sensor* s = o->sens + k++;
      const char* name = mj_id2name(m, mjOBJ_SENSOR, i);
      if (sensor_target(name, prefix, n, s, err, nerr)) goto fail;
      if (m->sensor_dim[i] != sensor_dim(s)) {
        snprintf(err, nerr, PLUGIN_NAME ": sensor '%s' has dimension %d, expected %d", name,
                 (int)m->sensor_dim[i], sensor_dim(s));
        goto fail;
      }
      s->adr = m->sensor_adr[i];
    }
  }
  return o;

fail:
  occupant_free(o);
  return NULL;
}

/* ------------------------------------------------------------------------------------------ */
/* vectors */

static double dot3(const double* a, const double* b) {
  return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

static void cross3(double* r, const double* a, const double* b) {
  double x = a[1] * b[2] - a[2] * b[1];
  double y = a[2] * b[0] - a[0] * b[2];
  double z = a[0] * b[1] - a[1] * b[0];
  r[0] = x;
  r[1] = y;
  r[2] = z;
}

static double norm3(const double* a) {
  return sqrt(dot3(a, a));
}

static void zero3(double* a) {
  a[0] = a[1] = a[2] = 0.0;
}

static void scale3(double* r, const double* a, double s) {
  r[0] = a[0] * s;
  r[1] = a[1] * s;
  r[2] = a[2] * s;
}

/* r = M^T v for M with rows m0, m1, m2 (axes matrix): v0 m0 + v1 m1 + v2 m2 */
static void rows_t_vec(double* r, const double ax[3][3], const double* v) {
  for (int c = 0; c < 3; c++) r[c] = v[0] * ax[0][c] + v[1] * ax[1][c] + v[2] * ax[2][c];
}

/* r = M v: components of v along the rows */
static void rows_vec(double* r, const double ax[3][3], const double* v) {
  for (int c = 0; c < 3; c++) r[c] = dot3(ax[c], v);
}

/* ------------------------------------------------------------------------------------------ */
/* joint quantities (kinematics.py) */

typedef struct {
  double value, g[3], gs[3];
} Quantity;

static double rate(const Quantity* q, const double* w_rel, const double* sdot) {
  return dot3(q->g, w_rel) + dot3(q->gs, sdot);
}

/* bowman_axes: rows i, j, k = columns 0, -1, -2 of xmat */
static void bowman_axes(double ax[3][3], const mjtNum* xmat) {
  for (int r = 0; r < 3; r++) {
    ax[0][r] = xmat[3 * r + 0];
    ax[1][r] = -xmat[3 * r + 1];
    ax[2][r] = -xmat[3 * r + 2];
  }
}

static void angle_between(Quantity* q, const double* p, const double* v) {
  double cr[3];
  cross3(cr, p, v);
  double s = sqrt(dot3(cr, cr));
  q->value = atan2(s, dot3(p, v));
  if (s > TINY) {
    for (int k = 0; k < 3; k++) q->g[k] = -cr[k] / s;
  } else {
    zero3(q->g);
  }
  zero3(q->gs);
}

static void atan2_grad(double* r, double n, double d, const double* gn, const double* gd) {
  double den = n * n + d * d;
  if (den < TINY * TINY) {
    zero3(r);
    return;
  }
  for (int k = 0; k < 3; k++) r[k] = (d * gn[k] - n * gd[k]) / den;
}

static void bending(Quantity* q, const double a[3][3], const double b[3][3]) {
  angle_between(q, a[2], b[2]);
}

static void heading(Quantity* q, const double a[3][3], const double b[3][3], double ta, double la,
                    double tb) {
  double u[3], c1[3], c0[3];
  for (int k = 0; k < 3; k++) u[k] = ta * a[0][k] - 0.5 * la * a[2][k];
  double nn = dot3(u, b[1]);
  double dd = -tb + dot3(u, b[0]);
  cross3(c1, u, b[1]);
  cross3(c0, u, b[0]);
  atan2_grad(q->g, nn, dd, c1, c0);
  q->value = atan2(nn, dd);
  zero3(q->gs);
}

static void twist(Quantity* q, const double a[3][3], const double b[3][3]) {
  double nn = dot3(b[0], a[1]);
  double dd = dot3(b[0], a[0]);
  double c1[3], c0[3];
  cross3(c1, a[1], b[0]);
  cross3(c0, a[0], b[0]);
  atan2_grad(q->g, nn, dd, c1, c0);
  q->value = atan2(nn, dd);
  zero3(q->gs);
}

static void elastic_bending(Quantity* q, const double a[3][3], const double b[3][3],
                            const double* w0) {
  double v[3];
  rows_t_vec(v, b, w0);
  angle_between(q, a[2], v);
}

static void neck_length(Quantity* q, const double* s) {
  double length = norm3(s);
  q->value = length;
  zero3(q->g);
  for (int k = 0; k < 3; k++) q->gs[k] = s[k] / length;
}

static void nt_bending(Quantity* q, const double* s) {
  double x = s[0], y = s[1], z = s[2];
  double rho = hypot(x, y);
  double l2 = dot3(s, s);
  zero3(q->g);
  if (rho > TINY) {
    q->gs[0] = (-z * x / rho) / l2;
    q->gs[1] = (-z * y / rho) / l2;
    q->gs[2] = rho / l2;
  } else {
    zero3(q->gs);
  }
  q->value = atan2(rho, -z);
}

static void nt_heading(Quantity* q, const double* s) {
  double x = s[0], y = s[1];
  double rho2 = x * x + y * y;
  zero3(q->g);
  if (rho2 > TINY * TINY) {
    q->gs[0] = -y / rho2;
    q->gs[1] = x / rho2;
    q->gs[2] = 0.0 / rho2;
  } else {
    zero3(q->gs);
  }
  q->value = atan2(y, x);
}

static void nt_elastic(Quantity* q, const double* s, const double* s0) {
  double length = norm3(s);
  double n0 = norm3(s0);
  double u[3], u0[3], perp[3];
  for (int k = 0; k < 3; k++) {
    u[k] = s[k] / length;
    u0[k] = s0[k] / n0;
  }
  double cos_s = dot3(u, u0);
  for (int k = 0; k < 3; k++) perp[k] = u0[k] - u[k] * cos_s;
  double sin_s = norm3(perp);
  zero3(q->g);
  if (sin_s > TINY) {
    for (int k = 0; k < 3; k++) q->gs[k] = -perp[k] / (sin_s * length);
  } else {
    zero3(q->gs);
  }
  q->value = atan2(sin_s, cos_s);
}

/* p . L for p fixed in the head, L = s in e_1 (c1 = chest axes): value, g, gs */
static double head_dot_neck(double* g, double* gs, const double* p, const double c1[3][3],
                            const double* s) {
  double vec[3];
  rows_t_vec(vec, c1, s);
  cross3(g, p, vec);
  rows_vec(gs, c1, p);
  return dot3(p, vec);
}

static double head_dot_unit_neck(double* g, double* gs, const double* p, const double c1[3][3],
                                 const double* s) {
  double length = norm3(s);
  double val = head_dot_neck(g, gs, p, c1, s);
  double cosv = val / length;
  for (int k = 0; k < 3; k++) {
    g[k] = g[k] / length;
    gs[k] = gs[k] / length - cosv * s[k] / (length * length);
  }
  return cosv;
}

static void acos_of(Quantity* q, double cosv, const double* g, const double* gs, double sin_v) {
  q->value = atan2(sin_v, cosv);
  if (sin_v < TINY) {
    zero3(q->g);
    zero3(q->gs);
    return;
  }
  for (int k = 0; k < 3; k++) {
    q->g[k] = -g[k] / sin_v;
    q->gs[k] = -gs[k] / sin_v;
  }
}

/* acos(p . l/l) for p fixed in the head (nh_bending with p = -k_h, nh_elastic with p = h^T c0) */
static void head_angle(Quantity* q, const double* p, const double c1[3][3], const double* s) {
  double g[3], gs[3], vec[3], cr[3];
  double cosv = head_dot_unit_neck(g, gs, p, c1, s);
  rows_t_vec(vec, c1, s);
  cross3(cr, p, vec);
  double sin_v = norm3(cr) / norm3(s);
  acos_of(q, cosv, g, gs, sin_v);
}

static void nh_bending(Quantity* q, const double h[3][3], const double c1[3][3], const double* s) {
  double p[3];
  scale3(p, h[2], -1.0);
  head_angle(q, p, c1, s);
}

static void nh_heading(Quantity* q, const double h[3][3], const double c1[3][3], const double* s) {
  double pj[3], pi[3], gn[3], gsn[3], gd[3], gsd[3];
  scale3(pj, h[1], -1.0);
  scale3(pi, h[0], -1.0);
  double nn = head_dot_neck(gn, gsn, pj, c1, s);
  double dd = head_dot_neck(gd, gsd, pi, c1, s);
  q->value = atan2(nn, dd);
  atan2_grad(q->g, nn, dd, gn, gd);
  atan2_grad(q->gs, nn, dd, gsn, gsd);
}

static void nh_elastic(Quantity* q, const double h[3][3], const double c1[3][3], const double* s,
                       const double* c0) {
  double v[3];
  rows_t_vec(v, h, c0);
  head_angle(q, v, c1, s);
}

/* psi^h is the torso twist of the pair (chest, head); its gradient is w.r.t. w_chest - w_head,
   so negated for w_head - w_chest. */
static void head_twist(Quantity* q, const double h[3][3], const double c1[3][3]) {
  twist(q, c1, h);
  for (int i = 0; i < 3; i++) q->g[i] = -q->g[i];
}

/* ------------------------------------------------------------------------------------------ */
/* laws (laws.py) */

static double sgn1(double x) {
  return copysign(1.0, x);
}

static double spring(const double* k, double x) {
  double ax = fabs(x);
  return -(k[0] * ax + k[1] * ax * ax + k[2] * pow(ax, 3)) * sgn1(x);
}

static double damper(const double* c, double xdot) {
  double a = fabs(xdot);
  return -(c[0] * a + c[1] * a * a + c[2] * pow(a, 3)) * sgn1(xdot);
}

static void cone(double theta, double front, double back, double side, double* f, double* fp) {
  double ax = fabs(theta) <= HALF_PI ? front : back;
  *f = 0.0;
  *fp = 0.0;
  if (ax == 0.0 && side == 0.0) return;
  double s = sin(theta), c = cos(theta);
  double den = (ax * s) * (ax * s) + (side * c) * (side * c);
  if (den == 0.0) return;
  *f = side * ax / sqrt(den);
  *fp = -side * ax * (ax * ax - side * side) * s * c / pow(den, 1.5);
}

static double ramp(double delta, double length) {
  if (length <= 0.0) return 1.0;
  return fmin(1.0, delta / length);
}

/* bending stop: spring moment, f', damper moment (all 0 inside the cone) */
static void bending_stop(double r, double theta, double rdot, const Block* j, double* ms,
                         double* fp, double* md) {
  double f;
  cone(theta, j->front, j->back, j->side, &f, fp);
  double delta = r - f;
  if (delta <= 0.0) {
    *ms = *fp = *md = 0.0;
    return;
  }
  *ms = spring(j->sbk, delta);
  *md = ramp(delta, j->ramp) * damper(j->sbc, rdot);
}

static void twist_stop(double psi, double psidot, const Block* j, double* ms, double* md) {
  double delta = fabs(psi) - j->twist;
  if (delta <= 0.0) {
    *ms = *md = 0.0;
    return;
  }
  *ms = spring(j->stk, delta) * sgn1(psi);
  *md = ramp(delta, j->ramp) * damper(j->stc, psidot);
}

static double maxwell_rate(double force, double k, double c, double xdot) {
  return -(k / c) * force - k * xdot;
}

static double pull_only_rate(double force, double r) {
  if (force >= 0.0 && r > 0.0) return 0.0;
  return r;
}

/* Maxwell element in `slot`: its force (0 if inactive); stores its rate, adds its power */
static double muscle(const Occupant* o, const mjtNum* act, int slot, double xdot, mjtNum* rates,
                     double* power) {
  const Maxwell* w = o->mus + slot;
  if (w->actuator < 0) {
    rates[slot] = 0.0;
    return 0.0;
  }
  double force = act[w->adr];
  double fdot;
  if (slot == o->nslot - 1) {  /* neck length: pull only */
    force = fmin(force, 0.0);
    fdot = pull_only_rate(force, maxwell_rate(force, w->k, w->c, xdot));
  } else {
    fdot = maxwell_rate(force, w->k, w->c, xdot);
  }
  rates[slot] = fdot;
  *power += force * force / w->c;
  return force;
}

/* ------------------------------------------------------------------------------------------ */
/* evaluation (physics.Laws.evaluate) */

static void add_pair(mjtNum* qfrc, const mjtNum* ja, const mjtNum* jb, const double* tau, int nv) {
  for (int v = 0; v < nv; v++) {
    qfrc[v] += (ja[v] - jb[v]) * tau[0] + (ja[nv + v] - jb[nv + v]) * tau[1] +
               (ja[2 * nv + v] - jb[2 * nv + v]) * tau[2];
  }
}

static void add_q(double* tau, double* fs, const Quantity* q, double moment) {
  for (int k = 0; k < 3; k++) {
    tau[k] += moment * q->g[k];
    fs[k] += moment * q->gs[k];
  }
}

/* One report block (see SENSORS): moments, values, rates. */
static void fill(mjtNum* report, int block, const double* mom, int nmom, const double* val,
                 int nval, const double* rt, int nrate) {
  mjtNum* b = report + REPORT_WIDTH * block;
  memcpy(b, mom, sizeof(double) * (size_t)nmom);
  memcpy(b + MOM_SLOTS, val, sizeof(double) * (size_t)nval);
  memcpy(b + MOM_SLOTS + VAL_SLOTS, rt, sizeof(double) * (size_t)nrate);
}

/* All laws at the state in d: adds the generalized force to qfrc (if not NULL), writes the
 * Maxwell rates per slot to rates, the per-joint moments, quantities and rates to report (if
 * not NULL; see SENSORS) and returns the dissipated power (W). */
static double evaluate(const mjModel* m, mjData* d, const Occupant* o, mjtNum* qfrc,
                       mjtNum* rates, mjtNum* report) {
  int nv = m->nv, nb = o->nbody, nj = o->n - 1;
  mj_markStack(d);
  mjtNum* jac = mj_stackAllocNum(d, (size_t)(3 * nv * nb));
  double(*axes)[3][3] = (double(*)[3][3])mj_stackAllocNum(d, (size_t)(9 * nb));
  mjtNum* omega = mj_stackAllocNum(d, (size_t)(3 * nb));
  for (int k = 0; k < nb; k++) {
    mj_jacBody(m, d, NULL, jac + 3 * nv * k, o->body[k]);
    mju_mulMatVec(omega + 3 * k, jac + 3 * nv * k, d->qvel, 3, nv);
    bowman_axes(axes[k], d->xmat + 9 * o->body[k]);
  }
  const mjtNum* act = d->act;
  double power = 0.0;
  static const double zero[3] = {0.0, 0.0, 0.0};

  for (int i = 0; i < nj; i++) {
    const Block* j = o->blk + i;
    const double(*a)[3] = axes[i];
    const double(*b)[3] = axes[i + 1];
    double w_rel[3];
    for (int k = 0; k < 3; k++) w_rel[k] = omega[3 * i + k] - omega[3 * (i + 1) + k];
    Quantity r, th, psi, s;
    bending(&r, a, b);
    heading(&th, a, b, o->offset[i], o->length[i], o->offset[i + 1]);
    twist(&psi, a, b);
    elastic_bending(&s, a, b, o->w0 + 3 * i);
    double rdot = rate(&r, w_rel, zero), psidot = rate(&psi, w_rel, zero);
    double sdot = rate(&s, w_rel, zero);
    double tau[3];

    double ms, fp, md;
    bending_stop(r.value, th.value, rdot, j, &ms, &fp, &md);
    for (int k = 0; k < 3; k++) tau[k] = ms * (r.g[k] - fp * th.g[k]) + md * r.g[k];
    power += -md * rdot;

    double ts, td;
    twist_stop(psi.value, psidot, j, &ts, &td);
    for (int k = 0; k < 3; k++) tau[k] = tau[k] + (ts + td) * psi.g[k];
    power += -td * psidot;

    double es = spring(j->ebk, s.value), ed = damper(j->ebc, sdot);
    for (int k = 0; k < 3; k++) tau[k] = tau[k] + (es + ed) * s.g[k];
    power += -ed * sdot;

    double ws = spring(j->etk, psi.value - o->psi0[i]), wd = damper(j->etc, psidot);
    for (int k = 0; k < 3; k++) tau[k] = tau[k] + (ws + wd) * psi.g[k];
    power += -wd * psidot;

    double fb = muscle(o, act, 2 * i, rdot, rates, &power);
    double ft = muscle(o, act, 2 * i + 1, psidot, rates, &power);
    for (int k = 0; k < 3; k++) tau[k] = tau[k] + fb * r.g[k] + ft * psi.g[k];

    if (report) {
      const double mom[] = {ms + md, ts + td, es + ed, ws + wd, fb, ft};
      const double val[] = {r.value, th.value, psi.value, s.value};
      const double rt[] = {rdot, psidot, sdot};
      fill(report, i, mom, 6, val, 4, rt, 3);
    }

    if (qfrc) add_pair(qfrc, jac + 3 * nv * i, jac + 3 * nv * (i + 1), tau, nv);
  }

  /* neck: bodies a = head, b = chest */
  const double(*h)[3] = axes[nb - 1];
  const double(*c1)[3] = axes[0];
  double s_vec[3], s_dot[3], w_rel[3], tau[3] = {0, 0, 0}, fs[3] = {0, 0, 0};
  for (int k = 0; k < 3; k++) {
    s_vec[k] = o->origin[k] + d->qpos[o->slide_qpos + k];
    s_dot[k] = d->qvel[o->slide_dof + k];
    w_rel[k] = omega[3 * (nb - 1) + k] - omega[k];
  }
  int slot = 2 * nj;

  /* N-T: R, Theta from the neck vector; elastic on S */
  {
    const Block* j = o->blk + nj;
    Quantity r, th, sn;
    nt_bending(&r, s_vec);
    nt_heading(&th, s_vec);
    nt_elastic(&sn, s_vec, o->s0);
    double rdot = rate(&r, w_rel, s_dot), sdot = rate(&sn, w_rel, s_dot);
    double ms, fp, md;
    bending_stop(r.value, th.value, rdot, j, &ms, &fp, &md);
    add_q(tau, fs, &r, ms + md);
    add_q(tau, fs, &th, -ms * fp);
    power += -md * rdot;
    double es = spring(j->ebk, sn.value), ed = damper(j->ebc, sdot);
    add_q(tau, fs, &sn, es + ed);
    power += -ed * sdot;
    double f = muscle(o, act, slot, rdot, rates, &power);
    add_q(tau, fs, &r, f);
    if (report) {
      const double mom[] = {ms + md, es + ed, f};
      const double val[] = {r.value, th.value, sn.value};
      const double rt[] = {rdot, rate(&th, w_rel, s_dot), sdot};
      fill(report, nj, mom, 3, val, 3, rt, 3);
    }
  }

  /* N-H: R', Theta' of the neck seen from the head; elastic on S' */
  {
    const Block* j = o->blk + nj + 1;
    Quantity r, th, sn;
    nh_bending(&r, h, c1, s_vec);
    nh_heading(&th, h, c1, s_vec);
    nh_elastic(&sn, h, c1, s_vec, o->c0);
    double rdot = rate(&r, w_rel, s_dot), sdot = rate(&sn, w_rel, s_dot);
    double ms, fp, md;
    bending_stop(r.value, th.value, rdot, j, &ms, &fp, &md);
    add_q(tau, fs, &r, ms + md);
    add_q(tau, fs, &th, -ms * fp);
    power += -md * rdot;
    double es = spring(j->ebk, sn.value), ed = damper(j->ebc, sdot);
    add_q(tau, fs, &sn, es + ed);
    power += -ed * sdot;
    double f = muscle(o, act, slot + 1, rdot, rates, &power);
    add_q(tau, fs, &r, f);
    if (report) {
      const double mom[] = {ms + md, es + ed, f};
      const double val[] = {r.value, th.value, sn.value};
      const double rt[] = {rdot, rate(&th, w_rel, s_dot), sdot};
      fill(report, nj + 1, mom, 3, val, 3, rt, 3);
    }
  }

  /* H-T: head twist relative to the chest */
  {
    const Block* j = o->blk + nj + 2;
    Quantity psi;
    head_twist(&psi, h, c1);
    double psidot = rate(&psi, w_rel, s_dot);
    double ts, td;
    twist_stop(psi.value, psidot, j, &ts, &td);
    add_q(tau, fs, &psi, ts + td);
    power += -td * psidot;
    double ws = spring(j->etk, psi.value - o->psih0), wd = damper(j->etc, psidot);
    add_q(tau, fs, &psi, ws + wd);
    power += -wd * psidot;
    double f = muscle(o, act, slot + 2, psidot, rates, &power);
    add_q(tau, fs, &psi, f);
    if (report) {
      const double mom[] = {ts + td, ws + wd, f};
      fill(report, nj + 2, mom, 3, &psi.value, 1, &psidot, 1);
    }
  }

  /* neck length: Kelvin element and the pull-only muscle */
  {
    Quantity ln;
    neck_length(&ln, s_vec);
    double ldot = rate(&ln, w_rel, s_dot);
    double ks = spring(o->nk, ln.value - o->l_eq), kd = damper(o->nc, ldot);
    add_q(tau, fs, &ln, ks + kd);
    power += -kd * ldot;
    double f = muscle(o, act, slot + 3, ldot, rates, &power);
    add_q(tau, fs, &ln, f);
    if (report) {
      const double mom[] = {ks + kd, f};
      fill(report, nj + 3, mom, 2, &ln.value, 1, &ldot, 1);
    }
  }

  if (qfrc) {
    add_pair(qfrc, jac + 3 * nv * (nb - 1), jac, tau, nv);
    for (int k = 0; k < 3; k++) qfrc[o->slide_dof + k] += fs[k];
  }
  mj_freeStack(d);
  return power;
}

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

static void vom_reset(const mjModel* m, mjtNum* plugin_state, void* plugin_data, int instance) {
  (void)m;
  (void)plugin_state;
  (void)instance;
  if (plugin_data) ((Occupant*)plugin_data)->cache_valid = 0;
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
  int n = read_n(m, instance, err, sizeof(err));
  const char* prefix = mj_getPluginConfig(m, instance, "prefix");
  Sensor s;
  if (n < 0 || sensor_target(mj_id2name(m, mjOBJ_SENSOR, sensor_id), prefix ? prefix : "", n,
                             &s, err, sizeof(err))) {
    mju_error("%s", err);
    return 0;
  }
  return sensor_dim(&s);
}

/* Evaluate unless the cached evaluation is of this state (the rates and, with sensors, the
 * reports are cached together). */
static void evaluate_cached(const mjModel* m, mjData* d, Occupant* o) {
  if (o->cache_valid && same_state(m, d, o->snap)) return;
  o->power = evaluate(m, d, o, NULL, o->rate, o->nsensor ? o->report : NULL);
  snapshot(m, d, o->snap);
  o->cache_valid = 1;
}

static void vom_compute(const mjModel* m, mjData* d, int instance, int capability_bit) {
  Occupant* o = (Occupant*)d->plugin_data[instance];
  if (!o) return;
  if (capability_bit & mjPLUGIN_PASSIVE) {
    o->power = evaluate(m, d, o, d->qfrc_passive, o->rate, o->nsensor ? o->report : NULL);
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
        memcpy(out, b, sizeof(mjtNum) * (size_t)kMoments[s->kind]);
      } else {
        memcpy(out, b + MOM_SLOTS, sizeof(mjtNum) * (size_t)kValues[s->kind]);
        memcpy(out + kValues[s->kind], b + MOM_SLOTS + VAL_SLOTS,
               sizeof(mjtNum) * (size_t)kRates[s->kind]);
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

mjPLUGIN_LIB_INIT(vom_occupant) {
  mjpPlugin plugin;
  mjp_defaultPlugin(&plugin);
  plugin.name = PLUGIN_NAME;
  plugin.capabilityflags |= mjPLUGIN_PASSIVE | mjPLUGIN_ACTUATOR | mjPLUGIN_SENSOR;
  /* the moments depend on velocities (dampers) and act (muscles): velocity stage, after
   * mj_passive has evaluated the same state */
  plugin.needstage = mjSTAGE_VEL;
  plugin.nsensordata = vom_nsensordata;
  plugin.nattribute = (int)(sizeof(kAttributes) / sizeof(kAttributes[0]));
  plugin.attributes = kAttributes;
  plugin.nstate = vom_nstate;
  plugin.init = vom_init;
  plugin.destroy = vom_destroy;
  plugin.copy = vom_copy;
  plugin.reset = vom_reset;
  plugin.compute = vom_compute;
  plugin.actuator_act_dot = vom_act_dot;
  mjp_registerPlugin(&plugin);
}
