/* vom.occupant's configuration: the config attributes read into the instance (Occupant), the
 * bodies, joints, actuators and sensors it binds, validated; every error names the attribute
 * (or the body, joint, actuator or sensor) at fault. The plugin's callbacks (occupant.c) make an
 * instance with occupant_new at init and at a reset whose config revision changed.
 *
 * Configuration (all strings of whitespace-separated numbers, written by vom_mj/model/plugin.py
 * with full precision). Joint blocks are, in order, torso joints 1..n-1, then nt, nh, ht (n + 2):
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
 *   neutral (optional, 3(n-1)): each torso joint's neutral frame, Bowman yaw, pitch, roll (rad)
 *                         of the lower body relative to the upper one (|yaw|, |roll| <= pi,
 *                         |pitch| <= pi/2); absent: every joint straight. The joint's
 *                         quantities are then those of (a', b), a' = N a (evaluate.c).
 *   revision (optional, text): a reset (mj_resetData) re-reads the whole config when the model's
 *                         revision differs from the one read (a sweep's compiled model, its
 *                         config rewritten per case; see vom_reset)
 * Every config error names the attribute (or the body, joint, actuator or sensor) at fault.
 *
 */


#include "config.h"

#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <mujoco/mjplugin.h>
#include <mujoco/mujoco.h>

#include "evaluate.h"
#include "quantities.h"

#define PLUGIN_NAME VOM_OCCUPANT_NAME

/* sensor dimensions per block kind (KIND_*): moments, values, rates (see SENSORS) */
const int vom_report_moments[] = {6, 3, 3, 3, 2};
const int vom_report_values[] = {4, 3, 3, 1, 1};
const int vom_report_rates[] = {3, 3, 3, 1, 1};

/* ------------------------------------------------------------------------------------------ */
/* configuration */

const char* const vom_occupant_attributes[] = {
  "n", "prefix", "element_length", "element_offset",
  "stop_front", "stop_back", "stop_side", "stop_twist", "ramp",
  "stop_bending_k", "stop_bending_c", "stop_twist_k", "stop_twist_c",
  "elastic_bending_k", "elastic_bending_c", "elastic_twist_k", "elastic_twist_c",
  "muscle_bending", "muscle_twist",
  "neck_l_eq", "neck_k", "neck_c", "neck_muscle", "slide_origin",
  "ref_w0", "ref_psi0", "ref_s0", "ref_c0", "ref_psih0", "neutral", "revision",
};


/* free what the instance owns, not the struct itself */
void occupant_clear(Occupant* o) {
  free(o->body);
  free(o->length);
  free(o->offset);
  free(o->blk);
  free(o->neutral);
  free(o->bent);
  free(o->w0);
  free(o->psi0);
  free(o->mus);
  free(o->snap);
  free(o->rate);
  free(o->sens);
  free(o->report);
  free(o->chain);
  free(o->nchain);
  free(o->pair_dof);
  free(o->pair_sign);
  free(o->npair);
  free(o->axes);
  free(o->omega);
}

void occupant_free(Occupant* o) {
  if (!o) return;
  occupant_clear(o);
  free(o);
}

/* in[v] = 1 for the dofs whose rotation moves `body` (mj_jac's ancestor walk from its weld
 * body's last dof), 0 elsewhere; slide dofs (and a free joint's translations) count 0 */
static void chain_of(const mjModel* m, int body, int* in) {
  for (int v = 0; v < m->nv; v++) in[v] = 0;
  body = m->body_weldid[body];
  if (m->body_dofnum[body] == 0) return;
  for (int v = m->body_dofadr[body] + m->body_dofnum[body] - 1; v >= 0; v = m->dof_parentid[v]) {
    int jnt = m->dof_jntid[v];
    int type = m->jnt_type[jnt];
    if (type == mjJNT_SLIDE || (type == mjJNT_FREE && v - m->jnt_dofadr[jnt] < 3)) continue;
    in[v] = 1;
  }
}

/* the sparse rotation Jacobians (see Occupant.chain): each body's chain, each pair's dofs */
static int bind_chains(const mjModel* m, Occupant* o) {
  int nv = m->nv, nb = o->nbody, np = o->n;
  size_t w = (size_t)(nv > 0 ? nv : 1);
  o->chain = (int*)calloc(w * (size_t)nb, sizeof(int));
  o->nchain = (int*)calloc((size_t)nb, sizeof(int));
  o->pair_dof = (int*)calloc(w * (size_t)np, sizeof(int));
  o->pair_sign = (int*)calloc(w * (size_t)np, sizeof(int));
  o->npair = (int*)calloc((size_t)np, sizeof(int));
  o->axes = (double*)calloc((size_t)(9 * nb), sizeof(double));
  o->omega = (double*)calloc((size_t)(3 * nb), sizeof(double));
  int* in = (int*)calloc(w * (size_t)nb, sizeof(int));
  if (!o->chain || !o->nchain || !o->pair_dof || !o->pair_sign || !o->npair || !o->axes ||
      !o->omega || !in) {
    free(in);
    return -1;
  }
  for (int k = 0; k < nb; k++) {
    chain_of(m, o->body[k], in + w * k);
    for (int v = 0; v < nv; v++) {
      if (in[w * k + v]) o->chain[w * k + o->nchain[k]++] = v;
    }
  }
  for (int p = 0; p < np; p++) {
    /* torso joint p + 1: (element p + 1, element p + 2); the neck: (head, chest) */
    const int* ia = in + w * (p < np - 1 ? p : nb - 1);
    const int* ib = in + w * (p < np - 1 ? p + 1 : 0);
    for (int v = 0; v < nv; v++) {
      if (ia[v] == ib[v]) continue;
      o->pair_dof[w * p + o->npair[p]] = v;
      o->pair_sign[w * p + o->npair[p]++] = ia[v] ? 1 : -1;
    }
  }
  free(in);
  return 0;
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

/* config 'neutral' (optional): 3 angles per torso joint into o->neutral (9 per joint) and
 * o->bent; absent or empty: all straight. 0, or -1 with a message. */
static int read_neutral(const mjModel* m, int instance, Occupant* o, char* err, size_t nerr) {
  int nj = o->n - 1;
  const char* text = mj_getPluginConfig(m, instance, "neutral");
  for (int i = 0; i < nj; i++) neutral_matrix(o->neutral + 9 * i, 0.0, 0.0, 0.0);
  if (!text || !*text) return 0;
  double* ang = (double*)malloc(sizeof(double) * (size_t)(3 * nj + 1));
  if (!ang) {
    snprintf(err, nerr, PLUGIN_NAME ": out of memory");
    return -1;
  }
  if (read_numbers(m, instance, "neutral", ang, 3 * nj, err, nerr)) {
    free(ang);
    return -1;
  }
  static const char* const what[] = {"yaw", "pitch", "roll"};
  for (int i = 0; i < 3 * nj; i++) {
    double limit = (i % 3 == 1 ? 0.5 * mjPI : mjPI) * (1.0 + 1e-12);
    if (!(fabs(ang[i]) <= limit)) {  /* NaN fails too */
      snprintf(err, nerr, PLUGIN_NAME ": config 'neutral': joint %d %s = %g rad: allowed range "
               "is [-%g, %g] rad", i / 3 + 1, what[i % 3], ang[i], limit, limit);
      free(ang);
      return -1;
    }
  }
  for (int i = 0; i < nj; i++) {
    const double* a = ang + 3 * i;
    o->bent[i] = a[0] != 0.0 || a[1] != 0.0 || a[2] != 0.0;
    neutral_matrix(o->neutral + 9 * i, a[0], a[1], a[2]);
  }
  free(ang);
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

/* config 'revision' (optional, at most REVISION_MAX - 1 characters): copied into `out`; 0, or
 * -1 with a message. A reset (mj_resetData) whose model holds another revision re-reads the
 * whole config (see vom_reset). */
static int read_revision(const mjModel* m, int instance, const char* plugin, char* out,
                         char* err, size_t nerr) {
  const char* text = mj_getPluginConfig(m, instance, "revision");
  if (!text) text = "";
  if (strlen(text) >= REVISION_MAX) {
    snprintf(err, nerr, "%s: config 'revision' has %zu characters: at most %d are allowed",
             plugin, strlen(text), REVISION_MAX - 1);
    return -1;
  }
  snprintf(out, REVISION_MAX, "%s", text);
  return 0;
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
  char where[160] = "";  /* a mismatch may be the prefix's */
  if (np) snprintf(where, sizeof(where), " (config 'prefix' = '%.120s')", prefix);
  snprintf(err, nerr, PLUGIN_NAME ": sensor '%s': expected the name %smoments_<joint> or "
           "%squantities_<joint>, <joint> one of %snt, nh, ht, length%s",
           name ? name : "(unnamed)", prefix, prefix, torso, where);
  return -1;
}

static int sensor_dim(const Sensor* s) {
  return s->what == SENSE_MOMENTS ? vom_report_moments[s->kind] : vom_report_values[s->kind] + vom_report_rates[s->kind];
}

Occupant* occupant_new(const mjModel* m, int instance, char* err, size_t nerr) {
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
  o->neutral = (double*)calloc((size_t)(9 * nj + 1), sizeof(double));
  o->bent = (int*)calloc((size_t)(nj + 1), sizeof(int));
  o->w0 = (double*)calloc((size_t)(3 * nj + 1), sizeof(double));
  o->psi0 = (double*)calloc((size_t)(nj + 1), sizeof(double));
  o->nslot = 2 * nj + 4;
  o->mus = (Maxwell*)calloc((size_t)o->nslot, sizeof(Maxwell));
  o->rate = (mjtNum*)calloc((size_t)o->nslot, sizeof(mjtNum));
  o->nsnap = m->nq + m->nv + m->na;
  o->snap = (mjtNum*)calloc((size_t)o->nsnap + 1, sizeof(mjtNum));
  if (!o->body || !o->length || !o->offset || !o->blk || !o->w0 || !o->psi0 || !o->mus ||
      !o->rate || !o->snap || !o->neutral || !o->bent) {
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
  for (int b = 0; b < nblk; b++) block_derive(o->blk + b);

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
  if (read_neutral(m, instance, o, err, nerr)) goto fail;
  if (read_revision(m, instance, PLUGIN_NAME, o->revision, err, nerr)) goto fail;

  /* bodies: element1..n, head */
  for (int i = 0; i < o->nbody; i++) {
    char name[64];
    if (i < n) snprintf(name, sizeof(name), "element%d", i + 1);
    else snprintf(name, sizeof(name), "head");
    o->body[i] = name_id(m, mjOBJ_BODY, prefix, name);
    if (o->body[i] < 0) {
      snprintf(err, nerr, PLUGIN_NAME ": no body named '%s%s' (config 'prefix' = '%s')", prefix,
               name, prefix);
      goto fail;
    }
  }

  if (bind_chains(m, o)) {
    snprintf(err, nerr, PLUGIN_NAME ": out of memory");
    goto fail;
  }

  /* neck slides neck_x, neck_y, neck_z: consecutive slide joints */
  static const char* const slides[] = {"neck_x", "neck_y", "neck_z"};
  for (int k = 0; k < 3; k++) {
    int jid = name_id(m, mjOBJ_JOINT, prefix, slides[k]);
    if (jid < 0 || m->jnt_type[jid] != mjJNT_SLIDE) {
      snprintf(err, nerr, PLUGIN_NAME ": no slide joint named '%s%s' (config 'prefix' = '%s')",
               prefix, slides[k], prefix);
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
    const char* key;  /* the config attribute holding it */
    if (s < 2 * nj) mp = (s % 2) ? o->blk[s / 2].mt : o->blk[s / 2].mb;
    else if (s == 2 * nj) mp = o->blk[nj].mb;          /* nt bending */
    else if (s == 2 * nj + 1) mp = o->blk[nj + 1].mb;  /* nh bending */
    else if (s == 2 * nj + 2) mp = o->blk[nj + 2].mt;  /* ht twist */
    else mp = neck_muscle;
    if (s == o->nslot - 1) key = "neck_muscle";
    else if (s == 2 * nj + 2 || (s < 2 * nj && s % 2)) key = "muscle_twist";
    else key = "muscle_bending";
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
      snprintf(err, nerr, PLUGIN_NAME ": config '%s': muscle %s: a2 + a3 |level| must be > 0",
               key, name);
      goto fail;
    }
    int id = name_id(m, mjOBJ_ACTUATOR, prefix, full);
    if (id < 0 || m->actuator_plugin[id] != instance || m->actuator_actnum[id] != 1) {
      snprintf(err, nerr, PLUGIN_NAME ": muscle %s is active (level != 0 in config '%s') and "
               "needs an actuator '%s%s' bound to this plugin instance with actdim 1", name, key,
               prefix, full);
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

const int vom_occupant_nattribute =
    (int)(sizeof(vom_occupant_attributes) / sizeof(vom_occupant_attributes[0]));

int occupant_sensor_dim(const mjModel* m, int instance, int sensor_id, char* err, size_t nerr) {
  int n = read_n(m, instance, err, nerr);
  const char* prefix = mj_getPluginConfig(m, instance, "prefix");
  Sensor s;
  if (n < 0 || sensor_target(mj_id2name(m, mjOBJ_SENSOR, sensor_id), prefix ? prefix : "", n,
                             &s, err, nerr)) {
    return -1;
  }
  return sensor_dim(&s);
}
