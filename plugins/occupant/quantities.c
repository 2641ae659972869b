/* Joint quantities of the occupant model with their gradients (SPEC §4; the Python mirror is
 * vom_mj/laws/kinematics.py, keep the two in step).
 *
 * Each quantity is a scalar of the body axes (and, for the neck, of the neck vector s) with its
 * gradient g with respect to the relative angular velocity w_rel (w_a - w_b) and gs with
 * respect to the neck vector's rate: its rate is g . w_rel + gs . s_dot (rate). Body axes are
 * Bowman's (rows i forward, j right, k down along the body) in MuJoCo world components.
 */

#include "quantities.h"

#include <math.h>

#define TINY 1e-14  /* below this a direction is undefined: gradient 0 */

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

double rate(const Quantity* q, const double* w_rel, const double* sdot) {
  return dot3(q->g, w_rel) + dot3(q->gs, sdot);
}

/* bowman_axes: rows i, j, k = columns 0, -1, -2 of xmat */
void bowman_axes(double ax[3][3], const mjtNum* xmat) {
  for (int r = 0; r < 3; r++) {
    ax[0][r] = xmat[3 * r + 0];
    ax[1][r] = -xmat[3 * r + 1];
    ax[2][r] = -xmat[3 * r + 2];
  }
}

/* the angle between p and v: its gradient, and the arguments of its atan2 in yx */
static void angle_between_deferred(Quantity* q, double yx[2], const double* p, const double* v) {
  double cr[3];
  cross3(cr, p, v);
  double s = sqrt(dot3(cr, cr));
  yx[0] = s;
  yx[1] = dot3(p, v);
  if (!q) return;
  if (s > TINY) {
    for (int k = 0; k < 3; k++) q->g[k] = -cr[k] / s;
  } else {
    zero3(q->g);
  }
  zero3(q->gs);
}

static void angle_between(Quantity* q, const double* p, const double* v) {
  double yx[2];
  angle_between_deferred(q, yx, p, v);
  q->value = atan2(yx[0], yx[1]);
}

static void atan2_grad(double* r, double n, double d, const double* gn, const double* gd) {
  double den = n * n + d * d;
  if (den < TINY * TINY) {
    zero3(r);
    return;
  }
  for (int k = 0; k < 3; k++) r[k] = (d * gn[k] - n * gd[k]) / den;
}

void neutral_matrix(double* n, double psi, double theta, double phi) {
  double cps = cos(psi), sps = sin(psi), cth = cos(theta), sth = sin(theta);
  double cph = cos(phi), sph = sin(phi);
  n[0] = cps * cth;
  n[1] = sps * cth;
  n[2] = -sth;
  n[3] = cps * sth * sph - sps * cph;
  n[4] = sps * sth * sph + cps * cph;
  n[5] = cth * sph;
  n[6] = cps * sth * cph + sps * sph;
  n[7] = sps * sth * cph - cps * sph;
  n[8] = cth * cph;
}

void neutral_axes(double out[3][3], const double* n, const double a[3][3]) {
  for (int r = 0; r < 3; r++) {
    for (int c = 0; c < 3; c++) {
      out[r][c] = n[3 * r] * a[0][c] + n[3 * r + 1] * a[1][c] + n[3 * r + 2] * a[2][c];
    }
  }
}

void bending_deferred(Quantity* q, double yx[2], const double a[3][3], const double b[3][3]) {
  angle_between_deferred(q, yx, a[2], b[2]);
}

void bending(Quantity* q, const double a[3][3], const double b[3][3]) {
  double yx[2];
  bending_deferred(q, yx, a, b);
  q->value = atan2(yx[0], yx[1]);
}

void heading_args(double yx[2], const double a[3][3], const double b[3][3], double ta,
                  double la, double tb) {
  double u[3];
  for (int k = 0; k < 3; k++) u[k] = ta * a[0][k] - 0.5 * la * a[2][k];
  yx[0] = dot3(u, b[1]);
  yx[1] = -tb + dot3(u, b[0]);
}

void heading(Quantity* q, const double a[3][3], const double b[3][3], double ta, double la,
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

void twist_deferred(Quantity* q, double yx[2], const double a[3][3], const double b[3][3]) {
  double nn = dot3(b[0], a[1]);
  double dd = dot3(b[0], a[0]);
  yx[0] = nn;
  yx[1] = dd;
  if (!q) return;
  double c1[3], c0[3];
  cross3(c1, a[1], b[0]);
  cross3(c0, a[0], b[0]);
  atan2_grad(q->g, nn, dd, c1, c0);
  zero3(q->gs);
}

void twist(Quantity* q, const double a[3][3], const double b[3][3]) {
  double yx[2];
  twist_deferred(q, yx, a, b);
  q->value = atan2(yx[0], yx[1]);
}

void elastic_bending(Quantity* q, const double a[3][3], const double b[3][3],
                            const double* w0) {
  double v[3];
  rows_t_vec(v, b, w0);
  angle_between(q, a[2], v);
}

void neck_length(Quantity* q, const double* s) {
  double length = norm3(s);
  q->value = length;
  zero3(q->g);
  for (int k = 0; k < 3; k++) q->gs[k] = s[k] / length;
}

void nt_bending(Quantity* q, const double* s) {
  double yx[2];
  nt_bending_deferred(q, yx, s);
  q->value = atan2(yx[0], yx[1]);
}

void nt_bending_deferred(Quantity* q, double yx[2], const double* s) {
  double x = s[0], y = s[1], z = s[2];
  double rho = hypot(x, y);
  yx[0] = rho;
  yx[1] = -z;
  if (!q) return;
  double l2 = dot3(s, s);
  zero3(q->g);
  if (rho > TINY) {
    q->gs[0] = (-z * x / rho) / l2;
    q->gs[1] = (-z * y / rho) / l2;
    q->gs[2] = rho / l2;
  } else {
    zero3(q->gs);
  }
}

void nt_heading(Quantity* q, const double* s) {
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

void nt_elastic(Quantity* q, const double* s, const double* s0) {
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

static void acos_of(Quantity* q, double yx[2], double cosv, const double* g, const double* gs,
                    double sin_v) {
  yx[0] = sin_v;
  yx[1] = cosv;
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

/* acos(p . l/l) for p fixed in the head (nh_bending with p = -k_h, nh_elastic with p = h^T c0),
 * its value deferred: the arguments of its atan2 in yx */
static void head_angle_deferred(Quantity* q, double yx[2], const double* p,
                                const double c1[3][3], const double* s) {
  /* cos = p . L / l with its gradients (p x L / l, ...), sin = |p x L| / l: one L = c1^T s */
  double g[3], gs[3], cr[3];
  double length = norm3(s);
  double cosv = head_dot_neck(cr, gs, p, c1, s) / length;
  if (!q) {
    yx[0] = norm3(cr) / length;
    yx[1] = cosv;
    return;
  }
  for (int k = 0; k < 3; k++) {
    g[k] = cr[k] / length;
    gs[k] = gs[k] / length - cosv * s[k] / (length * length);
  }
  double sin_v = norm3(cr) / length;
  acos_of(q, yx, cosv, g, gs, sin_v);
}

static void head_angle(Quantity* q, const double* p, const double c1[3][3], const double* s) {
  double yx[2];
  head_angle_deferred(q, yx, p, c1, s);
  q->value = atan2(yx[0], yx[1]);
}

void nh_bending_deferred(Quantity* q, double yx[2], const double h[3][3], const double c1[3][3],
                         const double* s) {
  double p[3];
  scale3(p, h[2], -1.0);
  head_angle_deferred(q, yx, p, c1, s);
}

void nh_bending(Quantity* q, const double h[3][3], const double c1[3][3], const double* s) {
  double yx[2];
  nh_bending_deferred(q, yx, h, c1, s);
  q->value = atan2(yx[0], yx[1]);
}

void nt_heading_args(double yx[2], const double* s) {
  yx[0] = s[1];
  yx[1] = s[0];
}

void nh_heading_args(double yx[2], const double h[3][3], const double c1[3][3], const double* s) {
  double vec[3];
  rows_t_vec(vec, c1, s);
  yx[0] = -dot3(h[1], vec);
  yx[1] = -dot3(h[0], vec);
}

void nh_heading(Quantity* q, const double h[3][3], const double c1[3][3], const double* s) {
  double pj[3], pi[3], gn[3], gsn[3], gd[3], gsd[3];
  scale3(pj, h[1], -1.0);
  scale3(pi, h[0], -1.0);
  double nn = head_dot_neck(gn, gsn, pj, c1, s);
  double dd = head_dot_neck(gd, gsd, pi, c1, s);
  q->value = atan2(nn, dd);
  atan2_grad(q->g, nn, dd, gn, gd);
  atan2_grad(q->gs, nn, dd, gsn, gsd);
}

void nh_elastic_axis(double* p, const double h[3][3], const double* c0) {
  rows_t_vec(p, h, c0);
}

void nh_elastic(Quantity* q, const double h[3][3], const double c1[3][3], const double* s,
                       const double* c0) {
  double v[3];
  nh_elastic_axis(v, h, c0);
  head_angle(q, v, c1, s);
}

/* psi^h is the torso twist of the pair (chest, head); its gradient is w.r.t. w_chest - w_head,
   so negated for w_head - w_chest. */
void head_twist_deferred(Quantity* q, double yx[2], const double h[3][3],
                         const double c1[3][3]) {
  twist_deferred(q, yx, c1, h);
  if (!q) return;
  for (int i = 0; i < 3; i++) q->g[i] = -q->g[i];
}

void head_twist(Quantity* q, const double h[3][3], const double c1[3][3]) {
  double yx[2];
  head_twist_deferred(q, yx, h, c1);
  q->value = atan2(yx[0], yx[1]);
}

/* ------------------------------------------------------------------------------------------ */
/* the apex of a bending angle (kinematics.py: apex_torso, apex_neck, apex_head)
 *
 * A bending angle at 0 (or pi) has no gradient and the functions above leave g = gs = 0 there
 * (or, a float32 state's rounding off it, a gradient along the noise);
 * its rate just after the apex is |v|, v the relative velocity of its two unit vectors. A law
 * on that rate (a Maxwell muscle, an elastic damper) leaving the apex in motion would see a
 * jump at the first RK4 stage and the run converge to first order only, so an angle at its
 * apex takes the gradient of its one-sided rate (0 still at rest). */

#define APEX_ANGLE 1e-6   /* rad: this close to 0 or pi is the apex (kinematics.APEX_ANGLE) */
#define APEX_RATE 1e-300  /* a relative velocity below this is rest */

double apex_side(double y, double x) {
  if (y * y > APEX_ANGLE * APEX_ANGLE * (x * x + y * y)) return 0.0;
  return x > 0.0 ? 1.0 : -1.0;
}

double apex_side_of(double value) {
  if (value <= APEX_ANGLE) return 1.0;
  if (value >= 3.141592653589793 - APEX_ANGLE) return -1.0;
  return 0.0;
}

/* r = x less its component along the unit vector u */
static void across(double* r, const double* u, const double* x) {
  double along = dot3(u, x);
  for (int k = 0; k < 3; k++) r[k] = x[k] - u[k] * along;
}

void apex_torso(Quantity* q, double sign, const double* p, const double* w_rel) {
  if (sign == 0.0) return;
  double v[3];
  cross3(v, w_rel, p);
  double n = norm3(v);
  if (n < APEX_RATE) return;
  scale3(v, v, 1.0 / n);
  cross3(q->g, p, v);
  scale3(q->g, q->g, sign);
}

void apex_neck(Quantity* q, double sign, const double* s, const double* s_dot) {
  if (sign == 0.0) return;
  double length = norm3(s), u[3], v[3];
  scale3(u, s, 1.0 / length);
  across(v, u, s_dot);
  double n = norm3(v);
  if (n < APEX_RATE) return;
  scale3(q->gs, v, sign / (n * length));
}

void apex_head(Quantity* q, double sign, const double* p, const double c1[3][3],
               const double* s, const double* w_rel, const double* s_dot) {
  if (sign == 0.0) return;
  double length = norm3(s), u[3], perp[3], moved[3], v[3];
  scale3(u, s, 1.0 / length);
  across(perp, u, s_dot);
  rows_t_vec(moved, c1, perp);
  cross3(v, w_rel, p);
  for (int k = 0; k < 3; k++) v[k] -= moved[k] / length;
  double n = norm3(v);
  if (n < APEX_RATE) return;
  scale3(v, v, 1.0 / n);
  cross3(q->g, p, v);
  scale3(q->g, q->g, sign);
  double ce[3];
  rows_vec(ce, c1, v);
  across(q->gs, u, ce);
  scale3(q->gs, q->gs, -sign / length);
}
