/* vom.contact: the ellipsoid-plane contact law as pure functions, one per equation (SI), a
 * line-by-line mirror of vom_mj/laws/contact.py (support_point .. friction_force). See contact.c.
 */

#ifndef VOM_CONTACT_LAWS_H_
#define VOM_CONTACT_LAWS_H_

/* x = c - M n / sqrt(n' M n), M = E A^2 E' (E row-major, world; A = diag(axes)) */
void contact_support_point(const double center[3], const double rot[9], const double axes[3],
                           const double n[3], double x[3]);

/* f(delta) = k1 delta + k2 delta^2 + k3 delta^3 (N) */
double contact_loading_force(const double k[3], double delta);

/* V(delta) = k1 delta^2/2 + k2 delta^3/3 + k3 delta^4/4 (J) */
double contact_loading_potential(const double k[3], double delta);

/* F_el: f(delta) on loading (delta >= dm = max(dmax, delta)) or without hysteresis (s = 0), else
 * f(dm) ((delta - dp)/(dm - dp))^q above dp = s dm, 0 below */
double contact_elastic_force(const double k[3], double s, double q, double delta, double dmax);

/* the integral of f_u from dp = s dm to delta <= dm (J; 0 below dp) */
double contact_unloading_energy(const double k[3], double s, double q, double delta, double dm);

/* E_el with dmax held: V(delta) (s = 0); the unloading integral below dmax; above it
 * E_u(dmax; dmax) + V(delta) - V(dmax), so that dE_el/d delta = F_el everywhere (J) */
double contact_elastic_energy(const double k[3], double s, double q, double delta, double dmax);

/* energy dissipated when the held dmax rises to delta: E_el(delta; dmax) - E_el(delta; delta)
 * (J; 0 unless s > 0 and delta > dmax) */
double contact_hysteresis_loss(const double k[3], double s, double q, double dmax, double delta);

/* F_n = max(0, F_el + c min(1, delta / ramp) delta_dot) (ramp 0: full damping at once; a ramp
 * makes the force continuous at first touch, so RK4 keeps its order through contact onsets) */
double contact_normal_force(double elastic, double c, double rate, double delta, double ramp);

/* F_t = -mu F_n v_t / sqrt(|v_t|^2 + v0^2) (on the ellipsoid) */
void contact_friction_force(double mu, double fn, const double slip[3], double v0,
                            double out[3]);

#endif  /* VOM_CONTACT_LAWS_H_ */
