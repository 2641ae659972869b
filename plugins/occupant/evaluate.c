/* The laws over the whole occupant at one state (physics.Laws.evaluate of vom_mj/laws/
 * reference.py, line by line; keep the two in step): per joint its quantities (quantities.c)
 * and laws (laws.c), the generalized force of every moment through the bodies' Jacobians, the
 * Maxwell muscle rates, the dissipated power, and the per-joint report the sensors copy.
 */

#include "evaluate.h"

#include <math.h>
#include <stddef.h>
#include <string.h>

#include <mujoco/mujoco.h>

#include "laws.h"
#include "quantities.h"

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

double occupant_evaluate(const mjModel* m, mjData* d, const Occupant* o, mjtNum* qfrc,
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
    double bent[3][3];  /* a' = N a for a joint with a neutral frame (Laws.evaluate) */
    if (o->bent[i]) {
      neutral_axes(bent, o->neutral + 9 * i, a);
      a = (const double(*)[3])bent;
    }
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
