/* Error-controlled integration of an occupant model: classic RK4 with an embedded third-order
 * solution, step size chosen from the difference, rejected steps retried.
 *
 * The stages are MuJoCo's RK4 (mj_RungeKutta: A = [1/2; 0 1/2; 0 0 1], c = (0, 1/2, 1/2, 1),
 * b = (1/6, 1/3, 1/3, 1/6)), written here so that the step may change from one step to the
 * next: each stage sets qpos (mj_integratePos: quaternions stay on the sphere), qvel, act and
 * time in mjData and calls mj_forwardSkip(m, d, mjSTAGE_NONE, 1), so qacc and act_dot come
 * from MuJoCo with every plugin (vom.occupant's laws and Maxwell act states, vom.forcing's exact
 * forced motion at the stage time) as in mj_step. The accepted state is y1 = y0 + h sum b_i k_i
 * with act clamped to actrange where actlimited (as mj_advance does).
 *
 * The embedded solution uses a fifth stage, k5 = f(t + h, y1) (FSAL: it is the next step's
 * first stage, so an accepted step costs 4 evaluations, as a fixed RK4 step does). With c5 = 1
 * and a5j = b_j, weights bh = (bh1..bh5) of order 3 must satisfy
 *     sum bh = 1, sum bh c = 1/2, sum bh c^2 = 1/3, sum bh A c = 1/6;
 * with Ac = (0, 0, 1/4, 1/2, 1/2) these give bh2 = bh3 = 1/3, bh1 = 1/6, bh4 + bh5 = 1/6. bh5 = 0
 * is RK4 itself; bh = (1/6, 1/3, 1/3, 0, 1/6) is the third-order member (it meets sum bh c^3 =
 * 1/4 and sum bh c A c = 1/8 but not sum bh A c^2 = 1/12: 7/72), so the local error estimate is
 *     e = y1 - yh = (h / 6) (k4 - k5)            (O(h^4): k4 and k5 differ in the state only)
 * tests/test_adaptive.py checks these weights against the order conditions and the estimate's
 * h^4 scaling. The components of e: positions h/6 (qvel_4 - qvel_1) in the tangent space (m,
 * rad), velocities h/6 (qacc_4 - qacc_5), act states h/6 (act_dot_4 - act_dot_5).
 *
 * Error ratio: err = max_i |e_i| / (tol (1 + s_i)), s_i = 0 for positions (absolute: metres
 * and radians of an occupant are of order one), max(|y0_i|, |y1_i|) for velocities and act
 * states (relative above one: velocities of tens of rad/s, muscle forces of hundreds of N).
 * A step is accepted when err <= 1. Next step: h * min(grow, max(shrink, safety err^-1/4))
 * (the estimate is O(h^4)); after a rejection it does not grow. A non-finite estimate is a
 * rejection with the largest shrink. The step is capped at h_max and the last one ends at
 * t_end exactly; below h_min the run stops (VOM_STEP_TOO_SMALL / VOM_STEP_NONFINITE with the
 * time), so a stop entry or a contact onset is met with small steps, never skipped.
 *
 * Rejected steps leave no trace: the start state (time, qpos, qvel, act, plugin_state) is kept
 * here and restored before each try; its derivative k1 is kept too. Everything else in mjData
 * is recomputed by each stage's mj_forwardSkip.
 *
 * Thread safety: all memory is allocated per call; nothing global is written, so many mjData
 * may be integrated in parallel.
 */

#include "stepper.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include <mujoco/mujoco.h>

typedef struct {
  int nq, nv, na, ns;
  mjtNum *q0, *v0, *a0, *s0;      /* start of the step: qpos, qvel, act, plugin_state */
  mjtNum *vel[5], *acc[5], *ad[5]; /* per stage: qvel, qacc, act_dot (stage 5 = FSAL) */
  mjtNum *qs;                      /* a stage's qpos */
  mjtNum *as;                      /* a stage's act, then the candidate's */
  mjtNum *q1;                      /* the accepted candidate's qpos (qvel, act: vel[4], as) */
  mjtNum *dq, *dv, *da;            /* weighted sums */
  mjtNum *block;
} Work;

static int work_alloc(const mjModel* m, Work* w) {
  w->nq = (int)m->nq;
  w->nv = (int)m->nv;
  w->na = (int)m->na;
  w->ns = (int)m->npluginstate;
  size_t n = (size_t)(3 * w->nq + 12 * w->nv + 8 * w->na + w->ns + 8);
  w->block = (mjtNum*)calloc(n, sizeof(mjtNum));
  if (!w->block) return 0;
  mjtNum* p = w->block;
#define TAKE(name, count) do { name = p; p += (count); } while (0)
  TAKE(w->q0, w->nq);
  TAKE(w->q1, w->nq);
  TAKE(w->v0, w->nv);
  TAKE(w->a0, w->na);
  TAKE(w->s0, w->ns);
  /* qvel of stages 2..4 and of the candidate (stage 1's is v0 itself) */
  w->vel[0] = w->v0;
  TAKE(w->vel[1], w->nv);
  TAKE(w->vel[2], w->nv);
  TAKE(w->vel[3], w->nv);
  TAKE(w->vel[4], w->nv);
  TAKE(w->acc[0], w->nv);
  TAKE(w->acc[1], w->nv);
  TAKE(w->acc[2], w->nv);
  TAKE(w->acc[3], w->nv);
  TAKE(w->acc[4], w->nv);
  for (int i = 0; i < 5; i++) TAKE(w->ad[i], w->na);
  TAKE(w->as, w->na);
  TAKE(w->da, w->na);
  TAKE(w->dq, w->nv);
  TAKE(w->dv, w->nv);
  TAKE(w->qs, w->nq);
#undef TAKE
  return 1;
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

/* Clamp act to actrange where the actuator's activation is limited (as mj_advance does). */
static void clamp_act(const mjModel* m, mjtNum* act) {
  for (int i = 0; i < m->nu; i++) {
    int adr = m->actuator_actadr[i], num = m->actuator_actnum[i];
    if (adr < 0 || !m->actuator_actlimited[i]) continue;
    const mjtNum* r = m->actuator_actrange + 2 * i;
    for (int j = adr; j < adr + num; j++) act[j] = act[j] < r[0] ? r[0] : (act[j] > r[1] ? r[1] : act[j]);
  }
}

static int finite(const mjtNum* x, int n) {
  for (int i = 0; i < n; i++) {
    if (!isfinite(x[i])) return 0;
  }
  return 1;
}

/* One RK4 try of step h from (t, q0, v0, a0) with k1 in acc[0], ad[0], ending at time tn (t +
 * h, or t_end exactly): the candidate in q1, vel[4], as and its derivative k5 in acc[4], ad[4];
 * returns the error ratio (fixed: 0, or NaN for a non-finite state). */
static double try_step(const mjModel* m, mjData* d, Work* w, double t, double h, double tn,
                       double tol, int fixed, int* where) {
  static const double c[3] = {0.5, 0.5, 1.0};
  int nv = w->nv, na = w->na;
  /* stages 2..4: y_i = y0 + h c_i k_(i-1) (the RK4 tableau is diagonal) */
  for (int i = 1; i < 4; i++) {
    double a = c[i - 1] * h;
    mju_copy(w->qs, w->q0, w->nq);
    mj_integratePos(m, w->qs, w->vel[i - 1], a);
    mju_addScl(w->vel[i], w->v0, w->acc[i - 1], a, nv);
    if (na) mju_addScl(w->as, w->a0, w->ad[i - 1], a, na);
    evaluate(m, d, w, t + a, w->qs, w->vel[i], w->as, w->acc[i], w->ad[i]);
  }
  /* the fourth-order solution: weights 1/6, 1/3, 1/3, 1/6 */
  for (int j = 0; j < nv; j++) {
    w->dq[j] = (w->vel[0][j] + 2.0 * (w->vel[1][j] + w->vel[2][j]) + w->vel[3][j]) / 6.0;
    w->dv[j] = (w->acc[0][j] + 2.0 * (w->acc[1][j] + w->acc[2][j]) + w->acc[3][j]) / 6.0;
  }
  for (int j = 0; j < na; j++) {
    w->da[j] = (w->ad[0][j] + 2.0 * (w->ad[1][j] + w->ad[2][j]) + w->ad[3][j]) / 6.0;
  }
  /* keep stage 4's qvel (the position error needs it) before vel[4] takes the candidate's */
  mjtNum* v4 = w->vel[3];
  mju_copy(w->q1, w->q0, w->nq);
  mj_integratePos(m, w->q1, w->dq, h);
  mju_addScl(w->vel[4], w->v0, w->dv, h, nv);
  if (na) {
    mju_addScl(w->as, w->a0, w->da, h, na);
    clamp_act(m, w->as);
  }
  /* FSAL stage: the candidate's derivative (the next step's k1 when accepted) */
  evaluate(m, d, w, tn, w->q1, w->vel[4], w->as, w->acc[4], w->ad[4]);
  if (fixed) {
    return (finite(w->acc[4], nv) && finite(w->vel[4], nv) && finite(w->ad[4], na)) ? 0.0 : NAN;
  }
  /* e = h/6 (k4 - k5), scaled component by component; NaN propagates to a rejection */
  double err = 0.0, e6 = h / 6.0;
  for (int j = 0; j < nv; j++) {
    double ep = fabs(e6 * (v4[j] - w->vel[4][j])) / tol;
    double sv = fmax(fabs(w->v0[j]), fabs(w->vel[4][j]));
    double ev = fabs(e6 * (w->acc[3][j] - w->acc[4][j])) / (tol * (1.0 + sv));
    if (!(ep <= err)) { err = ep; *where = j; }  /* NaN wins */
    if (!(ev <= err)) { err = ev; *where = nv + j; }
  }
  for (int j = 0; j < na; j++) {
    double sa = fmax(fabs(w->a0[j]), fabs(w->as[j]));
    double ea = fabs(e6 * (w->ad[3][j] - w->ad[4][j])) / (tol * (1.0 + sa));
    if (!(ea <= err)) { err = ea; *where = 2 * nv + j; }
  }
  return err;
}

static double factor(const VomStepper* s, double err) {
  if (!(err == err)) return s->shrink;
  if (err <= 0.0) return s->grow;
  double f = s->safety * pow(err, -0.25);
  return f < s->shrink ? s->shrink : (f > s->grow ? s->grow : f);
}

int vom_stepper_size(void) { return (int)sizeof(VomStepper); }

int vom_step_adaptive(const mjModel* m, mjData* d, VomStepper* s, double* time, double* qpos,
                      double* qvel, double* act, double* qacc, double* act_dot, double* hist_h,
                      int* hist_rejected) {
  s->rows = 0;
  s->rejected = 0;
  s->fail_time = d->time;
  if (!(s->tol > 0.0) || !(s->h_min > 0.0) || !(s->h_max >= s->h_min) || !(s->h > 0.0) ||
      !(s->safety > 0.0 && s->safety <= 1.0) || !(s->grow > 1.0) ||
      !(s->shrink > 0.0 && s->shrink < 1.0) || s->capacity < 0) {
    return s->status = VOM_STEP_BADARGS;
  }
  Work w;
  if (!work_alloc(m, &w)) return s->status = VOM_STEP_BADARGS;
  int nq = w.nq, nv = w.nv, na = w.na;
  double t = d->time;
  mju_copy(w.q0, d->qpos, nq);
  mju_copy(w.v0, d->qvel, nv);
  if (na) mju_copy(w.a0, d->act, na);
  if (w.ns) mju_copy(w.s0, d->plugin_state, w.ns);
  evaluate(m, d, &w, t, w.q0, w.v0, w.a0, w.acc[0], w.ad[0]);
  double h = s->fixed ? s->h : fmin(s->h, s->h_max);
  int status = VOM_STEP_DONE, tries = 0, forced = 0, clean = 1;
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
    double err = try_step(m, d, &w, t, step, tn, s->tol, s->fixed, &s->err_index);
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
      double hn = step * factor(s, err);
      if (s->fixed || hn < s->h_min) {
        status = (err == err) ? VOM_STEP_TOO_SMALL : VOM_STEP_NONFINITE;
        s->fail_time = t;
        break;
      }
      h = hn;
      continue;
    }
    /* accepted */
    clean = 1;
    int r = s->rows++;
    time[r] = tn;
    mju_copy(qpos + (size_t)r * nq, w.q1, nq);
    mju_copy(qvel + (size_t)r * nv, w.vel[4], nv);
    mju_copy(qacc + (size_t)r * nv, w.acc[4], nv);
    if (na) {
      mju_copy(act + (size_t)r * na, w.as, na);
      mju_copy(act_dot + (size_t)r * na, w.ad[4], na);
    }
    hist_h[r] = step;
    hist_rejected[r] = tries;
    s->err_last = err;
    /* the candidate becomes the start; its derivative (FSAL) is the next k1 */
    t = tn;
    mju_copy(w.q0, w.q1, nq);
    mju_copy(w.v0, w.vel[4], nv);
    mju_copy(w.acc[0], w.acc[4], nv);
    if (na) {
      mju_copy(w.a0, w.as, na);
      mju_copy(w.ad[0], w.ad[4], na);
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
      double f = factor(s, err);
      if (tries && f > 1.0) f = 1.0;  /* no growth right after a rejection */
      /* a shortened last step does not shrink the proposal */
      double base = (last && step < h) ? h : step;
      h = fmin(base * f, s->h_max);
    }
    tries = 0;
  }
  /* d holds the last accepted state and its forward dynamics (the FSAL evaluation), unless
   * the last evaluation was of a rejected try: then evaluate the start again */
  if (!clean) {
    evaluate(m, d, &w, t, w.q0, w.v0, w.a0, w.acc[4], w.ad[4]);
  }
  s->h = h;
  free(w.block);
  return s->status = status;
}
