/* vom.forcing: the plugin instance's state (its prescription tables, the bound actuators, the
 * solve's work arrays, the per-mjData warnings) and its registration. See forcing.c.
 */

#ifndef VOM_FORCING_FORCING_H_
#define VOM_FORCING_FORCING_H_

#include <mujoco/mujoco.h>

#define VOM_FORCING_NAME "vom.forcing"

#define FORCING_REVISION_MAX 64  /* config 'revision': at most 63 characters */

typedef struct {
  char revision[FORCING_REVISION_MAX];  /* config 'revision' read (reset re-reads a new one) */
  int k;              /* forced coordinates */
  int* actuator;      /* actuator ids, ascending (k) */
  int* outadr;        /* their actuator_force addresses (k) */
  int* dof;           /* forced dof (k) */
  int* qposadr;       /* forced qpos address (k) */
  int* first;         /* first table row (k) */
  int* count;         /* table rows (k) */
  double* t;          /* tables, concatenated */
  double* q;
  double* qd;
  double* qa;
  double* offset;     /* qpos = q + offset (k) */
  double tol;
  int* other;         /* actuators not bound to this instance */
  int nother;
  mjtNum* rhs;        /* (k + 1) x nv: unit vectors on F, then f0 */
  mjtNum* sol;        /* (k + 1) x nv: D^-1/2 L^-T rhs (M = L' D L) */
  mjtNum* sqrtinvd;   /* nv: D^-1/2 */
  int* cursor;        /* per coordinate: the last lookup's first knot >= t */
  mjtNum* A;          /* k x k */
  mjtNum* b;          /* k */
  /* one warning per mjData for each kind of trouble */
  int warned_initial, warned_range, warned_constraint;
} Forcing;

/* Register vom.forcing with MuJoCo (register.c calls it when the library is loaded). */
void vom_forcing_register(void);

#endif  /* VOM_FORCING_FORCING_H_ */
