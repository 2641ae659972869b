/* Joint quantities of the occupant model with their gradients (vom_mj/laws/kinematics.py).
 *
 * Arguments a, b (torso joints: the upper and lower element), h, c1 (neck: head and chest) are
 * body axes as rows i, j, k (bowman_axes); s is the neck vector in the chest frame e_1.
 */

#ifndef VOM_OCCUPANT_QUANTITIES_H_
#define VOM_OCCUPANT_QUANTITIES_H_

#include <mujoco/mujoco.h>

/* A joint quantity: its value, its gradient g with respect to the relative angular velocity
 * (w_a - w_b; w_head - w_chest at the neck) and gs with respect to the neck vector's rate. */
typedef struct {
  double value, g[3], gs[3];
} Quantity;

/* the quantity's rate: g . w_rel + gs . sdot */
double rate(const Quantity* q, const double* w_rel, const double* sdot);

/* Bowman's body axes (rows i, j, k) from a body's xmat: columns 0, -1, -2 */
void bowman_axes(double ax[3][3], const mjtNum* xmat);

/* neutral frames: n (9, rows) = SPEC §2's A matrix of Bowman yaw, pitch, roll (rad); out = n a,
 * the axes a' of the lower body in the joint's neutral posture (kinematics.neutral_axes); a
 * joint with a neutral frame passes a' for a to the torso quantities below */
void neutral_matrix(double* n, double psi, double theta, double phi);
void neutral_axes(double out[3][3], const double* n, const double a[3][3]);

/* torso joint between elements a and b */
void bending(Quantity* q, const double a[3][3], const double b[3][3]);   /* R */
void heading(Quantity* q, const double a[3][3], const double b[3][3], double ta, double la,
             double tb);                                                  /* Theta */
void twist(Quantity* q, const double a[3][3], const double b[3][3]);     /* psi */
void elastic_bending(Quantity* q, const double a[3][3], const double b[3][3],
                     const double* w0);                                   /* S, reference w0 */

/* The bending angles R with the value deferred: g, gs, and in yx the arguments of its atan2
 * (y >= 0, x): q->value is atan2(yx[0], yx[1]) (bending, nt_bending and nh_bending do just
 * that). evaluate.c skips the atan2 where only the bending stop needs R and R is surely inside
 * the stop cone (inside_cone), and likewise for the twists (inside_twist). q NULL: yx alone
 * (the same yx), no gradient. */
void bending_deferred(Quantity* q, double yx[2], const double a[3][3], const double b[3][3]);
void nt_bending_deferred(Quantity* q, double yx[2], const double* s);
void nh_bending_deferred(Quantity* q, double yx[2], const double h[3][3], const double c1[3][3],
                         const double* s);

/* The headings' atan2 arguments alone (Theta = atan2(yx[0], yx[1]), to round-off): enough to
 * tell that R is surely inside the cone (inside_cone_at), and cheaper than the heading */
void heading_args(double yx[2], const double a[3][3], const double b[3][3], double ta,
                  double la, double tb);
void nt_heading_args(double yx[2], const double* s);
void nh_heading_args(double yx[2], const double h[3][3], const double c1[3][3], const double* s);

/* the twists likewise (y, x of any sign): twist and head_twist set atan2(yx[0], yx[1]) */
void twist_deferred(Quantity* q, double yx[2], const double a[3][3], const double b[3][3]);
void head_twist_deferred(Quantity* q, double yx[2], const double h[3][3],
                         const double c1[3][3]);

/* neck: length, N-T (from the neck vector), N-H (seen from the head), H-T */
void neck_length(Quantity* q, const double* s);
void nt_bending(Quantity* q, const double* s);
void nt_heading(Quantity* q, const double* s);
void nt_elastic(Quantity* q, const double* s, const double* s0);
void nh_bending(Quantity* q, const double h[3][3], const double c1[3][3], const double* s);
void nh_heading(Quantity* q, const double h[3][3], const double c1[3][3], const double* s);
void nh_elastic(Quantity* q, const double h[3][3], const double c1[3][3], const double* s,
                const double* c0);
/* p = h^T c0: the unit vector fixed in the head that S' is measured from (common frame) */
void nh_elastic_axis(double* p, const double h[3][3], const double* c0);
void head_twist(Quantity* q, const double h[3][3], const double c1[3][3]);

/* An angle R, S, R' or S' at its apex (within 1e-6 rad of 0 or pi, where the functions above
 * give a gradient of 0, or of rounding noise) takes the gradient of its rate just after it, in
 * the direction of motion: the torso's R_i, S_i (p = k_a, the unit vector fixed in the upper
 * body), N-T's R, S (from the neck vector and its rate), N-H's R', S' (p fixed in the head:
 * -k_h, or h^T c0). sign: apex_side of the angle's atan2 arguments (a deferred value) or
 * apex_side_of its value: +1 at the apex at 0, -1 at pi, 0 elsewhere (q left as it is, as it
 * is at rest). */
double apex_side(double y, double x);
double apex_side_of(double value);
void apex_torso(Quantity* q, double sign, const double* p, const double* w_rel);
void apex_neck(Quantity* q, double sign, const double* s, const double* s_dot);
void apex_head(Quantity* q, double sign, const double* p, const double c1[3][3],
               const double* s, const double* w_rel, const double* s_dot);

#endif  /* VOM_OCCUPANT_QUANTITIES_H_ */
