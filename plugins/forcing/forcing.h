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
  /* the solve (solve.c) */
  int top;                 /* every ancestor of a forced dof is forced: the reduced solve */
  unsigned char* forced;   /* nv: 1 on the forced dofs */
  mjtNum* f0;         /* nv: every other smooth force */
  mjtNum* a;          /* k: the prescribed accelerations at this evaluation */
  mjtNum* rhs;        /* (k + 1) x nv: unit vectors on F (set at init), then f0 */
  mjtNum* sol;        /* max(k + 1, 3) x nv: D^-1/2 L^-T rhs (M = L' D L); the reduced
                       * solve's work */
  mjtNum* sqrtinvd;   /* nv: D^-1/2 */
  double* rate;       /* per coordinate: knots per second, (count - 1) / (t_last - t_first), the
                       * first guess of vom_forcing_search (0 for a one-row table) */
  mjtNum* A;          /* k x k */
  mjtNum* b;          /* k */
  /* one warning per mjData for each kind of trouble */
  int warned_initial, warned_range, warned_constraint;
} Forcing;

/* The first knot of coordinate j's table whose time is >= x (numpy searchsorted, side left):
 * 0..count[j]. Exact for any table; O(1) for evenly spaced knots (what vom_mj/model/plugin.py
 * writes), whose index is guessed from the spacing and checked, else bisection. Changes nothing,
 * so the stepper (plugins/stepper/) calls it on a const instance. */
int vom_forcing_search(const Forcing* f, int j, double x);

/* Register vom.forcing with MuJoCo (register.c calls it when the library is loaded). */
void vom_forcing_register(void);

#endif  /* VOM_FORCING_FORCING_H_ */
