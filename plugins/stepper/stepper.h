/* Error-controlled RK4 on MuJoCo's own machinery: an embedded Runge-Kutta 4(3) pair with the
 * FSAL stage, step control, rejected steps retried. Not a plugin: a plain exported C function
 * that vom_mj/sim/adaptive.py calls through ctypes (and any C program linked with the same
 * MuJoCo release may call) with the mjModel and mjData of a model whose plugins are loaded.
 * See stepper.c for the method and the error norm.
 */

#ifndef VOM_STEPPER_STEPPER_H_
#define VOM_STEPPER_STEPPER_H_

#include <mujoco/mujoco.h>

#if defined(__GNUC__)
#define VOM_EXPORT __attribute__((visibility("default")))
#else
#define VOM_EXPORT
#endif

/* The embedded pairs (VomStepper.method), both FSAL: classic RK4 with a third-order estimate
 * (4 evaluations a step) and Dormand-Prince 5(4) (6 a step). */
#define VOM_METHOD_RK43 0
#define VOM_METHOD_DP54 1

/* Status of a call (VomStepper.status). */
#define VOM_STEP_DONE 0       /* d->time reached t_end */
#define VOM_STEP_FULL 1       /* the caller's arrays are full: call again with fresh ones */
#define VOM_STEP_TOO_SMALL 2  /* the step needed fell below h_min (fail_time, err_last) */
#define VOM_STEP_NONFINITE 3  /* a non-finite state or derivative at h_min (fail_time) */
#define VOM_STEP_RUNAWAY 4    /* an accepted velocity above vmax (fail_time) */
#define VOM_STEP_BADARGS 5    /* bad options (a non-positive tolerance, h_min > h_max, ...) */

/* Options in, progress and outcome out. Times in s; the tolerance is dimensionless: a step is
 * accepted when every component's local error estimate is at most tol * (1 + |value|) in SI
 * (m, rad; m/s, rad/s; the act states' N, N m, J). Layout mirrored by vom_mj/sim/adaptive.py. */
typedef struct {
  /* in */
  double t_end;         /* integrate until d->time == t_end (the last step is shortened) */
  double tol;           /* > 0 */
  double h_min, h_max;  /* 0 < h_min <= h_max */
  double safety;        /* step-size safety factor, e.g. 0.9 */
  double grow, shrink;  /* largest factor up (> 1) and down (< 1) per step, e.g. 5 and 0.2 */
  double vmax;          /* runaway: an accepted |qvel| above this stops the run */
  int capacity;         /* rows the caller's arrays hold */
  int fixed;            /* 1: fixed steps of h (no estimate, no control): the same stages */
  int force_reject;     /* tests: reject this accepted-step number once (-1: never) */
  int norm;             /* 0: largest component ratio; 1: root mean square of the ratios */
  int method;           /* VOM_METHOD_* */
  int pi;               /* 1: PI step control (Hairer's DOPRI5), 0: the error ratio alone */
  /* in and out */
  double h;             /* the step to try next (s); on return the step to try after */
  /* out */
  int rows;             /* rows written this call */
  int rejected;         /* steps rejected this call */
  int status;           /* VOM_STEP_* */
  int err_index;        /* the component with the largest error ratio in the last try: dofs
                         * 0..nv-1 positions, nv..2nv-1 velocities, then the act states */
  double fail_time;     /* the time of a failure (s) */
  double err_last;      /* the last error ratio (estimate / allowed) */
  double err_prev;      /* in and out: the last accepted step's ratio (PI control; 0: start) */
} VomStepper;

/* Integrate from the state in d (time, qpos, qvel, act; plugin_state restored on every
 * rejected step) until s->t_end, the arrays are full or a failure. Row r of the caller's arrays
 * gets the r-th accepted step's end: time (capacity), qpos (capacity x nq), qvel and qacc
 * (capacity x nv), act and act_dot (capacity x na), the step taken h (capacity) and the number
 * of rejected tries before it (capacity). qacc and act_dot are the derivatives at the row's
 * state (the FSAL stage), for Hermite resampling. sensordata (capacity x nsensordata, or NULL:
 * none) gets the model's sensors at each accepted step, so peaks can be read from every step.
 * On return d holds the last accepted state with its forward dynamics computed (sensors
 * skipped). Returns s->status. */
VOM_EXPORT int vom_step_adaptive(const mjModel* m, mjData* d, VomStepper* s, double* time,
                                 double* qpos, double* qvel, double* act, double* qacc,
                                 double* act_dot, double* hist_h, int* hist_rejected,
                                 double* sensordata);

/* The pair's tableau: c (stages), a (stages x stages, row-major), e = b - bh (stages);
 * returns the number of stages (arrays of at least 7 and 49). For tests. */
VOM_EXPORT int vom_stepper_tableau(int method, double* c, double* a, double* e);

/* sizeof(VomStepper), so the Python side can check its mirror of the layout. */
VOM_EXPORT int vom_stepper_size(void);

#endif  /* VOM_STEPPER_STEPPER_H_ */
