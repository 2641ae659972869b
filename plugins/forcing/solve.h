/* vom.forcing's solve: the generalized forces lambda on the forced dofs F that give them their
 * prescribed accelerations, from the model's own factorization of M. See solve.c.
 */

#ifndef VOM_FORCING_SOLVE_H_
#define VOM_FORCING_SOLVE_H_

#include <mujoco/mujoco.h>

#include "forcing.h"

/* Whether every ancestor dof of every forced dof is forced too (F is the top of its tree: a
 * forced root element's six coordinates, say), which allows the reduced solve; forced[v] is
 * set to 1 for the forced dofs (nv entries, zeroed first). */
int vom_forcing_top_of_tree(const mjModel* m, const int* dof, int k, unsigned char* forced);

/* lambda (f->b, k) from f0 (f->f0: every other smooth force, nv) and the prescribed
 * accelerations a (k), with mjData's current factorization M = L' D L (qLD, qLDiagInv, after
 * mj_fwdPosition) and qM; by the reduced solve when f->top, else by the (M^-1)_FF system.
 * Returns 0 if that system is singular (general solve only). */
int vom_forcing_lambda(const mjModel* m, mjData* d, Forcing* f, const mjtNum* a);

#endif  /* VOM_FORCING_SOLVE_H_ */
