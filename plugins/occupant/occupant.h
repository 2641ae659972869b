/* vom.occupant: the plugin instance's state (its parsed config, the bound actuators and
 * sensors, the per-mjData caches) and its registration. See occupant.c.
 */

#ifndef VOM_OCCUPANT_OCCUPANT_H_
#define VOM_OCCUPANT_OCCUPANT_H_

#include <mujoco/mujoco.h>

#include "laws.h"

#define VOM_OCCUPANT_NAME "vom.occupant"

/* ------------------------------------------------------------------------------------------ */
/* SENSORS: per-joint reports. Joints (report blocks) are joint1..joint<n-1>, nt, nh, ht, length.
 * A moments_<joint> sensor holds that joint's moments (N m; N for the length) in this order
 * (the keys of JointState.moments; a muscle whose element is inactive reads 0, where the
 * reference has no key):
 *   torso joint  stop twist_stop elastic elastic_twist muscle muscle_twist      (6)
 *   nt, nh       stop elastic muscle                                            (3)
 *   ht           twist_stop elastic_twist muscle                                (3)
 *   length       kelvin muscle                                                  (2)
 * A quantities_<joint> sensor holds JointState.values then JointState.rates (rad, m; /s):
 *   torso joint  R Theta psi S, R_dot psi_dot S_dot                             (7)
 *   nt, nh       R Theta S, R_dot Theta_dot S_dot                               (6)
 *   ht           psi, psi_dot                                                   (2)
 *   length       l, l_dot                                                       (2)
 * Each block of the report buffer is [moments (MOM_SLOTS) | values (VAL_SLOTS) | rates]. */
enum { KIND_TORSO, KIND_NT, KIND_NH, KIND_HT, KIND_LENGTH };
enum { SENSE_MOMENTS, SENSE_QUANTITIES };
#define MOM_SLOTS 6
#define VAL_SLOTS 4
#define RATE_SLOTS 3
#define REPORT_WIDTH (MOM_SLOTS + VAL_SLOTS + RATE_SLOTS)

/* one Maxwell element: where its force lives and its coefficients */
typedef struct {
  int actuator;  /* actuator id, -1: inactive */
  int adr;       /* act address */
  double k, c;
} Maxwell;

/* one plugin sensor bound to the instance */
typedef struct {
  int adr;               /* sensordata address */
  int what;              /* SENSE_MOMENTS or SENSE_QUANTITIES */
  int block;             /* report block: torso joint i-1, then nt, nh, ht, length */
  int kind;              /* KIND_* of the block */
} Sensor;

#define REVISION_MAX 64  /* config 'revision': at most 63 characters */

typedef struct {
  char revision[REVISION_MAX];  /* config 'revision' read (reset re-reads a changed config) */
  int n, nbody;          /* torso elements; bodies = elements then head */
  int* body;             /* body ids (nbody) */
  double* length;        /* element lengths (n) */
  double* offset;        /* element joint offsets (n) */
  Block* blk;            /* n-1 torso joints, then nt, nh, ht */
  double l_eq, nk[NCOEF], nc[NCOEF];
  double origin[3];
  double* neutral;       /* 9(n-1): N of each torso joint (rows), from config 'neutral' */
  int* bent;             /* n-1: 1 where the joint has a neutral frame (N != I) */
  double* w0;            /* 3(n-1) */
  double* psi0;          /* n-1 */
  double s0[3], c0[3], psih0;
  int slide_qpos, slide_dof;
  /* The bodies' rotation Jacobians, sparse (bind_chains): a body's chain is the dofs whose
   * rotation moves it, as mj_jac walks them (slides left out: their cdof_rot is 0). A joint's
   * moment tau on the pair (a, b) adds +-cdof_rot[v] . tau at the dofs in one chain and not the
   * other (those in both cancel exactly in J_a - J_b). The bodies' angular velocities are
   * d->cvel's; with sleeping enabled (cvel of sleeping bodies is not updated) they are summed
   * over the chains. */
  int* chain;            /* nbody rows of nv: each body's chain dofs, ascending */
  int* nchain;           /* nbody */
  int* pair_dof;         /* n rows of nv (torso joints 1..n-1, then the neck): dofs, ascending */
  int* pair_sign;        /* +1: in a's chain only, -1: in b's only */
  int* npair;            /* n */
  double* axes;          /* 9 nbody: scratch of one evaluation (per mjData, like the rest) */
  double* omega;         /* 3 nbody: scratch */
  int nslot;             /* 2(n-1) torso slots, then nt bending, nh bending, ht twist, length */
  Maxwell* mus;
  int diss_actuator, diss_adr;
  /* act_dot cache: the passive pass evaluates everything once; actuator_act_dot reuses it when
   * the state is unchanged (it always is inside mj_forward / an RK4 stage) */
  int cache_valid;
  int nsnap;
  mjtNum* snap;          /* qpos, qvel, act at the cached evaluation */
  mjtNum* rate;          /* act_dot per slot */
  mjtNum power;
  int nsensor;           /* plugin sensors bound to this instance (0: reports are skipped) */
  Sensor* sens;
  mjtNum* report;        /* REPORT_WIDTH per block (n + 3 blocks), cached with the rates */
} Occupant;

/* Register vom.occupant with MuJoCo (register.c calls it when the library is loaded). */
void vom_occupant_register(void);

#endif  /* VOM_OCCUPANT_OCCUPANT_H_ */
