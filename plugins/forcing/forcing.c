/* vom.forcing: exact forced motion (SPEC §5, thesis §7) as a MuJoCo actuator plugin. This
 * file holds the plugin: its config and actuator binding, the right-hand side of the solve, and
 * its callbacks; the config's number arrays (decimal or base64) are read by arrays.c, and the
 * solve for the forcing forces is solve.c.
 *
 * Any subset of the slide and hinge coordinates can be prescribed as q(t), qdot(t), qacc(t).
 * One actuator per forced coordinate (joint transmission on the forced joint, gear 1, no state)
 * is bound to one instance of this plugin. At every evaluation (each RK4 stage: d->time is the
 * stage time) the instance sets the forces of its actuators to the generalized force lambda on
 * the forced dofs F that makes their acceleration the prescribed one:
 *
 *     qacc = M^-1 (f0 + P_F' lambda),   qacc[F] = a(t)
 *     =>  (M^-1)_FF lambda = a(t) - (M^-1 f0)[F]
 *
 * with f0 every other smooth force (qfrc_passive - qfrc_bias + qfrc_applied + the other
 * actuators' forces + xfrc_applied), solved jointly for all forced dofs with the model's own
 * factorization of M (M = L' D L, qLD: solve.c; when the forced dofs are the top of the tree, as
 * for a forced root element, by the reduced system on the free dofs instead). The free
 * coordinates then obey the reduced equations (7.1.1-7.1.4): this is the same computation as
 * vom_mj/sim/forcing.py's mjcb_control, done in C so that a forced model is self-contained and
 * runs without Python (mujoco.rollout threads, simulate, C programs).
 *
 * Where it runs (engine_forward.c, mj_fwdActuation): after mj_fwdPosition (M factorized in qLD)
 * and mj_fwdVelocity (qfrc_passive, qfrc_bias), and after the built-in actuators' forces, inside
 * the loop over actuator-plugin instances; qfrc_actuator = moment' * actuator_force is formed
 * after that loop. So f0 takes the other actuators' forces from actuator_force (clamped as MuJoCo
 * will clamp them), which requires this instance to come after every other actuator-plugin
 * instance (checked at init). Not handled, refused at init: force limits on the forcing
 * actuators or actuator force limits on the forced joints (MuJoCo would clamp lambda), tendon
 * actuator force limits and DC-motor actuators (both change forces after the plugins run).
 * Exact only without active constraints (d->nefc == 0: the constraint force comes later);
 * with constraints the forces are set to NaN and a warning is issued, so the run stops.
 *
 * The prescription (config attributes; numbers are whitespace-separated decimal text, or
 * "base64:" followed by the base64 of little-endian IEEE-754 doubles; both exact when written
 * by vom_mj/model/plugin.py):
 *   knots        one integer per forced coordinate (in actuator order): its table's length
 *   time q qdot qacc   the tables, concatenated in actuator order (sum of knots values each);
 *                a table of one row is constant in time; longer tables are linearly
 *                interpolated (SPEC §5) and valid on [time[0], time[-1]] +- 1e-9 s
 *   qpos_offset  optional, one per coordinate: the joint's qpos is q + offset (default 0)
 *   tolerance    optional (default 1e-9): initial-state check, |x - x_prescribed| <= tol (1 + |x|)
 *   revision     optional text: a reset (mj_resetData) re-reads the whole config when the
 *                model's revision differs from the one read (a sweep's compiled model whose
 *                tables are rewritten per case; see forcing_reset)
 * Interpolation is that of vom_mj.sim.forcing.Table.__call__: i = (number of knots < t) - 1
 * clipped to 0..n-2, w = (t - t_i) / (t_(i+1) - t_i) clipped to [0, 1], v = v_i + w (v_(i+1) -
 * v_i). Analytic prescriptions are sampled by vom_mj/model/plugin.py on a grid of spacing h/2, so
 * the RK4 stage times t, t + h/2, t + h are knots and the forcing equals the analytic one there.
 *
 * Initial state: whenever d->time equals a table's first time, the forced coordinate's qpos and
 * qvel are compared with the prescription; a mismatch gives one warning per mjData (the motion
 * then has the prescribed acceleration from a wrong start). vom_mj.sim.simulate raises instead.
 *
 * Thread safety: all per-simulation memory hangs off mjData (plugin_data); compute changes
 * nothing global, so many mjData may run in parallel.
 */

#include "forcing.h"

#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <mujoco/mjplugin.h>
#include <mujoco/mujoco.h>

#include "arrays.h"
#include "solve.h"

#define PLUGIN_NAME VOM_FORCING_NAME
#define TIME_TOL 1e-9

static const char* const kAttributes[] = {
  "knots", "time", "q", "qdot", "qacc", "qpos_offset", "tolerance", "revision",
};

/* free what the instance owns, not the struct itself */
static void forcing_clear(Forcing* f) {
  free(f->actuator);
  free(f->outadr);
  free(f->dof);
  free(f->qposadr);
  free(f->first);
  free(f->count);
  free(f->t);
  free(f->q);
  free(f->qd);
  free(f->qa);
  free(f->offset);
  free(f->other);
  free(f->forced);
  free(f->f0);
  free(f->a);
  free(f->rhs);
  free(f->sol);
  free(f->sqrtinvd);
  free(f->rate);
  free(f->A);
  free(f->b);
}

static void forcing_free(Forcing* f) {
  if (!f) return;
  forcing_clear(f);
  free(f);
}

/* ------------------------------------------------------------------------------------------ */
/* configuration (the number arrays: arrays.c) */

static const char* actuator_name(const mjModel* m, int id) {
  const char* name = mj_id2name(m, mjOBJ_ACTUATOR, id);
  return name ? name : "(unnamed)";
}

static Forcing* forcing_new(const mjModel* m, int instance, char* err, size_t nerr) {
  Forcing* f = (Forcing*)calloc(1, sizeof(Forcing));
  double* knots = NULL;
  double* tol = NULL;
  long nknots = 0, ntol = 0;
  if (!f) {
    snprintf(err, nerr, PLUGIN_NAME ": out of memory");
    return NULL;
  }

  /* the forcing actuators: bound to this instance, in actuator order */
  for (int i = 0; i < m->nu; i++) {
    if (m->actuator_plugin[i] == instance) f->k++;
  }
  int k = f->k, nv = (int)m->nv;
  if (k == 0) {
    snprintf(err, nerr, PLUGIN_NAME ": no actuator is bound to this plugin instance (one per "
             "forced coordinate is required)");
    goto fail;
  }
  f->actuator = (int*)calloc((size_t)k, sizeof(int));
  f->outadr = (int*)calloc((size_t)k, sizeof(int));
  f->dof = (int*)calloc((size_t)k, sizeof(int));
  f->qposadr = (int*)calloc((size_t)k, sizeof(int));
  f->first = (int*)calloc((size_t)k, sizeof(int));
  f->count = (int*)calloc((size_t)k, sizeof(int));
  f->other = (int*)calloc((size_t)m->nu + 1, sizeof(int));
  f->rhs = (mjtNum*)calloc((size_t)((k + 1) * nv), sizeof(mjtNum));
  f->sol = (mjtNum*)calloc((size_t)((k + 1 > 3 ? k + 1 : 3) * nv), sizeof(mjtNum));
  f->A = (mjtNum*)calloc((size_t)(k * k), sizeof(mjtNum));
  f->b = (mjtNum*)calloc((size_t)k, sizeof(mjtNum));
  f->sqrtinvd = (mjtNum*)calloc((size_t)nv, sizeof(mjtNum));
  f->rate = (double*)calloc((size_t)k, sizeof(double));
  f->forced = (unsigned char*)calloc((size_t)nv, 1);
  f->f0 = (mjtNum*)calloc((size_t)nv, sizeof(mjtNum));
  f->a = (mjtNum*)calloc((size_t)k, sizeof(mjtNum));
  if (!f->actuator || !f->outadr || !f->dof || !f->qposadr || !f->first || !f->count ||
      !f->other || !f->rhs || !f->sol || !f->A || !f->b || !f->sqrtinvd || !f->rate ||
      !f->forced || !f->f0 || !f->a) {
    snprintf(err, nerr, PLUGIN_NAME ": out of memory");
    goto fail;
  }
  int j = 0;
  for (int i = 0; i < m->nu; i++) {
    int p = m->actuator_plugin[i];
    if (p != instance) {
      f->other[f->nother++] = i;
      if (p > instance) {
        snprintf(err, nerr, PLUGIN_NAME ": actuator '%s' belongs to plugin instance %d, declared "
                 "after this forcing instance (%d); the forcing must be the last actuator plugin "
                 "(it needs every other actuator force)", actuator_name(m, i), p, instance);
        goto fail;
      }
      if (m->actuator_biastype[i] == mjBIAS_DCMOTOR) {
        snprintf(err, nerr, PLUGIN_NAME ": DC-motor actuator '%s' is not supported with exact "
                 "forcing", actuator_name(m, i));
        goto fail;
      }
      if (m->actuator_trntype[i] == mjTRN_TENDON &&
          m->tendon_actfrclimited[m->actuator_trnid[2 * i]]) {
        snprintf(err, nerr, PLUGIN_NAME ": actuator '%s' acts on a tendon with actuator force "
                 "limits, which exact forcing does not support", actuator_name(m, i));
        goto fail;
      }
      continue;
    }
    const char* name = actuator_name(m, i);
    int jid = m->actuator_trnid[2 * i];
    if (m->actuator_trntype[i] != mjTRN_JOINT || jid < 0 ||
        (m->jnt_type[jid] != mjJNT_SLIDE && m->jnt_type[jid] != mjJNT_HINGE)) {
      snprintf(err, nerr, PLUGIN_NAME ": actuator '%s' needs a joint transmission on a slide or "
               "hinge joint (the forced coordinate)", name);
      goto fail;
    }
    if (m->actuator_gear[6 * m->actuator_outadr[i]] != 1.0) {
      snprintf(err, nerr, PLUGIN_NAME ": actuator '%s' needs gear 1 (its force is the generalized "
               "force on the forced dof)", name);
      goto fail;
    }
    if (m->actuator_forcelimited[i] || m->jnt_actfrclimited[jid]) {
      snprintf(err, nerr, PLUGIN_NAME ": actuator '%s': force limits on a forcing actuator or its "
               "joint would clamp the forcing force; remove them", name);
      goto fail;
    }
    f->actuator[j] = i;
    f->outadr[j] = m->actuator_outadr[i];
    f->dof[j] = m->jnt_dofadr[jid];
    f->qposadr[j] = m->jnt_qposadr[jid];
    for (int prev = 0; prev < j; prev++) {
      if (f->dof[prev] == f->dof[j]) {
        snprintf(err, nerr, PLUGIN_NAME ": actuators '%s' and '%s' force the same joint",
                 actuator_name(m, f->actuator[prev]), name);
        goto fail;
      }
    }
    j++;
  }
  /* the solve's right-hand sides: the unit vectors on F, fixed (f0 follows them per call) */
  for (j = 0; j < k; j++) f->rhs[j * nv + f->dof[j]] = 1.0;
  f->top = vom_forcing_top_of_tree(m, f->dof, k, f->forced);

  /* tables */
  if (read_array(m, instance, "knots", &knots, &nknots, err, nerr)) goto fail;
  if (nknots != k) {
    snprintf(err, nerr, PLUGIN_NAME ": config 'knots' has %ld values for %d forcing actuators",
             nknots, k);
    goto fail;
  }
  long total = 0;
  for (j = 0; j < k; j++) {
    double v = knots[j];
    if (!(v >= 1 && v == floor(v) && v < 1e9)) {
      snprintf(err, nerr, PLUGIN_NAME ": config 'knots'[%d] = %g (actuator '%s'): a whole number "
               ">= 1 is required", j, v, actuator_name(m, f->actuator[j]));
      goto fail;
    }
    f->first[j] = (int)total;
    f->count[j] = (int)v;
    total += (long)v;
  }
  static const char* const tables[] = {"time", "q", "qdot", "qacc"};
  double** dest[] = {&f->t, &f->q, &f->qd, &f->qa};
  for (int a = 0; a < 4; a++) {
    long n;
    if (read_array(m, instance, tables[a], dest[a], &n, err, nerr)) goto fail;
    if (n != total) {
      snprintf(err, nerr, PLUGIN_NAME ": config '%s' has %ld values; 'knots' sums to %ld",
               tables[a], n, total);
      goto fail;
    }
  }
  for (j = 0; j < k; j++) {
    const double* t = f->t + f->first[j];
    int n = f->count[j];
    if (n > 1) f->rate[j] = (n - 1) / (t[n - 1] - t[0]);
    for (int i = 1; i < n; i++) {
      if (!(t[i] > t[i - 1])) {
        snprintf(err, nerr, PLUGIN_NAME ": config 'time' of actuator '%s': times must be strictly "
                 "increasing (row %d: %.17g after %.17g)", actuator_name(m, f->actuator[j]), i,
                 t[i], t[i - 1]);
        goto fail;
      }
    }
  }
  long noff;
  if (read_array(m, instance, "qpos_offset", &f->offset, &noff, err, nerr)) goto fail;
  if (noff == 0) {
    free(f->offset);
    f->offset = (double*)calloc((size_t)k, sizeof(double));
    if (!f->offset) {
      snprintf(err, nerr, PLUGIN_NAME ": out of memory");
      goto fail;
    }
  } else if (noff != k) {
    snprintf(err, nerr, PLUGIN_NAME ": config 'qpos_offset' has %ld values for %d forcing "
             "actuators", noff, k);
    goto fail;
  }
  f->tol = 1e-9;
  if (read_array(m, instance, "tolerance", &tol, &ntol, err, nerr)) goto fail;
  if (ntol > 1 || (ntol == 1 && !(tol[0] >= 0))) {
    snprintf(err, nerr, PLUGIN_NAME ": config 'tolerance': one number >= 0 is required");
    goto fail;
  }
  if (ntol == 1) f->tol = tol[0];
  const char* rev = mj_getPluginConfig(m, instance, "revision");
  if (!rev) rev = "";
  if (strlen(rev) >= FORCING_REVISION_MAX) {
    snprintf(err, nerr, PLUGIN_NAME ": config 'revision' has %zu characters: at most %d are "
             "allowed", strlen(rev), FORCING_REVISION_MAX - 1);
    goto fail;
  }
  snprintf(f->revision, FORCING_REVISION_MAX, "%s", rev);
  free(knots);
  free(tol);
  return f;

fail:
  free(knots);
  free(tol);
  forcing_free(f);
  return NULL;
}

/* ------------------------------------------------------------------------------------------ */
/* evaluation */

int vom_forcing_search(const Forcing* f, int j, double x) {
  int n = f->count[j];
  const double* t = f->t + f->first[j];
  /* the answer lo satisfies t[lo - 1] < x <= t[lo] (t[-1] = -inf, t[n] = +inf); an adaptive
   * step's stages jump many knots and go back after a rejection, so no cursor: a guess from
   * the spacing, its neighbours, then bisection */
  if (n > 1) {
    double g = ceil((x - t[0]) * f->rate[j]);
    int guess = g < 0.0 ? 0 : (g > n ? n : (int)g);
    for (int lo = guess > 0 ? guess - 1 : 0; lo <= guess + 1 && lo <= n; lo++) {
      if ((lo == 0 || t[lo - 1] < x) && (lo == n || t[lo] >= x)) return lo;
    }
  }
  int lo = 0, hi = n;
  while (lo < hi) {
    int mid = lo + (hi - lo) / 2;
    if (t[mid] < x) lo = mid + 1;
    else hi = mid;
  }
  return lo;
}

/* Linear interpolation of column `v` of coordinate j's table at time x (Table.__call__). */
static double lookup(const Forcing* f, int j, const double* v, double x) {
  int n = f->count[j];
  const double* t = f->t + f->first[j];
  v += f->first[j];
  if (n == 1) return v[0];
  int i = vom_forcing_search(f, j, x) - 1;
  if (i < 0) i = 0;
  if (i > n - 2) i = n - 2;
  double w = (x - t[i]) / (t[i + 1] - t[i]);
  if (w < 0.0) w = 0.0;
  if (w > 1.0) w = 1.0;
  return v[i] + w * (v[i + 1] - v[i]);
}

static int in_range(const Forcing* f, int j, double x) {
  int n = f->count[j];
  if (n == 1) return 1;
  const double* t = f->t + f->first[j];
  return x >= t[0] - TIME_TOL && x <= t[n - 1] + TIME_TOL;
}

static void check_initial(const mjModel* m, const mjData* d, Forcing* f) {
  if (f->warned_initial) return;
  for (int j = 0; j < f->k; j++) {
    if (d->time != f->t[f->first[j]]) continue;
    double q = f->q[f->first[j]], qd = f->qd[f->first[j]];
    double have_q = d->qpos[f->qposadr[j]] - f->offset[j], have_v = d->qvel[f->dof[j]];
    if (fabs(have_q - q) > f->tol * (1 + fabs(q)) || fabs(have_v - qd) > f->tol * (1 + fabs(qd))) {
      f->warned_initial = 1;
      mju_warning(PLUGIN_NAME ": actuator '%s' at t = %.9g s: the state has q = %.9g, qdot = %.9g "
                  "but the prescription gives q = %.9g, qdot = %.9g; the forced coordinate follows "
                  "the prescribed acceleration from this start", actuator_name(m, f->actuator[j]),
                  d->time, have_q, have_v, q, qd);
      return;
    }
  }
}

static void set_nan(const Forcing* f, mjData* d) {
  for (int j = 0; j < f->k; j++) d->actuator_force[f->outadr[j]] = NAN;
}

/* f0 += the other actuators' generalized forces, as mj_fwdActuation will form them */
static void add_other_actuators(const mjModel* m, const mjData* d, const Forcing* f,
                                mjtNum* f0) {
  for (int n = 0; n < f->nother; n++) {
    int a = f->other[n];
    int oadr = m->actuator_outadr[a], onum = m->actuator_outnum[a];
    mjtNum force[8];
    mjtNum* fv = force;
    mjtNum* heap = NULL;
    if (onum > 8) {
      heap = (mjtNum*)malloc(sizeof(mjtNum) * (size_t)onum);
      if (!heap) continue;
      fv = heap;
    }
    memcpy(fv, d->actuator_force + oadr, sizeof(mjtNum) * (size_t)onum);
    if (m->actuator_forcelimited[a]) {
      const mjtNum* range = m->actuator_forcerange + 2 * a;
      if (m->actuator_gaintype[a] == mjGAIN_SO3) {
        mjtNum norm = mju_norm3(fv);
        if (norm > range[1]) mju_scl3(fv, fv, range[1] / norm);
      } else {
        for (int o = 0; o < onum; o++) fv[o] = fv[o] < range[0] ? range[0]
                                             : (fv[o] > range[1] ? range[1] : fv[o]);
      }
    }
    for (int o = 0; o < onum; o++) {
      if (fv[o] == 0.0) continue;
      int row = oadr + o;
      int adr = d->moment_rowadr[row], nnz = d->moment_rownnz[row];
      for (int e = 0; e < nnz; e++) {
        f0[d->moment_colind[adr + e]] += d->actuator_moment[adr + e] * fv[o];
      }
    }
    free(heap);
  }
}

static void evaluate(const mjModel* m, mjData* d, Forcing* f) {
  int k = f->k, nv = (int)m->nv;
  double t = d->time;
  check_initial(m, d, f);
  if (d->nefc > 0) {
    if (!f->warned_constraint) {
      f->warned_constraint = 1;
      mju_warning(PLUGIN_NAME ": %d active constraints at t = %.9g s; exact forcing assumes none "
                  "(the forcing forces are set to NaN)", d->nefc, t);
    }
    set_nan(f, d);
    return;
  }
  for (int j = 0; j < k; j++) {
    if (!in_range(f, j, t)) {
      if (!f->warned_range) {
        const double* tj = f->t + f->first[j];
        f->warned_range = 1;
        mju_warning(PLUGIN_NAME ": actuator '%s': time %.9g s is outside its table's range "
                    "[%.9g, %.9g] s (the forcing forces are set to NaN)",
                    actuator_name(m, f->actuator[j]), t, tj[0], tj[f->count[j] - 1]);
      }
      set_nan(f, d);
      return;
    }
  }

  /* f0: every other smooth force */
  mjtNum* f0 = f->f0;
  mju_sub(f0, d->qfrc_passive, d->qfrc_bias, nv);
  mju_addTo(f0, d->qfrc_applied, nv);
  add_other_actuators(m, d, f, f0);
  if (m->flg_gravcomp && !mjDISABLED(mjDSBL_GRAVITY) && mju_norm3(m->opt.gravity)) {
    static const int dofnum[4] = {6, 3, 1, 1};
    for (int i = 0; i < m->njnt; i++) {
      if (!m->jnt_actgravcomp[i]) continue;
      int adr = m->jnt_dofadr[i];
      mju_addTo(f0 + adr, d->qfrc_gravcomp + adr, dofnum[m->jnt_type[i]]);
    }
  }
  for (int b = 1; b < m->nbody; b++) {  /* as mj_xfrcAccumulate */
    const mjtNum* xfrc = d->xfrc_applied + 6 * b;
    if (xfrc[0] || xfrc[1] || xfrc[2] || xfrc[3] || xfrc[4] || xfrc[5]) {
      mj_applyFT(m, d, xfrc, xfrc + 3, d->xipos + 3 * b, b, f0);
    }
  }
  for (int j = 0; j < k; j++) f->a[j] = lookup(f, j, f->qa, t);
  /* lambda with this stage's factorization of M (qLD, from mj_fwdPosition): solve.c */
  if (!vom_forcing_lambda(m, d, f, f->a)) {
    set_nan(f, d);
    return;
  }
  for (int j = 0; j < k; j++) d->actuator_force[f->outadr[j]] = f->b[j];
}

/* ------------------------------------------------------------------------------------------ */
/* plugin callbacks */

static int forcing_nstate(const mjModel* m, int instance) {
  (void)m;
  (void)instance;
  return 0;
}

static int forcing_init(const mjModel* m, mjData* d, int instance) {
  char err[512] = "";
  Forcing* f = forcing_new(m, instance, err, sizeof(err));
  if (!f) {
    mju_error("%s", err);
    return -1;
  }
  d->plugin_data[instance] = (uintptr_t)f;
  return 0;
}

static void forcing_destroy(mjData* d, int instance) {
  forcing_free((Forcing*)d->plugin_data[instance]);
  d->plugin_data[instance] = 0;
}

/* A reset keeps the tables read at init, unless the model's config 'revision' differs from the
 * one read: then the whole config is read again (a sweep writes each case's tables into
 * m->plugin_attr of one compiled model with a new revision and resets the same mjData); a bad
 * config is refused with mju_error naming the attribute, and the instance keeps its tables. */
static void forcing_reset(const mjModel* m, mjtNum* plugin_state, void* plugin_data,
                          int instance) {
  (void)plugin_state;
  Forcing* f = (Forcing*)plugin_data;
  const char* rev = mj_getPluginConfig(m, instance, "revision");
  if (f && strcmp(rev ? rev : "", f->revision)) {
    char err[512] = "";
    Forcing* fresh = forcing_new(m, instance, err, sizeof(err));
    if (!fresh) {
      mju_error("%s", err);
      return;
    }
    forcing_clear(f);
    *f = *fresh;  /* f's address is what d->plugin_data holds: keep it */
    free(fresh);
  }
  if (f) f->warned_initial = f->warned_range = f->warned_constraint = 0;
}

static void forcing_compute(const mjModel* m, mjData* d, int instance, int capability_bit) {
  Forcing* f = (Forcing*)d->plugin_data[instance];
  if (!f || !(capability_bit & mjPLUGIN_ACTUATOR)) return;
  evaluate(m, d, f);
}

void vom_forcing_register(void) {
  base64_init();
  mjpPlugin plugin;
  mjp_defaultPlugin(&plugin);
  plugin.name = PLUGIN_NAME;
  plugin.capabilityflags |= mjPLUGIN_ACTUATOR;
  plugin.nattribute = (int)(sizeof(kAttributes) / sizeof(kAttributes[0]));
  plugin.attributes = kAttributes;
  plugin.nstate = forcing_nstate;
  plugin.init = forcing_init;
  plugin.destroy = forcing_destroy;
  plugin.reset = forcing_reset;
  plugin.compute = forcing_compute;
  mjp_registerPlugin(&plugin);
}
