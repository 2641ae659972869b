/* vom.contact: the plugin instance's state (its pairs, the bound dissipation actuator and
 * sensors, the per-mjData cache) and its registration. See contact.c.
 */

#ifndef VOM_CONTACT_CONTACT_H_
#define VOM_CONTACT_CONTACT_H_

#include <mujoco/mujoco.h>

#define VOM_CONTACT_NAME "vom.contact"

/* SENSORS: one plugin sensor per pair, named contact_<pair name>, bound to the instance:
 *   depth (m), normal force (N), friction force magnitude (N), stored elastic energy (J) */
#define CONTACT_SENSOR_DIM 4

/* one ellipsoid-plane pair (each vector in its body's frame; see vom_mj/laws/contact.py) */
typedef struct {
  int ebody, pbody;          /* ellipsoid body, plane body (0: world) */
  double center[3];          /* ellipsoid centre */
  double rot[9];             /* ellipsoid axes (row-major rotation from its quat) */
  double axes[3];            /* semi-axes */
  double point[3];           /* a point of the plane */
  double n[3], u[3], v[3];   /* unit outward normal, in-plane axes (v = n x u) */
  double extent[2];          /* half extents along u, v (INFINITY: unbounded) */
  double k[3], c, mu, v0;    /* loading k1 k2 k3, damping, friction, slip velocity */
  double s, q;               /* set fraction (0: no hysteresis), unloading exponent */
  double ramp;               /* damping ramp depth (0: full damping from first touch) */
  int sensor_adr;            /* sensordata address of its sensor, -1: none */
} Pair;

typedef struct {
  int npair;
  Pair* pair;
  int hysteresis;            /* any pair with s > 0: advance updates dmax in plugin_state */
  int diss_actuator, diss_adr;
  int nsensor;
  mjtNum* jac;               /* 2 x 3 x nv: the two bodies' point Jacobians */
  /* cache: the passive pass evaluates once; act_dot and the sensors reuse it when qpos, qvel,
   * act and plugin_state are unchanged */
  int cache_valid, nsnap;
  mjtNum* snap;
  mjtNum power;              /* dissipated power, W */
  mjtNum* report;            /* CONTACT_SENSOR_DIM per pair */
} Contact;

/* Register vom.contact with MuJoCo (register.c calls it when the library is loaded). */
void vom_contact_register(void);

#endif  /* VOM_CONTACT_CONTACT_H_ */
