/*
 * Internal interface between the fit stages (docs/MODELS.md):
 *   ifit_solve.c    moments -> scatter matrix, factored with its ridge ->
 *                   eigen-solve for one constraint -> quadric coefficients v
 *   ifit_quadric.c  quadric -> sign rule, eigen of Q, checks, A_inv, b, field
 *   ifit_fit.c      checks, scaling, branch choice, auto, mapping back
 * All of it works in w = (m - c) / 2^k coordinates.
 */
#ifndef IFIT_FIT_INT_H
#define IFIT_FIT_INT_H

#include <stddef.h>
#include <stdint.h>

#include "ifit_linalg.h"
#include "ifit_moments_int.h"
#include "ironfit.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Quadric coefficients v = [a h b g f c p q r d]: m^T Q m + 2 u.m + d = 0
 * with Q = [[a h g] [h b f] [g f c]], u = [p q r] (the design-vector order):
 * Q packed by rows of its lower triangle, then u, then d. */
#define IFIT_NV 10

/* Mean moments in w coordinates: mu[i] 2^(-k degree(i)), corrected in
 * place for their owner's noise_var (docs/MODELS.md, "Noise-bias
 * correction"; without IFIT_ALS only auto's final solve has one). */
typedef struct {
  const float *mu;  /* mean moments about the integer centre, input units */
  int8_t k;         /* w = (m - c) / 2^k */
} ifit_wmom;

/* The moments' owner (its n, the noise_var they carry): mu
 * is always a writable ifit_centred's (ifit_fit_work's scratch), so no
 * pointer to it is kept (2 B less on a solve's frame). */
#define IFIT_WMOM_CD(w) \
  ((ifit_centred *)(void *)((char *)(uintptr_t)(w)->mu - offsetof(ifit_centred, mu)))

/* One model's scatter matrix S / n, linear block first (q columns: x, y,
 * (z,) 1; then the p quadratic ones), factored once for both branches:
 * L L^T = [[S22, S21], [S12, S11 + delta I]], so the trailing block of L
 * is the Cholesky factor L1 of M' = M + delta I (M the Schur complement)
 * and the rows below the leading block hold Y^T = S12 L22^-T. */
typedef struct {
  /* scalars first: on the AVR a field past byte 63 of a struct costs an
   * address computation at every use */
  float   delta;                     /* the ridge: 2^-22 trace(M) / p, or 2^-20 trace(S11) */
  uint8_t q, p, n;                   /* linear and quadratic block sizes, n = q + p */
  const uint8_t *col;                /* the n columns (in flash on AVR): monomial (canonical
                                        sum 0..9) or 10 = R2 */
  float   f[IFIT_PK_SIZE(IFIT_NV)];  /* packed lower, n x n */
} ifit_reduced;

ifit_status ifit_reduce(const ifit_wmom *w, ifit_model model, ifit_reduced *r);

/* ifit_fit without the noise-bias correction (IFIT_ALS) and the predicted
 * error (error_deg 0): the engine's running estimate (a sphere every 32
 * samples, where the bound's 1.5 to 2 M cycles would stall the sample loop;
 * the anchor needs no better). */
ifit_status ifit_fit_estimate(const ifit_moments *m, ifit_model model, ifit_result *out);

/* The model's columns and S / n of them, packed lower, into r. */
void ifit_scatter(const ifit_wmom *w, ifit_model model, ifit_reduced *r);

/* Moves cd's moments to the correction s2 (input units^2) from the one
 * they carry, cd->noise_var, which becomes s2. */
void ifit_denoise(ifit_centred *cd, float s2);

#if IFIT_ALS
/* ALS's own noise estimate (input units^2, ifit_fit.c): the largest s2 for
 * which the full model's S(s2') is positive definite on all of [0, s2], 0
 * if even the raw S is not, -1 if s2 is implausibly large (over 0.05^2 of
 * the mean square distance from the centre). Leaves cd's moments corrected
 * by some s2'. */
float ifit_noise_bound(ifit_centred *cd);
#endif

/* A quadric, after the sign rule, with the eigen-decomposition of Q (dim
 * 3, or 2 for the x-y ellipse of planar). */
typedef struct {
  float   v[IFIT_NV];  /* after the sign rule; Q's six (or three) spent on e */
  float   e[3];     /* eigenvalues of Q */
  float   u[9];     /* eigenvectors: column k of the dim x dim row-major matrix */
  uint8_t dim;
} ifit_quadric;

/* What one branch's eigen-solve needs, in the bytes of the quadric it
 * finds: K and its top eigenvector until the quadric's v is written (K's
 * first 11 floats stay clear of everything else, so v can go there at the
 * end), then the quadric. The stack is the AVR's scarcest resource during
 * a fit. */
typedef union {
  ifit_quadric quad;
  struct {
    float k[IFIT_PK_SIZE(IFIT_NMAX)];  /* -K = -L1^-1 C L1^-T, packed p x p */
    float w[IFIT_NMAX];                /* K's top eigenvector */
  } solve;
} ifit_branch_work;

#if IFIT_ALS
/* mean((D.v)^2) over the raw samples: v^T S v with w's moments moved back
 * to uncorrected (the residual of an ALS fit is that of the samples). */
float ifit_raw_mean_square(const ifit_wmom *w, const float v[IFIT_NV]);
#endif

/* One constraint (IFIT_BRANCH_LG or IFIT_BRANCH_FROBENIUS): the quadric
 * coefficients work->quad.v (with v1^T M' v1 = 1) and |v1|^2 for the
 * residual; the rest of work->quad is left undefined. */
ifit_status ifit_solve_branch(const ifit_reduced *r, ifit_model model, uint8_t branch,
                              ifit_branch_work *work, float *v1_norm2);

/* The predicted worst-direction error (degrees, docs/MODELS.md "Predicted
 * error") of the fit ifit_solve_branch left in work, whose residual's mean
 * square is `unexplained`, on n_samples samples. */
float ifit_error_deg(const ifit_reduced *r, const ifit_branch_work *work, float unexplained,
                     uint16_t n_samples);

/* Sign rule and eigen-decomposition into q; v may be q->v itself. */
ifit_status ifit_quadric_eig(const float v[IFIT_NV], uint8_t dim, ifit_quadric *q);
/* The Frobenius branch's condition on a 3-D quadric: an ellipsoid (Q
 * positive definite after the sign rule), and unless any_ellipsoid (auto's
 * rule) one with 4J - I^2 <= 0, i.e. outside the set the k = 4 constraint
 * admits. */
uint8_t     ifit_quadric_frobenius_stands(const float v[IFIT_NV], uint8_t any_ellipsoid);

/* The calibration into out->a_inv, b and field, in input units (w = (m -
 * c) / 2^k mapped back; for dim 2 the z row and column of a_inv stay as
 * they are but for a_inv[8] = 1 / field, and b_z too: unobservable), and
 * s = u^T Q^-1 u - d > 0 in w coordinates. IFIT_E_NOT_ELLIPSOID if Q is
 * not positive definite, s <= 0 or the axis ratio exceeds 20. */
ifit_status ifit_quadric_calibrate(const ifit_quadric *q, const int16_t c[3], int8_t k,
                                   ifit_result *out, float *s);

#if IFIT_ENG_ELLIPSOID_GATE
/* ifit_solve_branch in two halves (for the staged estimate below): the
 * shift of the inverse iteration (Jacobi on K), then the eigenvector and
 * the quadric. */
ifit_status ifit_branch_shift(const ifit_reduced *r, ifit_model model, uint8_t branch,
                              ifit_branch_work *work, float *bound);
ifit_status ifit_branch_vector(const ifit_reduced *r, ifit_model model, uint8_t branch,
                               ifit_branch_work *work, float bound, float *v1_norm2);

/* The ellipsoid anchor's estimate in IFIT_ELL_STEPS steps (ifit_engine.c),
 * each under 0.4 M AVR cycles: the full model's plain fit with auto's
 * branch rule, Frobenius only (no Li-Griffiths fallback: the anchor keeps
 * its last estimate instead). */
#define IFIT_ELL_STEPS 4
typedef struct {
  ifit_centred cd;
  ifit_wmom w;       /* w.mu is cd.mu */
  ifit_reduced r;
  ifit_branch_work work;
  float bound, v1_norm2;
} ifit_ell_stage;

/* Step 0: the centring, the shape check and the factored scatter matrix;
 * 1: the Frobenius branch's shift; 2: its eigenvector and quadric
 * (IFIT_E_NOT_ELLIPSOID if that is none); 3: the quadric's eigen-
 * decomposition and the calibration into out (status, a_inv, b, field,
 * residual_rms; the rest undefined). IFIT_OK: go on to the next step. */
ifit_status ifit_ellipsoid_step(const ifit_moments *m, ifit_ell_stage *s, uint8_t step,
                                ifit_result *out);
#endif

#ifdef __cplusplus
}
#endif

#endif /* IFIT_FIT_INT_H */
