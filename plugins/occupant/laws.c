/* The joint moment laws of the occupant model (SPEC §4; the Python mirror is
 * vom_mj/laws/elements.py, keep the two in step): the polynomial spring and damper, the bending
 * stop cone f(Theta) with f'(Theta) and the damping ramp, the twist stop, and the Maxwell muscle
 * element's force rate with the neck's pull-only rule. Scalars in, moments out: where they act
 * on the occupant is evaluate.c's business.
 */

#include "laws.h"

#include <math.h>

#define HALF_PI (3.14159265358979323846 / 2)


static double sgn1(double x) {
  return copysign(1.0, x);
}

/* The cubic term's pow only where its coefficient is nonzero (a 0 coefficient gives +0 either
 * way): pow was a tenth of the plugin's time, and the laws are mostly linear. */
static double cubic(double k, double a) {
  return k != 0.0 ? k * pow(a, 3) : 0.0;
}

double spring(const double* k, double x) {
  double ax = fabs(x);
  return -(k[0] * ax + k[1] * ax * ax + cubic(k[2], ax)) * sgn1(x);
}

double damper(const double* c, double xdot) {
  double a = fabs(xdot);
  return -(c[0] * a + c[1] * a * a + cubic(c[2], a)) * sgn1(xdot);
}

/* the cone's radius f(theta); *fp_args gets what f'(theta) needs (see cone_slope) */
static double cone(double theta, double front, double back, double side, double fp_args[4]) {
  double ax = fabs(theta) <= HALF_PI ? front : back;
  fp_args[0] = 0.0;  /* den: 0 gives f' = 0 */
  if (ax == 0.0 && side == 0.0) return 0.0;
  double s = sin(theta), c = cos(theta);
  double den = (ax * s) * (ax * s) + (side * c) * (side * c);
  if (den == 0.0) return 0.0;
  fp_args[0] = den;
  fp_args[1] = ax;
  fp_args[2] = s;
  fp_args[3] = c;
  return side * ax / sqrt(den);
}

/* f'(theta), only where the stop is entered (its pow is not needed elsewhere) */
static double cone_slope(double side, const double fp_args[4]) {
  double den = fp_args[0], ax = fp_args[1], s = fp_args[2], c = fp_args[3];
  if (den == 0.0) return 0.0;
  return -side * ax * (ax * ax - side * side) * s * c / pow(den, 1.5);
}

/* The cone's radius f = side ax / sqrt((ax sin)^2 + (side cos)^2) lies between min(ax, side) and
 * max(ax, side) but for round-off (~1e-16 relative); the angles used are 1e-9 smaller, so
 * R < it means R - f < 0 for every Theta (and |psi| < it, |psi| - twist < 0), with a margin that
 * no rounding of y, x or of the products below reaches. Only for angles in (0, pi/2), the
 * stops' range; else no test. */
static void inner(double angle, double* s, double* c) {
  if (angle > 0.0 && angle < HALF_PI) {
    angle *= 1.0 - 1e-9;
    *s = sin(angle);
    *c = cos(angle);
  } else {
    *s = 0.0;
    *c = 1.0;
  }
}

static int nonzero(const double* k) {
  return k[0] != 0.0 || k[1] != 0.0 || k[2] != 0.0;
}

void block_derive(Block* j) {
  inner(fmin(fmin(j->front, j->back), j->side), &j->inner_sin, &j->inner_cos);
  inner(j->twist, &j->twist_sin, &j->twist_cos);
  j->has_sb = nonzero(j->sbk) || nonzero(j->sbc);
  j->has_st = nonzero(j->stk) || nonzero(j->stc);
  j->has_eb = nonzero(j->ebk) || nonzero(j->ebc);
  j->has_et = nonzero(j->etk) || nonzero(j->etc);
}

/* atan2(y, x) < lo for y >= 0 and 0 < lo < pi/2: (x, y) turns less than (cos lo, sin lo) */
int inside_cone(const Block* j, double y, double x) {
  return j->inner_sin > 0.0 && j->inner_cos * y < j->inner_sin * x;
}

/* R < f(Theta) for Theta = atan2(y, x), from sin and cos of Theta as y, x over their norm
 * (within a few ulps of sin and cos of the atan2), by a margin of 1e-9 relative that those
 * ulps (amplified at most by the cone's shape) do not reach; not near |Theta| = pi/2, where the
 * cone switches between front and back */
int inside_cone_at(const Block* j, double r, double y, double x) {
  double rho = sqrt(y * y + x * x);
  if (!(rho > 0.0)) return 0;
  double s = y / rho, c = x / rho;
  if (!(fabs(c) > 1e-6)) return 0;
  double ax = c > 0.0 ? j->front : j->back, side = j->side;
  if (!(ax > 0.0 && side > 0.0)) return 0;
  double den = (ax * s) * (ax * s) + (side * c) * (side * c);
  return r < side * ax / sqrt(den) * (1.0 - 1e-9);
}

/* |atan2(y, x)| < lo for 0 < lo < pi/2 (x > 0 follows) */
int inside_twist(const Block* j, double y, double x) {
  return j->twist_sin > 0.0 && j->twist_cos * fabs(y) < j->twist_sin * x;
}

static double ramp(double delta, double length) {
  if (length <= 0.0) return 1.0;
  return fmin(1.0, delta / length);
}

/* bending stop: spring moment, f', damper moment (all 0 inside the cone) */
void bending_stop(double r, double theta, double rdot, const Block* j, double* ms,
                  double* fp, double* md) {
  double fp_args[4];
  double f = cone(theta, j->front, j->back, j->side, fp_args);
  double delta = r - f;
  if (delta <= 0.0) {
    *ms = *fp = *md = 0.0;
    return;
  }
  *fp = cone_slope(j->side, fp_args);
  *ms = spring(j->sbk, delta);
  *md = ramp(delta, j->ramp) * damper(j->sbc, rdot);
}

void twist_stop(double psi, double psidot, const Block* j, double* ms, double* md) {
  double delta = fabs(psi) - j->twist;
  if (delta <= 0.0) {
    *ms = *md = 0.0;
    return;
  }
  *ms = spring(j->stk, delta) * sgn1(psi);
  *md = ramp(delta, j->ramp) * damper(j->stc, psidot);
}

double maxwell_rate(double force, double k, double c, double xdot) {
  return -(k / c) * force - k * xdot;
}

double pull_only_rate(double force, double r) {
  if (force >= 0.0 && r > 0.0) return 0.0;
  return r;
}
