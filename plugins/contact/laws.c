/* vom.contact: the ellipsoid-plane contact law, one function per equation (laws.h); mirrors
 * vom_mj/laws/contact.py. SI throughout.
 */

#include "laws.h"

#include <math.h>

void contact_support_point(const double center[3], const double rot[9], const double axes[3],
                           const double n[3], double x[3]) {
  double w[3], aw[3];
  for (int i = 0; i < 3; i++) {  /* w = E' n, aw = A^2 w */
    w[i] = rot[i] * n[0] + rot[3 + i] * n[1] + rot[6 + i] * n[2];
    aw[i] = axes[i] * axes[i] * w[i];
  }
  double norm = sqrt(w[0] * aw[0] + w[1] * aw[1] + w[2] * aw[2]);
  for (int i = 0; i < 3; i++) {
    double mw = rot[3 * i] * aw[0] + rot[3 * i + 1] * aw[1] + rot[3 * i + 2] * aw[2];
    x[i] = center[i] - mw / norm;
  }
}

double contact_loading_force(const double k[3], double delta) {
  return delta * (k[0] + delta * (k[1] + delta * k[2]));
}

double contact_loading_potential(const double k[3], double delta) {
  return delta * delta * (k[0] / 2 + delta * (k[1] / 3 + delta * k[2] / 4));
}

double contact_elastic_force(const double k[3], double s, double q, double delta, double dmax) {
  double dm = dmax > delta ? dmax : delta;
  if (s == 0.0 || delta >= dm) return contact_loading_force(k, delta);
  double dp = s * dm;
  if (delta <= dp) return 0.0;
  return contact_loading_force(k, dm) * pow((delta - dp) / (dm - dp), q);
}

double contact_unloading_energy(const double k[3], double s, double q, double delta, double dm) {
  double dp = s * dm;
  if (delta <= dp || dm <= 0.0) return 0.0;
  return contact_loading_force(k, dm) * (dm - dp) / (q + 1) * pow((delta - dp) / (dm - dp), q + 1);
}

double contact_elastic_energy(const double k[3], double s, double q, double delta, double dmax) {
  if (s == 0.0) return contact_loading_potential(k, delta);
  if (delta <= dmax) return contact_unloading_energy(k, s, q, delta, dmax);
  return contact_unloading_energy(k, s, q, dmax, dmax) + contact_loading_potential(k, delta) -
         contact_loading_potential(k, dmax);
}

double contact_hysteresis_loss(const double k[3], double s, double q, double dmax, double delta) {
  if (s == 0.0 || delta <= dmax) return 0.0;
  return contact_elastic_energy(k, s, q, delta, dmax) -
         contact_unloading_energy(k, s, q, delta, delta);
}

double contact_normal_force(double elastic, double c, double rate, double delta, double ramp) {
  double scale = (ramp > 0.0 && delta < ramp) ? delta / ramp : 1.0;
  double f = elastic + c * scale * rate;
  return f > 0.0 ? f : 0.0;
}

void contact_friction_force(double mu, double fn, const double slip[3], double v0,
                            double out[3]) {
  double scale = -mu * fn / sqrt(slip[0] * slip[0] + slip[1] * slip[1] + slip[2] * slip[2] +
                                 v0 * v0);
  for (int i = 0; i < 3; i++) out[i] = scale * slip[i];
}
