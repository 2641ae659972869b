/* vom.forcing's solve (forcing.c's evaluate forms f0 and the prescribed accelerations a; this
 * unit finds lambda). With qacc = M^-1 (f0 + P_F' lambda) and qacc[F] = a:
 *
 * General: (M^-1)_FF lambda = a - (M^-1 f0)[F]. With M = L' D L (qLD), M^-1 = X' X for
 * X = D^-1/2 L^-T, so (M^-1)_FF = X_F X_F' and (M^-1 f0)_F = X_F (X f0): one half solve
 * (mj_solveM2) per right-hand side (the k unit vectors on F, set once at init, and f0), k(k+1)/2
 * dot products and a k x k solve.
 *
 * Top of the tree (every ancestor of a forced dof is forced: a forced root element, the usual
 * case): with U the free dofs, the U rows of M qacc = f0 + P_F' lambda do not contain lambda,
 *     M_UU qacc_U = f0_U - M_UF a,      lambda = (M qacc)_F - f0_F,
 * and M_UU's factorization is the U block of M's: L's rows in F have entries only in F (their
 * ancestors), so M_UU = L_UU' D_U L_UU. Worked through w = L qacc (solve_top), that is three
 * passes over L, against k + 1 half solves, k(k+1)/2 dot products of length nv and a k x k
 * solve. Both are exact; tests/test_native_forcing.py holds them to the Python forcing
 * (vom_mj/sim/forcing.py, the (M^-1)_FF system in numpy) to 1e-12 on forced roots (this path)
 * and on forced non-root coordinates (the general one).
 */

#include "solve.h"

#include <math.h>
#include <string.h>

#include <mujoco/mujoco.h>

int vom_forcing_top_of_tree(const mjModel* m, const int* dof, int k, unsigned char* forced) {
  memset(forced, 0, (size_t)m->nv);
  for (int j = 0; j < k; j++) forced[dof[j]] = 1;
  for (int j = 0; j < k; j++) {
    for (int v = m->dof_parentid[dof[j]]; v >= 0; v = m->dof_parentid[v]) {
      if (!forced[v]) return 0;
    }
  }
  return 1;
}

/* Solve A x = b in place (x in b), A k x k row-major, partial pivoting; 0 if singular. */
static int solve_small(mjtNum* A, mjtNum* b, int k) {
  for (int c = 0; c < k; c++) {
    int p = c;
    for (int r = c + 1; r < k; r++) {
      if (fabs(A[r * k + c]) > fabs(A[p * k + c])) p = r;
    }
    if (A[p * k + c] == 0.0) return 0;
    if (p != c) {
      for (int i = 0; i < k; i++) {
        mjtNum s = A[c * k + i];
        A[c * k + i] = A[p * k + i];
        A[p * k + i] = s;
      }
      mjtNum s = b[c];
      b[c] = b[p];
      b[p] = s;
    }
    for (int r = c + 1; r < k; r++) {
      mjtNum g = A[r * k + c] / A[c * k + c];
      if (g == 0.0) continue;
      for (int i = c; i < k; i++) A[r * k + i] -= g * A[c * k + i];
      b[r] -= g * b[c];
    }
  }
  for (int c = k - 1; c >= 0; c--) {
    mjtNum s = b[c];
    for (int i = c + 1; i < k; i++) s -= A[c * k + i] * b[i];
    b[c] = s / A[c * k + c];
  }
  return 1;
}

static int solve_general(const mjModel* m, mjData* d, Forcing* f, const mjtNum* a) {
  int k = f->k, nv = (int)m->nv;
  mju_copy(f->rhs + k * nv, f->f0, nv);
  for (int i = 0; i < nv; i++) f->sqrtinvd[i] = sqrt(d->qLDiagInv[i]);
  mj_solveM2(m, d, f->sol, f->rhs, f->sqrtinvd, k + 1);
  const mjtNum* z = f->sol + k * nv;
  for (int r = 0; r < k; r++) {
    const mjtNum* xr = f->sol + r * nv;
    for (int c = 0; c <= r; c++) {
      f->A[r * k + c] = f->A[c * k + r] = mju_dot(xr, f->sol + c * nv, nv);
    }
    f->b[r] = a[r] - mju_dot(xr, z, nv);
  }
  return solve_small(f->A, f->b, k);
}

/* The reduced solve on M = L' D L (qLD: rows in CSR, the ancestors' entries of L then D on the
 * diagonal). With w = L qacc, M qacc = L' (D w):
 *   U rows: (L' D w)_U involves only w_U (a free dof's descendants are free), so
 *           w_U = D_U^-1 L_UU'^-1 f0_U                          (descending pass over U rows);
 *   qacc_U from w_U = (L qacc)_U, with qacc_F = a               (ascending pass; F rows give
 *           w_F = (L qacc)_F from a alone, their ancestors being forced);
 *   lambda = (L' D w)_F - f0_F                                  (one scatter over all rows).
 * Three passes over L; the work arrays are sol's first 3 nv entries: qacc, w, D w. */
static void solve_top(const mjModel* m, const mjData* d, Forcing* f, const mjtNum* a) {
  int nv = (int)m->nv;
  const int *rownnz = m->M_rownnz, *rowadr = m->M_rowadr, *colind = m->M_colind;
  const unsigned char* forced = f->forced;
  const mjtNum* L = d->qLD;
  mjtNum *x = f->sol, *w = f->sol + nv, *v = f->sol + 2 * nv;
  /* w_U <- L_UU'^-1 f0_U: the free rows scatter into their ancestors; what reaches a forced
   * entry is never read (the forced rows are skipped here, and their w set below) */
  mju_copy(w, f->f0, nv);
  for (int i = nv - 1; i >= 0; i--) {
    mjtNum wi = w[i];
    if (forced[i] || wi == 0.0) continue;
    int end = rowadr[i] + rownnz[i] - 1;
    for (int adr = rowadr[i]; adr < end; adr++) w[colind[adr]] -= L[adr] * wi;
  }
  for (int i = 0; i < nv; i++) {
    if (!forced[i]) w[i] *= d->qLDiagInv[i];
  }
  for (int j = 0; j < f->k; j++) x[f->dof[j]] = a[j];
  for (int i = 0; i < nv; i++) {       /* ascending: qacc_U from w_U; w_F = (L qacc)_F */
    int start = rowadr[i], end = start + rownnz[i] - 1;
    mjtNum s = 0.0;
    for (int adr = start; adr < end; adr++) s += L[adr] * x[colind[adr]];
    if (forced[i]) {
      w[i] = x[i] + s;
    } else {
      x[i] = w[i] - s;
    }
  }
  for (int i = 0; i < nv; i++) v[i] = w[i] * L[rowadr[i] + rownnz[i] - 1];  /* D w */
  mju_copy(w, v, nv);                  /* w <- L' v: each row adds L_ri v_r to its ancestors */
  for (int i = 0; i < nv; i++) {
    int end = rowadr[i] + rownnz[i] - 1;
    for (int adr = rowadr[i]; adr < end; adr++) w[colind[adr]] += L[adr] * v[i];
  }
  for (int j = 0; j < f->k; j++) f->b[j] = w[f->dof[j]] - f->f0[f->dof[j]];
}

int vom_forcing_lambda(const mjModel* m, mjData* d, Forcing* f, const mjtNum* a) {
  if (f->top) {
    solve_top(m, d, f, a);
    return 1;
  }
  return solve_general(m, d, f, a);
}
