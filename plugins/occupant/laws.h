/* The joint moment laws of the occupant model (vom_mj/laws/elements.py) and the law parameters
 * of one joint block, as the vom.occupant config gives them (occupant.c reads them).
 */

#ifndef VOM_OCCUPANT_LAWS_H_
#define VOM_OCCUPANT_LAWS_H_

#define NCOEF 3    /* polynomial coefficients of a spring or damper: linear, quadratic, cubic */
#define NMUSCLE 4  /* Maxwell muscle element parameters: a1 a2 a3 level */

/* The laws of one joint block (a torso joint, nt, nh or ht): stop geometry (rad), the damping
 * ramp, and per law its spring (k) and damper (c) coefficients. */
typedef struct {
  double front, back, side, twist, ramp;
  double sbk[NCOEF], sbc[NCOEF], stk[NCOEF], stc[NCOEF];  /* stop bending, stop twist */
  double ebk[NCOEF], ebc[NCOEF], etk[NCOEF], etc[NCOEF];  /* elastic bending, elastic twist */
  double mb[NMUSCLE], mt[NMUSCLE];  /* muscle bending, twist: a1 a2 a3 level */
  /* derived by block_derive: sin and cos of angles just below min(front, back, side) and below
   * twist, which the stop cone's radius f(Theta) and the twist stop never go below (inner_sin,
   * twist_sin 0: no such test); whether each law has a nonzero coefficient (a law whose
   * coefficients are all 0 adds exactly nothing) */
  double inner_sin, inner_cos, twist_sin, twist_cos;
  int has_sb, has_st, has_eb, has_et;  /* stop bending, stop twist, elastic bending, twist */
} Block;

/* set j's derived members from its laws (after they are read) */
void block_derive(Block* j);

/* 1 when the bending angle R = atan2(y, x) (y >= 0) is surely inside j's stop cone, whatever
 * Theta: the bending stop then adds nothing (bending_stop gives 0), so neither R's atan2 nor
 * Theta is needed; 0 when that is not sure (R must then be computed and bending_stop called) */
int inside_cone(const Block* j, double y, double x);

/* 1 when R is surely inside j's stop cone at Theta = atan2(y, x) (Theta's atan2 and the cone's
 * sin and cos then are not needed) */
int inside_cone_at(const Block* j, double r, double y, double x);

/* 1 when the twist psi = atan2(y, x) is surely inside j's twist stop (|psi| < twist): the twist
 * stop then adds nothing (twist_stop gives 0) */
int inside_twist(const Block* j, double y, double x);

/* spring moment -(k0 |x| + k1 x^2 + k2 |x|^3) sgn x; damper likewise of the rate */
double spring(const double* k, double x);
double damper(const double* c, double xdot);

/* bending stop at (R, Theta, R_dot): spring moment ms, f'(Theta) fp and ramped damper moment
 * md (all 0 inside the cone) */
void bending_stop(double r, double theta, double rdot, const Block* j, double* ms,
                  double* fp, double* md);

/* twist stop at (psi, psi_dot): spring moment ms and ramped damper moment md */
void twist_stop(double psi, double psidot, const Block* j, double* ms, double* md);

/* Maxwell element: force rate -(k/c) F - k x_dot; the neck's pull-only rule on that rate */
double maxwell_rate(double force, double k, double c, double xdot);
double pull_only_rate(double force, double r);

#endif  /* VOM_OCCUPANT_LAWS_H_ */
