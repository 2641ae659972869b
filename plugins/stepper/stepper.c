/* Error-controlled integration of an occupant model: an embedded Runge-Kutta pair whose last
 * stage is FSAL, the step chosen from the difference, rejected steps retried.
 *
 * Two pairs (VomStepper.method). VOM_METHOD_RK43: MuJoCo's RK4 (mj_RungeKutta: A = [1/2; 0 1/2;
 * 0 0 1], c = (0, 1/2, 1/2, 1), b = (1/6, 1/3, 1/3, 1/6)) with a fifth stage k5 = f(t + h, y1)
 * (FSAL: the next step's first stage, so an accepted step costs 4 evaluations, as a fixed RK4
 * step does). With c5 = 1 and a5j = b_j, weights bh of order 3 must satisfy
 *     sum bh = 1, sum bh c = 1/2, sum bh c^2 = 1/3, sum bh A c = 1/6;
 * with Ac = (0, 0, 1/4, 1/2, 1/2) these give bh2 = bh3 = 1/3, bh1 = 1/6, bh4 + bh5 = 1/6. bh5 = 0
 * is RK4 itself; bh = (1/6, 1/3, 1/3, 0, 1/6) is the third-order member (it meets sum bh c^3 =
 * 1/4 and sum bh c A c = 1/8 but not sum bh A c^2 = 1/12: 7/72), so the local error estimate is
 *     e = y1 - yh = (h / 6) (k4 - k5)            (O(h^4): k4 and k5 differ in the state only)
 * VOM_METHOD_DP54: Dormand and Prince's 5(4) (7 stages, FSAL: 6 evaluations a step), whose
 * estimate also sees the time dependence of the forcing (RK4's nodes 0, 1/2, 1 cannot: its
 * estimate cancels for y' = f(t)). tests/test_adaptive.py checks both tableaus against their
 * order conditions and the estimates' h^(p+1) scaling.
 *
 * Each stage sets qpos, qvel, act and time in mjData and calls mj_forwardSkip(m, d,
 * mjSTAGE_NONE, 1), so qacc and act_dot come from MuJoCo with every plugin (vom.occupant's laws
 * and Maxwell act states, vom.forcing's exact forced motion at the stage time) as in mj_step.
 * The candidate's act is clamped to actrange where actlimited (as mj_advance does). Ball and free
 * joint orientations are integrated as MuJoCo 4's RK4 does (Runge-Kutta-Munthe-Kaas): q = q0
 * exp(rot) with rot integrated in a vector space, so a stage's position rate is not its angular
 * velocity w but dexp^-1_{-rot} w = w + rot x w / 2 + c(|rot|) rot x (rot x w) (`rkmk`); fixed
 * RK43 steps therefore equal mj_step's to round-off (tests/test_adaptive.py).
 *
 * Error ratio: the estimate e = h sum_i e_i k_i per component (positions: the tangent-space
 * rates, m and rad; velocities; act states), each over tol (1 + s_i), s_i = 0 for positions
 * (absolute: metres and radians of an occupant are of order one), max(|y0_i|, |y1_i|) for
 * velocities and act states (relative above one: velocities of tens of rad/s, muscle forces of
 * hundreds of N); the norm is their largest or their root mean square (VomStepper.norm). Forced
 * coordinates (the model's vom.forcing instances, read from plugin_data: plugins/forcing/
 * forcing.h) add their step's change of q and qdot against the prescription's change (cubic
 * Hermite on the plugin's tables), since the estimate above cannot see how well a step follows
 * a time-dependent prescription; after every accepted step they are put back on the
 * prescription (`project`), so what the step left of their error cannot pile up over a run
 * (check_prescription holds to ~1e-11 where it would drift to 1e-5).
 * A step is accepted when the ratio is <= 1. Next step: h min(grow, max(shrink, safety
 * err^-1/(p+1))) (p the estimate's order); after a rejection it does not grow, and a second
 * rejection of the same step shrinks by the order measured from its two tries (at a stop entry
 * the error falls like h^2, not h^(p+1), and the usual factor would be rejected again). A
 * non-finite estimate is a rejection with the largest shrink. The step is capped at h_max and
 * the last one ends at t_end exactly; below h_min the run stops (VOM_STEP_TOO_SMALL or
 * VOM_STEP_NONFINITE, with the time), so a stop entry or a contact onset is met with small
 * steps, never skipped.
 *
 * Rejected steps leave no trace: the start state (time, qpos, qvel, act, plugin_state) is kept
 * here and restored before each try; its derivative k1 is kept too. Everything else in mjData
 * is recomputed by each stage's mj_forwardSkip. After an accepted step the plugins' advance
 * callbacks run on it, as mj_advance runs them after a step (vom.contact updates its largest
 * depths and adds the hysteresis loss to its dissipation act, which the row then holds); the
 * FSAL derivative is kept, since those updates leave the forces at that state as they were
 * (the hysteresis law is continuous where the depth passes its old largest value).
 *
 * Thread safety: all memory is allocated per call; nothing global is written, so many mjData
 * may be integrated in parallel.
 */

#include "stepper.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include <mujoco/mjplugin.h>
#include <mujoco/mujoco.h>

#include "../forcing/forcing.h"

#define MAXSTAGE 7
#define MAXFORCING 8

/* An explicit embedded pair whose last stage is FSAL (c = 1, its row of A the propagated
 * weights b): stage i is evaluated at t + c_i h on y0 + h sum_j a_ij k_j; the error estimate
 * is h sum_i e_i k_i (e = b - bh); the step factor's exponent is 1 / (order of bh + 1). */
typedef struct {
  int stages;
  double c[MAXSTAGE];
  double a[MAXSTAGE][MAXSTAGE];
  double e[MAXSTAGE];
  double exponent;
} Tableau;

static const Tableau kRK43 = {
  5,
  {0.0, 0.5, 0.5, 1.0, 1.0},
  {{0}, {0.5}, {0.0, 0.5}, {0.0, 0.0, 1.0}, {1.0 / 6, 1.0 / 3, 1.0 / 3, 1.0 / 6}},
  {0.0, 0.0, 0.0, 1.0 / 6, -1.0 / 6},
  0.25,
};

/* Dormand & Prince (1980), RK5(4)7FM */
static const Tableau kDP54 = {
  7,
  {0.0, 1.0 / 5, 3.0 / 10, 4.0 / 5, 8.0 / 9, 1.0, 1.0},
  {{0},
   {1.0 / 5},
   {3.0 / 40, 9.0 / 40},
   {44.0 / 45, -56.0 / 15, 32.0 / 9},
   {19372.0 / 6561, -25360.0 / 2187, 64448.0 / 6561, -212.0 / 729},
   {9017.0 / 3168, -355.0 / 33, 46732.0 / 5247, 49.0 / 176, -5103.0 / 18656},
   {35.0 / 384, 0.0, 500.0 / 1113, 125.0 / 192, -2187.0 / 6784, 11.0 / 84}},
  {71.0 / 57600, 0.0, -71.0 / 16695, 71.0 / 1920, -17253.0 / 339200, 22.0 / 525, -1.0 / 40},
  0.2,
};

static const Tableau* tableau(int method) { return method == VOM_METHOD_DP54 ? &kDP54 : &kRK43; }

int vom_stepper_tableau(int method, double* c, double* a, double* e) {
  const Tableau* tb = tableau(method);
  for (int i = 0; i < tb->stages; i++) {
    c[i] = tb->c[i];
    e[i] = tb->e[i];
    for (int j = 0; j < tb->stages; j++) a[i * tb->stages + j] = tb->a[i][j];
  }
  return tb->stages;
}

typedef struct {
  int nq, nv, na, ns;
  const Forcing* forcing[MAXFORCING];  /* the model's vom.forcing instances (their tables) */
  int nforcing;
  mjtNum *q0, *v0, *a0, *s0;  /* start of the step: qpos, qvel, act, plugin_state */
  /* per stage: qvel, position rate (qvel, RKMK-mapped into the step's chart), qacc, act_dot;
   * stage 0's qvel and rate are v0; the last stage is the candidate (FSAL) */
  mjtNum *vel[MAXSTAGE], *rate[MAXSTAGE], *acc[MAXSTAGE], *ad[MAXSTAGE];
  mjtNum *qs;                 /* a stage's qpos; after a try, the candidate's */
  mjtNum *as;                 /* a stage's act; after a try, the candidate's */
  mjtNum *dq, *dv, *da;       /* weighted sums */
  mjtNum *vlast;              /* the candidate's qvel (vel[last]) */
  mjtNum *block;
} Work;

static int work_alloc(const mjModel* m, Work* w) {
  w->nq = (int)m->nq;
  w->nv = (int)m->nv;
  w->na = (int)m->na;
  w->ns = (int)m->npluginstate;
  size_t n = (size_t)(2 * w->nq + (4 * MAXSTAGE + 4) * w->nv + (MAXSTAGE + 3) * w->na + w->ns + 8);
  w->block = (mjtNum*)calloc(n, sizeof(mjtNum));
  if (!w->block) return 0;
  mjtNum* p = w->block;
#define TAKE(name, count) do { name = p; p += (count); } while (0)
  TAKE(w->q0, w->nq);
  TAKE(w->qs, w->nq);
  TAKE(w->v0, w->nv);
  TAKE(w->a0, w->na);
  TAKE(w->s0, w->ns);
  w->vel[0] = w->rate[0] = w->v0;
  for (int i = 1; i < MAXSTAGE; i++) {
    TAKE(w->vel[i], w->nv);
    TAKE(w->rate[i], w->nv);
  }
  for (int i = 0; i < MAXSTAGE; i++) {
    TAKE(w->acc[i], w->nv);
    TAKE(w->ad[i], w->na);
  }
  TAKE(w->as, w->na);
  TAKE(w->da, w->na);
  TAKE(w->dq, w->nv);
  TAKE(w->dv, w->nv);
#undef TAKE
  return 1;
}

/* The vom.forcing instances of the model, read from mjData's plugin_data (their prescription
 * tables, plugins/forcing/forcing.h). */
static void find_forcing(const mjModel* m, const mjData* d, Work* w) {
  w->nforcing = 0;
  for (int i = 0; i < m->nplugin && w->nforcing < MAXFORCING; i++) {
    const mjpPlugin* p = mjp_getPluginAtSlot(m->plugin[i]);
    if (p && p->name && !strcmp(p->name, VOM_FORCING_NAME) && d->plugin_data[i]) {
      w->forcing[w->nforcing++] = (const Forcing*)d->plugin_data[i];
    }
  }
}

/* A forced coordinate's prescribed q and qdot at time x: cubic Hermite on its table (q with
 * qdot, qdot with qacc; exact for the motion the plugin imposes between consistent knots, whose
 * qacc is linear there), constant for a one-row table. */
static void prescribed(const Forcing* f, int j, double x, double* q, double* qd) {
  int n = f->count[j], o = f->first[j];
  const double *t = f->t + o, *Q = f->q + o, *V = f->qd + o, *A = f->qa + o;
  if (n == 1) {
    *q = Q[0];
    *qd = V[0];
    return;
  }
  int lo = vom_forcing_search(f, j, x) - 1;  /* t[lo] < x <= t[lo + 1] */
  lo = lo < 0 ? 0 : (lo > n - 2 ? n - 2 : lo);
  int hi = lo + 1;
  double h = t[hi] - t[lo], s = (x - t[lo]) / h;
  s = s < 0.0 ? 0.0 : (s > 1.0 ? 1.0 : s);
  double s2 = s * s, s3 = s2 * s;
  double h00 = 2 * s3 - 3 * s2 + 1, h10 = s3 - 2 * s2 + s, h01 = -2 * s3 + 3 * s2, h11 = s3 - s2;
  *q = h00 * Q[lo] + h10 * h * V[lo] + h01 * Q[hi] + h11 * h * V[hi];
  *qd = h00 * V[lo] + h10 * h * A[lo] + h01 * V[hi] + h11 * h * A[hi];
}

/* Put the candidate's forced coordinates (qs, vel[last]) on their prescription at tn; returns
 * whether anything moved. */
static int project(Work* w, double tn) {
  int moved = 0;
  for (int k = 0; k < w->nforcing; k++) {
    const Forcing* f = w->forcing[k];
    for (int j = 0; j < f->k; j++) {
      double q, qd;
      prescribed(f, j, tn, &q, &qd);
      q += f->offset[j];
      mjtNum* qp = w->qs + f->qposadr[j];
      mjtNum* vp = w->vlast + f->dof[j];
      moved |= (*qp != q) || (*vp != qd);
      *qp = q;
      *vp = qd;
    }
  }
  return moved;
}

/* Evaluate the derivative at (t, qpos, qvel, act): qacc and act_dot into acc, ad. */
static void evaluate(const mjModel* m, mjData* d, const Work* w, double t, const mjtNum* qpos,
                     const mjtNum* qvel, const mjtNum* act, mjtNum* acc, mjtNum* ad) {
  mju_copy(d->qpos, qpos, w->nq);
  mju_copy(d->qvel, qvel, w->nv);
  if (w->na) mju_copy(d->act, act, w->na);
  d->time = t;
  mj_forwardSkip(m, d, mjSTAGE_NONE, 1);
  mju_copy(acc, d->qacc, w->nv);
  if (w->na) mju_copy(ad, d->act_dot, w->na);
}

/* RKMK: the position rate of ball and free joint orientations at rotation vector h * dq from the
 * step's start: out = dexp^-1_{-rot}(vel) on their angular dofs, vel elsewhere. */
static void rkmk(const mjModel* m, mjtNum* out, const mjtNum* vel, const mjtNum* dq, double h) {
  mju_copy(out, vel, m->nv);
  for (int j = 0; j < m->njnt; j++) {
    int type = m->jnt_type[j], adr = m->jnt_dofadr[j];
    if (type == mjJNT_FREE) {
      adr += 3;
    } else if (type != mjJNT_BALL) {
      continue;
    }
    mjtNum rot[3] = {h * dq[adr], h * dq[adr + 1], h * dq[adr + 2]}, a[3], b[3];
    double th = mju_norm3(rot);
    double c = th < 1e-4 ? 1.0 / 12.0 + th * th / 720.0
                         : 1.0 / (th * th) - (1.0 + cos(th)) / (2.0 * th * sin(th));
    mju_cross(a, rot, vel + adr);
    mju_cross(b, rot, a);
    for (int k = 0; k < 3; k++) out[adr + k] = vel[adr + k] + 0.5 * a[k] + c * b[k];
  }
}

/* The plugins' advance callbacks (mj_advance's last part) on the accepted state (qs, vel[last],
 * as, time tn) put into d; as takes d's act after them. Returns whether any plugin has one. */
static int advance(const mjModel* m, mjData* d, Work* w, double tn) {
  int any = 0;
  for (int i = 0; i < m->nplugin; i++) {
    const mjpPlugin* p = mjp_getPluginAtSlot(m->plugin[i]);
    if (!p || !p->advance) continue;
    if (!any) {
      mju_copy(d->qpos, w->qs, w->nq);
      mju_copy(d->qvel, w->vlast, w->nv);
      if (w->na) mju_copy(d->act, w->as, w->na);
      d->time = tn;
      any = 1;
    }
    p->advance(m, d, i);
  }
  if (any && w->na) mju_copy(w->as, d->act, w->na);
  return any;
}

/* Clamp act to actrange where the actuator's activation is limited (as mj_advance does). */
static void clamp_act(const mjModel* m, mjtNum* act) {
  for (int i = 0; i < m->nu; i++) {
    int adr = m->actuator_actadr[i], num = m->actuator_actnum[i];
    if (adr < 0 || !m->actuator_actlimited[i]) continue;
    const mjtNum* r = m->actuator_actrange + 2 * i;
    for (int j = adr; j < adr + num; j++) {
      act[j] = act[j] < r[0] ? r[0] : (act[j] > r[1] ? r[1] : act[j]);
    }
  }
}

static int finite(const mjtNum* x, int n) {
  for (int i = 0; i < n; i++) {
    if (!isfinite(x[i])) return 0;
  }
  return 1;
}

/* One try of step h from (t, q0, v0, a0) with k1 in acc[0], ad[0], ending at time tn (t + h,
 * or t_end exactly): the candidate in qs, vel[last], as and its derivative (FSAL) in acc[last],
 * ad[last]; returns the error ratio (fixed: 0, or NaN for a non-finite state). */
static double try_step(const mjModel* m, mjData* d, Work* w, const Tableau* tb, double t,
                       double h, double tn, double tol, int fixed, int rms, int* where) {
  int nv = w->nv, na = w->na, last = tb->stages - 1;
  for (int i = 1; i < tb->stages; i++) {
    /* y_i = y0 + h sum_j a_ij k_j; qpos by the rotation vector h dq (RKMK) */
    mju_zero(w->dq, nv);
    mju_zero(w->dv, nv);
    if (na) mju_zero(w->da, na);
    for (int j = 0; j < i; j++) {
      double a = tb->a[i][j];
      if (a == 0.0) continue;
      mju_addToScl(w->dq, w->rate[j], a, nv);
      mju_addToScl(w->dv, w->acc[j], a, nv);
      if (na) mju_addToScl(w->da, w->ad[j], a, na);
    }
    mju_copy(w->qs, w->q0, w->nq);
    mj_integratePos(m, w->qs, w->dq, h);
    mju_addScl(w->vel[i], w->v0, w->dv, h, nv);
    if (na) {
      mju_addScl(w->as, w->a0, w->da, h, na);
      if (i == last) clamp_act(m, w->as);  /* the candidate, as mj_advance clamps it */
    }
    rkmk(m, w->rate[i], w->vel[i], w->dq, h);
    evaluate(m, d, w, i == last ? tn : t + tb->c[i] * h, w->qs, w->vel[i], w->as, w->acc[i],
             w->ad[i]);
  }
  if (fixed) {
    return (finite(w->acc[last], nv) && finite(w->vel[last], nv) && finite(w->ad[last], na))
               ? 0.0 : NAN;
  }
  /* e = h sum_i e_i k_i, scaled component by component; NaN propagates to a rejection */
  mju_zero(w->dq, nv);
  mju_zero(w->dv, nv);
  if (na) mju_zero(w->da, na);
  for (int i = 0; i < tb->stages; i++) {
    double e = tb->e[i] * h;
    if (e == 0.0) continue;
    mju_addToScl(w->dq, w->rate[i], e, nv);
    mju_addToScl(w->dv, w->acc[i], e, nv);
    if (na) mju_addToScl(w->da, w->ad[i], e, na);
  }
  double err = 0.0, sum = 0.0;
  for (int j = 0; j < nv; j++) {
    double ep = fabs(w->dq[j]) / tol;
    double sv = fmax(fabs(w->v0[j]), fabs(w->vel[last][j]));
    double ev = fabs(w->dv[j]) / (tol * (1.0 + sv));
    sum += ep * ep + ev * ev;
    if (!(ep <= err)) { err = ep; *where = j; }  /* NaN wins */
    if (!(ev <= err)) { err = ev; *where = nv + j; }
  }
  for (int j = 0; j < na; j++) {
    double sa = fmax(fabs(w->a0[j]), fabs(w->as[j]));
    double ea = fabs(w->da[j]) / (tol * (1.0 + sa));
    sum += ea * ea;
    if (!(ea <= err)) { err = ea; *where = 2 * nv + j; }
  }
  /* forced coordinates: the estimate above cannot see errors of the prescription's time
   * dependence (k_last - k_4 cancel it: both stages are at t + h), so this step's change of
   * each forced q and qdot is compared with the prescription's own change */
  int count = 2 * nv + na, where_f = count;
  for (int k = 0; k < w->nforcing; k++) {
    const Forcing* f = w->forcing[k];
    for (int j = 0; j < f->k; j++, where_f += 2) {
      double q0, v0, q1, v1;
      prescribed(f, j, t, &q0, &v0);
      prescribed(f, j, tn, &q1, &v1);
      double ep = fabs((w->qs[f->qposadr[j]] - w->q0[f->qposadr[j]]) - (q1 - q0)) / tol;
      double sv = fmax(fabs(w->v0[f->dof[j]]), fabs(w->vel[last][f->dof[j]]));
      double ev = fabs((w->vel[last][f->dof[j]] - w->v0[f->dof[j]]) - (v1 - v0)) /
                  (tol * (1.0 + sv));
      sum += ep * ep + ev * ev;
      count += 2;
      if (!(ep <= err)) { err = ep; *where = where_f; }
      if (!(ev <= err)) { err = ev; *where = where_f + 1; }
    }
  }
  if (rms && err == err) err = sqrt(sum / count);
  return err;
}

/* The step factor from this try's error ratio err and the last accepted one's, prev (> 0):
 * with s->pi, the PI controller of Hairer and Wanner's DOPRI5 (err^-(1/(p+1) - 0.75 beta)
 * prev^beta, beta = 0.08 / (p + 1) x 2.5: it damps the step-size oscillation that rejects steps),
 * else err^-1/(p+1); times the safety factor, within [shrink, grow]. */
static double factor(const VomStepper* s, const Tableau* tb, double err, double prev) {
  if (!(err == err)) return s->shrink;
  if (err <= 0.0) return s->grow;
  double beta = s->pi ? 0.2 * tb->exponent : 0.0;
  double f = s->safety * pow(err, -(tb->exponent - 0.75 * beta)) * pow(prev, beta);
  return f < s->shrink ? s->shrink : (f > s->grow ? s->grow : f);
}

int vom_stepper_size(void) { return (int)sizeof(VomStepper); }

int vom_step_adaptive(const mjModel* m, mjData* d, VomStepper* s, double* time, double* qpos,
                      double* qvel, double* act, double* qacc, double* act_dot, double* hist_h,
                      int* hist_rejected, double* sensordata) {
  s->rows = 0;
  s->rejected = 0;
  s->fail_time = d->time;
  if (!(s->err_prev > 0.0)) s->err_prev = 1e-4;
  if (!(s->tol > 0.0) || !(s->h_min > 0.0) || !(s->h_max >= s->h_min) || !(s->h > 0.0) ||
      !(s->safety > 0.0 && s->safety <= 1.0) || !(s->grow > 1.0) ||
      !(s->shrink > 0.0 && s->shrink < 1.0) || s->capacity < 0 ||
      (s->method != VOM_METHOD_RK43 && s->method != VOM_METHOD_DP54)) {
    return s->status = VOM_STEP_BADARGS;
  }
  const Tableau* tb = tableau(s->method);
  int L = tb->stages - 1;
  Work w;
  if (!work_alloc(m, &w)) return s->status = VOM_STEP_BADARGS;
  w.vlast = w.vel[L];
  find_forcing(m, d, &w);
  int nq = w.nq, nv = w.nv, na = w.na;
  double t = d->time;
  mju_copy(w.q0, d->qpos, nq);
  mju_copy(w.v0, d->qvel, nv);
  if (na) mju_copy(w.a0, d->act, na);
  if (w.ns) mju_copy(w.s0, d->plugin_state, w.ns);
  evaluate(m, d, &w, t, w.q0, w.v0, w.a0, w.acc[0], w.ad[0]);
  double h = s->fixed ? s->h : fmin(s->h, s->h_max);
  int status = VOM_STEP_DONE, tries = 0, forced = 0, clean = 1, hold = 0;
  double rej_err = 0.0, rej_h = 0.0;  /* this step's last rejected try */
  while (t < s->t_end) {
    if (s->rows >= s->capacity) {
      status = VOM_STEP_FULL;
      break;
    }
    /* the last step ends at t_end exactly (a remainder under 1e-3 h joins this step) */
    double left = s->t_end - t, step = h < left ? h : left;
    int last = left - step <= 1e-3 * step;
    if (last) step = left;
    double tn = last ? s->t_end : t + step;
    double err = try_step(m, d, &w, tb, t, step, tn, s->tol, s->fixed, s->norm, &s->err_index);
    clean = 0;
    int force = !forced && s->force_reject == s->rows;
    if (s->fixed ? !(err == 0.0) : (force || !(err <= 1.0))) {
      /* rejected: put the start state back (the stages overwrote mjData) */
      s->rejected++;
      tries++;
      s->err_last = err;
      if (w.ns) mju_copy(d->plugin_state, w.s0, w.ns);
      if (force) {
        forced = 1;  /* a forced rejection retries the same step: the run must not change */
        continue;
      }
      double hn = step * factor(s, tb, err, 1.0);
      if (hold && err == err && rej_err > err && rej_h > step) {
        /* a second rejection of this step: the error fell more slowly than h^(p+1) (a stop
         * entry or a kink in the forcing lies inside), so shrink by the order measured from
         * the two tries, between 1 and p + 1 */
        double p = log(rej_err / err) / log(rej_h / step);
        double q = 1.0 / tb->exponent;
        p = p < 1.0 ? 1.0 : (p > q ? q : p);
        double f = s->safety * pow(err, -1.0 / p);
        hn = step * (f < s->shrink ? s->shrink : (f > 1.0 ? 1.0 : f));
      }
      hold = 1;
      rej_err = err;
      rej_h = step;
      if (s->fixed || hn < s->h_min) {
        status = (err == err) ? VOM_STEP_TOO_SMALL : VOM_STEP_NONFINITE;
        s->fail_time = t;
        break;
      }
      h = hn;
      continue;
    }
    /* accepted: the forced coordinates go back on their prescription, so that what the step
     * left of their error (within the tolerance, part of the estimate above) cannot pile up
     * over the run; the FSAL derivative is kept (their qacc is the prescribed one at tn
     * whatever the state; the free coordinates' moves by O(that error)) */
    clean = (!s->fixed && project(&w, tn)) ? 0 : 1;
    int r = s->rows++;
    time[r] = tn;
    mju_copy(qpos + (size_t)r * nq, w.qs, nq);
    mju_copy(qvel + (size_t)r * nv, w.vel[L], nv);
    mju_copy(qacc + (size_t)r * nv, w.acc[L], nv);
    if (na) {
      mju_copy(act + (size_t)r * na, w.as, na);
      mju_copy(act_dot + (size_t)r * na, w.ad[L], na);
    }
    hist_h[r] = step;
    hist_rejected[r] = tries;
    if (sensordata && m->nsensordata) {
      /* the accepted step's sensors: d holds its FSAL evaluation (forward dynamics up to the
       * acceleration, sensors skipped), so only the sensor stages run here. A forced
       * coordinate is read before `project` put it back (they differ by the step's error,
       * within the tolerance). mj_rnePostConstraint first: the acceleration sensors read
       * cacc, which mj_forwardSkip leaves to the sensor stage it skipped (measured: frame
       * angular accelerations of 0 without it). */
      mj_sensorPos(m, d);
      mj_sensorVel(m, d);
      mj_rnePostConstraint(m, d);
      mj_sensorAcc(m, d);
      mju_copy(sensordata + (size_t)r * m->nsensordata, d->sensordata, m->nsensordata);
    }
    /* the plugins' own end of step, as mj_advance calls it after the state and time moved
     * (vom.contact: the largest depths and the hysteresis loss added to its act): on the
     * accepted state, which the row and the next step then take (act included) */
    if (advance(m, d, &w, tn)) {
      if (na) mju_copy(act + (size_t)r * na, w.as, na);
      clean = 0;
    }
    s->err_last = err;
    /* the candidate becomes the start; its derivative (FSAL) is the next k1 */
    t = tn;
    mju_copy(w.q0, w.qs, nq);
    mju_copy(w.v0, w.vel[L], nv);
    mju_copy(w.acc[0], w.acc[L], nv);
    if (na) {
      mju_copy(w.a0, w.as, na);
      mju_copy(w.ad[0], w.ad[L], na);
    }
    if (w.ns) mju_copy(w.s0, d->plugin_state, w.ns);
    double vmax = 0.0;
    for (int j = 0; j < nv; j++) vmax = fmax(vmax, fabs(w.v0[j]));
    if (!(vmax <= s->vmax)) {
      status = VOM_STEP_RUNAWAY;
      s->fail_time = t;
      break;
    }
    if (!s->fixed) {
      double f = factor(s, tb, err, s->err_prev);
      if (hold && f > 1.0) f = 1.0;  /* no growth right after a rejection */
      s->err_prev = fmax(err, 1e-4);
      /* a shortened last step does not shrink the proposal */
      double base = (last && step < h) ? h : step;
      h = fmin(base * f, s->h_max);
    }
    tries = hold = 0;
  }
  /* d holds the last accepted state and its forward dynamics (the FSAL evaluation), unless
   * the last evaluation was of a rejected try: then evaluate the start again */
  if (!clean) evaluate(m, d, &w, t, w.q0, w.v0, w.a0, w.acc[L], w.ad[L]);
  s->h = h;
  free(w.block);
  return s->status = status;
}
