/*
 * Small float32 kernels for the fit (internal): n <= 10, fixed storage.
 *
 * Symmetric and lower-triangular matrices are packed by rows of the lower
 * triangle: element (i, j), j <= i, is at IFIT_PK(i, j), so row i is the
 * IFIT_PK(i, 0) .. IFIT_PK(i, i) run and every kernel walks rows with one
 * dot product or update; an n x n packed matrix takes IFIT_PK_SIZE(n)
 * floats. Dense matrices are row-major.
 */
#ifndef IFIT_LINALG_H
#define IFIT_LINALG_H

#include <stdint.h>

#include "ifit_pgm.h"  /* IFIT_SAVES */

#ifdef __cplusplus
extern "C" {
#endif

#define IFIT_NMAX 6  /* largest eigen-problem: full's quadratic block */
#define IFIT_PK(i, j) ((uint8_t)((uint8_t)((uint8_t)(i) * (uint8_t)((i) + 1u)) >> 1) + (j))
#define IFIT_PK_SIZE(n) ((uint8_t)((n) * ((n) + 1) / 2))

/* 1 if all n floats are finite (one copy of the check in flash). */
uint8_t ifit_finite(const float *x, uint8_t n);

/* x > 0 (0 for NaN): one copy of the comparison's call in flash. */
uint8_t ifit_positive(float x);

/* fmaxf(lo, x) for lo >= +0 (not -0, not NaN): x if x > lo, else lo (so
 * lo for a NaN x, as fmaxf). Every max of the fit is one from 0 or a
 * positive bound up, and for such an lo the compare is one of the bits,
 * without a float call or libm's fmax. */
float ifit_max(float lo, float x);

/* The biased exponent of x >= 0 (frexpf's e + 126 for a normal x): from
 * the float's bits, without libm's frexp. */
uint8_t ifit_exp_bits(float x);

/* a[0] + a[mid] + a[5], without a[5] for dim 2: the trace of a packed
 * 3 x 3 (or 2 x 2) matrix (mid 2), and the centred moments xx + yy (+ zz)
 * from &mu[4] (mid 3), in that order of the adds. */
float ifit_sum3(const float *a, uint8_t mid, uint8_t dim);

/* Packed index of symmetric element (i, j) in either order. */
uint8_t ifit_pk(uint8_t i, uint8_t j);

/* a . b over n floats. */
float ifit_dot(const float *a, const float *b, uint8_t n);
/* y += a x over n floats. */
void ifit_axpy(float *y, const float *x, float a, uint8_t n);

/* Cholesky a = L L^T in place (a packed symmetric n x n, L packed lower),
 * columns from .. to - 1 of it: left-looking, so a factorisation can stop
 * after a leading block and go on later (the ridge of ifit_reduce does).
 * Returns 0 if a pivot is not positive (a not positive definite to working
 * precision). */
uint8_t ifit_chol_cols(float *a, uint8_t n, uint8_t from, uint8_t to);
/* The whole factorisation. */
static inline uint8_t ifit_chol(float *a, uint8_t n) {
  return ifit_chol_cols(a, n, 0, n);
}

/* Solves with the trailing block (rows and columns off .. n - 1) of a
 * packed lower-triangular n x n matrix L with a positive diagonal (off = 0:
 * all of it), in place on b, which holds n - off floats: forward
 * substitution L y = b (passes bit 0), then back substitution L^T x = b
 * (bit 1); both: a solve with L L^T in one call. */
#define IFIT_TRI_FORWARD 1u
#define IFIT_TRI_BACK    2u
void ifit_tri_solve_dir(const float *l, uint8_t n, float *b, uint8_t off, uint8_t passes);
static inline void ifit_tri_solve(const float *l, uint8_t n, float *b, uint8_t off) {
  ifit_tri_solve_dir(l, n, b, off, IFIT_TRI_FORWARD);
}
static inline void ifit_tri_solve_t(const float *l, uint8_t n, float *b, uint8_t off) {
  ifit_tri_solve_dir(l, n, b, off, IFIT_TRI_BACK);
}
/* (L L^T)^-1 b: forward, then back substitution. */
static inline void ifit_llt_solve(const float *l, uint8_t n, float *b, uint8_t off) {
  ifit_tri_solve_dir(l, n, b, off, IFIT_TRI_FORWARD | IFIT_TRI_BACK);
}

/* Squared Frobenius norm of the packed symmetric a, or of its off-diagonal
 * part only. */
float ifit_sym_norm2(const float *a, uint8_t n, uint8_t off_only);

/* Cyclic Jacobi on the packed symmetric a until its off-diagonal part has
 * a squared norm of at most tol2 times the matrix's. The diagonal then
 * holds the eigenvalues (each within the off-diagonal norm, by Weyl's
 * inequality) and, if v is not NULL, column k of v (n x n row-major) the
 * unit eigenvector of a[IFIT_PK(k, k)]. Returns 0 if it did not get there
 * within IFIT_JACOBI_SWEEPS sweeps. */
#define IFIT_JACOBI_SWEEPS 8  /* quadratic convergence needs <= 6; bounds the AVR cycles */
#define IFIT_JACOBI_FULL 3.5527137e-15f  /* (2^-24)^2: converged to float precision */
uint8_t ifit_jacobi(float *a, float *v, uint8_t n, float tol2);

/* Unit eigenvector w of the largest eigenvalue mu of K, given the packed
 * symmetric k = -K (destroyed) and mu_bound a little above mu: inverse
 * iteration with k + mu_bound I = mu_bound I - K, positive definite, so
 * Cholesky needs no pivoting. Returns 0 if mu_bound was not above every
 * eigenvalue of K (the factorisation fails) or an iteration broke down. */
#define IFIT_INVERSE_ITERATIONS 8
#define IFIT_INVERSE_SETTLED 9.5367432e-7f  /* 2^-20: relative change of the growth */
uint8_t ifit_top_eigvec(float *k, uint8_t n, float mu_bound, float *w);

#ifdef __cplusplus
}
#endif

#endif /* IFIT_LINALG_H */
