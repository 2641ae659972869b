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

/* A body's angular velocity J_rot qvel summed over its chain (Occupant.chain) */
static void chain_omega(double* w, const mjtNum* cdof, const mjtNum* qvel, const int* dofs,
                        int nd) {
  w[0] = w[1] = w[2] = 0.0;
  for (int k = 0; k < nd; k++) {
    const mjtNum* c = cdof + 6 * dofs[k];
    double q = qvel[dofs[k]];
    w[0] += c[0] * q;
    w[1] += c[1] * q;
    w[2] += c[2] * q;
  }
}

/* qfrc += (J_a - J_b)' tau over the pair's dofs (Occupant.pair_dof): the same products and sums
 * as the dense difference, whose other columns are exactly 0 */
static void add_pair(mjtNum* qfrc, const mjtNum* cdof, const int* dofs, const int* sign, int nd,
                     const double* tau) {
  if (tau[0] == 0.0 && tau[1] == 0.0 && tau[2] == 0.0) return;  /* it would add exactly 0 */
  for (int k = 0; k < nd; k++) {
    const mjtNum* c = cdof + 6 * dofs[k];
    if (sign[k] > 0) {
      qfrc[dofs[k]] += c[0] * tau[0] + c[1] * tau[1] + c[2] * tau[2];
    } else {
      qfrc[dofs[k]] += (-c[0]) * tau[0] + (-c[1]) * tau[1] + (-c[2]) * tau[2];
    }
  }
}

/* Whether the bending stop of block j must be evaluated at R (its atan2 arguments yx): not
 * when it has no nonzero coefficient or R is surely inside the stop cone whatever Theta
 * (laws.c inside_cone), and no sensor reports R and Theta; then the stop adds exactly nothing
 * (bending_stop gives 0 moments) and neither R's atan2 nor Theta (a heading with its atan2, the
 * cone's sin and cos) is computed. */
static int stop_needed(const Block* j, const double yx[2], const mjtNum* report) {
  return report || (j->has_sb && !inside_cone(j, yx[0], yx[1]));
}

/* Then, at the heading whose atan2 arguments are hyx: not when R is surely inside the cone at
 * that heading, tried first with y / x >= atan2(y, x) (x > 0), then with R itself. R's value
 * is set where the stop is needed. */
static int cone_needed(const Block* j, Quantity* r, const double yx[2], const double hyx[2],
                       const mjtNum* report) {
  if (!report && yx[1] > 0.0 && inside_cone_at(j, yx[0] / yx[1], hyx[0], hyx[1])) return 0;
  r->value = atan2(yx[0], yx[1]);
  return report || !inside_cone_at(j, r->value, hyx[0], hyx[1]);
}

/* The same for the twist stop at psi; psi's value is set where the twist stop or the elastic
 * twist (elastic: whether that law is needed) needs it. */
static int twist_stop_needed(const Block* j, Quantity* psi, const double yx[2], int elastic,
                             const mjtNum* report) {
  int stop = report || (j->has_st && !inside_twist(j, yx[0], yx[1]));
  if (stop || elastic) psi->value = atan2(yx[0], yx[1]);
  return stop;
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

/* The laws of a neck bending joint (N-T or N-H, Laws.evaluate's bending_joint) once its
 * quantities are computed: the stop cone on (R, Theta) where `cone`, the elastic law on S where
 * `elastic`, the muscle on R (slot), their generalized force into tau, fs and the report row
 * `block`; adds the dissipated power (W) to *power in the order Laws.evaluate adds it. R's
 * rate only where `rg` (a law uses it). */
static void neck_bending_laws(const Occupant* o, const Block* j, const mjtNum* act, int slot,
                              int block, const Quantity* r, const Quantity* th,
                              const Quantity* sn, int rg, int cone, int elastic,
                              const double* w_rel, const double* s_dot, double* tau, double* fs,
                              mjtNum* rates, mjtNum* report, double* power) {
  double rdot = rg ? rate(r, w_rel, s_dot) : 0.0;
  double sdot = elastic ? rate(sn, w_rel, s_dot) : 0.0;
  double ms = 0.0, fp = 0.0, md = 0.0;
  if (cone) {
    bending_stop(r->value, th->value, rdot, j, &ms, &fp, &md);
    add_q(tau, fs, r, ms + md);
    add_q(tau, fs, th, -ms * fp);
    *power += -md * rdot;
  }
  double es = 0.0, ed = 0.0;
  if (elastic) {
    es = spring(j->ebk, sn->value);
    ed = damper(j->ebc, sdot);
    add_q(tau, fs, sn, es + ed);
    *power += -ed * sdot;
  }
  double f = muscle(o, act, slot, rdot, rates, power);
  add_q(tau, fs, r, f);
  if (report) {
    const double mom[] = {ms + md, es + ed, f};
    const double val[] = {r->value, th->value, sn->value};
    const double rt[] = {rdot, rate(th, w_rel, s_dot), sdot};
    fill(report, block, mom, 3, val, 3, rt, 3);
  }
}

double occupant_evaluate(const mjModel* m, mjData* d, const Occupant* o, mjtNum* qfrc,
                         mjtNum* rates, mjtNum* report) {
  int nv = m->nv, nb = o->nbody, nj = o->n - 1;
  size_t w = (size_t)(nv > 0 ? nv : 1);
  double(*axes)[3][3] = (double(*)[3][3])o->axes;
  double* omega = o->omega;
  /* angular velocities: the rotation part of MuJoCo's com-based body velocities (J_rot qvel to
   * round-off), summed here only where sleeping can leave cvel stale */
  int sleep = mjENABLED(mjENBL_SLEEP);
  for (int k = 0; k < nb; k++) {
    if (sleep) {
      chain_omega(omega + 3 * k, d->cdof, d->qvel, o->chain + w * k, o->nchain[k]);
    } else {
      for (int r = 0; r < 3; r++) omega[3 * k + r] = d->cvel[6 * o->body[k] + r];
    }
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
    /* A law whose coefficients are all 0, or a stop surely not entered, adds exactly 0 (its
     * moments are 0): it is skipped, and so are the quantities (and their atan2) that only it
     * needs, unless the sensors report them. */
    /* A gradient is computed where something uses it (else left 0, and the rate 0): R's by the
     * bending stop and muscle, psi's by the twist stop, elastic twist and muscle. */
    Quantity r = {0}, th, psi = {0}, s;
    double yx[2], pyx[2];
    int rg = report || o->mus[2 * i].actuator >= 0;
    bending_deferred(rg ? &r : NULL, yx, a, b);
    int cone = stop_needed(j, yx, report);
    if (cone) {
      double hyx[2];
      heading_args(hyx, a, b, o->offset[i], o->length[i], o->offset[i + 1]);
      cone = cone_needed(j, &r, yx, hyx, report);
    }
    if (cone) heading(&th, a, b, o->offset[i], o->length[i], o->offset[i + 1]);
    if (cone && !rg) bending_deferred(&r, yx, a, b);
    rg = rg || cone;
    int elastic_twist = report || j->has_et;
    int tg = elastic_twist || o->mus[2 * i + 1].actuator >= 0;
    twist_deferred(tg ? &psi : NULL, pyx, a, b);
    int tstop = twist_stop_needed(j, &psi, pyx, elastic_twist, report);
    if (tstop && !tg) twist_deferred(&psi, pyx, a, b);
    tg = tg || tstop;
    int elastic = report || j->has_eb;
    if (elastic) elastic_bending(&s, a, b, o->w0 + 3 * i);
    /* an angle at its apex: the gradient of its rate just after it (quantities.h) */
    if (rg) apex_torso(&r, apex_side(yx[0], yx[1]), a[2], w_rel);
    if (elastic) apex_torso(&s, apex_side_of(s.value), a[2], w_rel);
    double rdot = rg ? rate(&r, w_rel, zero) : 0.0, psidot = tg ? rate(&psi, w_rel, zero) : 0.0;
    double sdot = elastic ? rate(&s, w_rel, zero) : 0.0;
    double tau[3] = {0.0, 0.0, 0.0};

    double ms = 0.0, fp = 0.0, md = 0.0;
    if (cone) {
      bending_stop(r.value, th.value, rdot, j, &ms, &fp, &md);
      for (int k = 0; k < 3; k++) tau[k] = ms * (r.g[k] - fp * th.g[k]) + md * r.g[k];
      power += -md * rdot;
    }

    double ts = 0.0, td = 0.0;
    if (tstop) {
      twist_stop(psi.value, psidot, j, &ts, &td);
      for (int k = 0; k < 3; k++) tau[k] = tau[k] + (ts + td) * psi.g[k];
      power += -td * psidot;
    }

    double es = 0.0, ed = 0.0;
    if (elastic) {
      es = spring(j->ebk, s.value);
      ed = damper(j->ebc, sdot);
      for (int k = 0; k < 3; k++) tau[k] = tau[k] + (es + ed) * s.g[k];
      power += -ed * sdot;
    }

    double ws = 0.0, wd = 0.0;
    if (elastic_twist) {
      ws = spring(j->etk, psi.value - o->psi0[i]);
      wd = damper(j->etc, psidot);
      for (int k = 0; k < 3; k++) tau[k] = tau[k] + (ws + wd) * psi.g[k];
      power += -wd * psidot;
    }

    double fb = muscle(o, act, 2 * i, rdot, rates, &power);
    double ft = muscle(o, act, 2 * i + 1, psidot, rates, &power);
    for (int k = 0; k < 3; k++) tau[k] = tau[k] + fb * r.g[k] + ft * psi.g[k];

    if (report) {
      const double mom[] = {ms + md, ts + td, es + ed, ws + wd, fb, ft};
      const double val[] = {r.value, th.value, psi.value, s.value};
      const double rt[] = {rdot, psidot, sdot};
      fill(report, i, mom, 6, val, 4, rt, 3);
    }

    if (qfrc) add_pair(qfrc, d->cdof, o->pair_dof + w * i, o->pair_sign + w * i, o->npair[i], tau);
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
    Quantity r = {0}, th, sn;
    double yx[2];
    int rg = report || o->mus[slot].actuator >= 0;  /* R's gradient: stop and muscle */
    nt_bending_deferred(rg ? &r : NULL, yx, s_vec);
    int cone = stop_needed(j, yx, report);
    if (cone) {
      double hyx[2];
      nt_heading_args(hyx, s_vec);
      cone = cone_needed(j, &r, yx, hyx, report);
    }
    if (cone) nt_heading(&th, s_vec);
    if (cone && !rg) nt_bending_deferred(&r, yx, s_vec);
    rg = rg || cone;
    int elastic = report || j->has_eb;
    if (elastic) nt_elastic(&sn, s_vec, o->s0);
    if (rg) apex_neck(&r, apex_side(yx[0], yx[1]), s_vec, s_dot);
    if (elastic) apex_neck(&sn, apex_side_of(sn.value), s_vec, s_dot);
    neck_bending_laws(o, j, act, slot, nj, &r, &th, &sn, rg, cone, elastic, w_rel, s_dot, tau,
                      fs, rates, report, &power);
  }

  /* N-H: R', Theta' of the neck seen from the head; elastic on S' */
  {
    const Block* j = o->blk + nj + 1;
    Quantity r = {0}, th, sn;
    double yx[2];
    int rg = report || o->mus[slot + 1].actuator >= 0;  /* R's gradient: stop and muscle */
    nh_bending_deferred(rg ? &r : NULL, yx, h, c1, s_vec);
    int cone = stop_needed(j, yx, report);
    if (cone) {
      double hyx[2];
      nh_heading_args(hyx, h, c1, s_vec);
      cone = cone_needed(j, &r, yx, hyx, report);
    }
    if (cone) nh_heading(&th, h, c1, s_vec);
    if (cone && !rg) nh_bending_deferred(&r, yx, h, c1, s_vec);
    rg = rg || cone;
    int elastic = report || j->has_eb;
    if (elastic) nh_elastic(&sn, h, c1, s_vec, o->c0);
    if (rg) {
      const double kh[3] = {-h[2][0], -h[2][1], -h[2][2]};  /* R' = acos(-k_h . l/l) */
      apex_head(&r, apex_side(yx[0], yx[1]), kh, c1, s_vec, w_rel, s_dot);
    }
    if (elastic) {
      double p[3];  /* S' = acos(p . l/l) */
      nh_elastic_axis(p, h, o->c0);
      apex_head(&sn, apex_side_of(sn.value), p, c1, s_vec, w_rel, s_dot);
    }
    neck_bending_laws(o, j, act, slot + 1, nj + 1, &r, &th, &sn, rg, cone, elastic, w_rel,
                      s_dot, tau, fs, rates, report, &power);
  }

  /* H-T: head twist relative to the chest */
  {
    const Block* j = o->blk + nj + 2;
    Quantity psi;
    double pyx[2];
    head_twist_deferred(&psi, pyx, h, c1);
    int elastic_twist = report || j->has_et;
    int tstop = twist_stop_needed(j, &psi, pyx, elastic_twist, report);
    double psidot = rate(&psi, w_rel, s_dot);
    double ts = 0.0, td = 0.0;
    if (tstop) {
      twist_stop(psi.value, psidot, j, &ts, &td);
      add_q(tau, fs, &psi, ts + td);
      power += -td * psidot;
    }
    double ws = 0.0, wd = 0.0;
    if (elastic_twist) {
      ws = spring(j->etk, psi.value - o->psih0);
      wd = damper(j->etc, psidot);
      add_q(tau, fs, &psi, ws + wd);
      power += -wd * psidot;
    }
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
    add_pair(qfrc, d->cdof, o->pair_dof + w * nj, o->pair_sign + w * nj, o->npair[nj], tau);
    for (int k = 0; k < 3; k++) qfrc[o->slide_dof + k] += fs[k];
  }
  return power;
}
