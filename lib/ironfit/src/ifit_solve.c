/*
 * The symmetric reduction of docs/MODELS.md for one model: the scatter
 * matrix straight from the moments (never more than the model's columns),
 * one Cholesky factorisation that yields both the linear block's factor and
 * the ridged Schur complement's (L1), and for a constraint C the
 * eigenvector of the largest eigenvalue of K = L1^-1 C L1^-T mapped back to
 * the quadric v.
 */
#include "ifit_fit_int.h"

#include <math.h>
#include <stddef.h>
#include <string.h>

#include "ifit_pgm.h"

/* A design column is named by its monomial, canonical sum number 0..9
 * (1, x, y, z, xx, xy, xz, yy, yz, zz; D's column is that times 2 for x, y,
 * z, xy, xz, yz), or R2 for the sphere's x^2 + y^2 + z^2. */
#define R2 10

/* Per model (sphere, axis, full, planar): q, p, then the q linear and the
 * p quadratic columns. */
static const uint8_t MODEL_COLS[4][2 + IFIT_NV] IFIT_FLASH = {
    {4, 1, 1, 2, 3, 0, R2},
    {4, 3, 1, 2, 3, 0, 4, 7, 9},
    {4, 6, 1, 2, 3, 0, 4, 7, 9, 8, 6, 5},
    {3, 3, 1, 2, 0, 4, 7, 5},
};

/* Per monomial: its degree, plus 8 if its column in D carries a factor 2;
 * two of them add up without carries (degree <= 4). */
static const uint8_t MONO[10] IFIT_FLASH = {0, 9, 9, 9, 2, 10, 10, 2, 10, 2};

/* Canonical number of the product of monomials i and j (0..9), packed by
 * rows of the lower triangle (docs/MODELS.md's order; test_fit checks the
 * scatter matrix it gives against the samples). */
static const uint8_t PRODUCT[IFIT_PK_SIZE(10)] IFIT_FLASH = {
    0,
    1, 4,
    2, 5, 7,
    3, 6, 8, 9,
    4, 10, 11, 12, 20,
    5, 11, 13, 14, 21, 23,
    6, 12, 14, 15, 22, 24, 25,
    7, 13, 16, 17, 23, 26, 27, 30,
    8, 14, 17, 18, 24, 27, 28, 31, 32,
    9, 15, 18, 19, 25, 28, 29, 32, 33, 34};

/* Where each monomial's coefficient goes in v = [a h b g f c p q r d]. */
static const uint8_t V_POS[10] IFIT_FLASH = {9, 6, 7, 8, 0, 1, 3, 2, 4, 5};

/* The terms of R2: xx, yy, zz. */
static const uint8_t R2_TERMS[3] IFIT_FLASH = {4, 7, 9};

/* The constraints C, negated (so -K is built, what the inverse iteration
 * shifts), all of one form: a leading block of size `blk` with `off` off
 * the diagonal, and the diagonal; the table holds `off` and, as d, the
 * diagonal less `off` within the block, the diagonal below it. Rows:
 * sphere, axis, full, planar (k = 4, or Fitzgibbon for planar), then axis
 * and full Frobenius. */
enum { C_BLK, C_OFF, C_DIAG };
static const int8_t C_TABLE[6][C_DIAG + IFIT_NMAX] IFIT_FLASH = {
    {0, 0, -1},                      /* C = [1] */
    {3, -1, 2, 2, 2},                /* C3 = [[-1 1 1] [1 -1 1] [1 1 -1]] */
    {3, -1, 2, 2, 2, 4, 4, 4},       /* blockdiag(C3, -4 I3) */
    {2, -2, 2, 2, 4},                /* [[0 2 0] [2 0 0] [0 0 -4]] */
    {0, 0, -1, -1, -1},              /* I3 */
    {0, 0, -1, -1, -1, -2, -2, -2},  /* diag(1, 1, 1, 2, 2, 2) */
};

/* Jacobi on K stops at an off-diagonal norm of 2^-10 of K's, (2^-10)^2:
 * enough to place the inverse iteration's shift (measured on 900 fits:
 * results within 1e-6 of sweeping to float precision, at a third of the
 * rotations). */
#define IFIT_K_LOCATE 9.5367432e-7f

/* The noise correction (docs/MODELS.md's table): the moments corrected
 * for s2 are mu_t plus, for each of t's terms, coef s2^p mu_low, with p = 2
 * for the positive coefficients (whose low moment is mu_0 = 1) and 1 for
 * the others. A term: t, then low | coef << 4 (coef a signed nibble, low a
 * moment of degree <= 2), sorted by t. */
#define IFIT_CORRECTION_TERMS 36
static const uint8_t CORRECTION[IFIT_CORRECTION_TERMS][2] IFIT_FLASH = {
    {4, 0xf0}, {7, 0xf0}, {9, 0xf0}, {10, 0xd1}, {11, 0xf2}, {12, 0xf3},
    {13, 0xf1}, {15, 0xf1}, {16, 0xd2}, {17, 0xf3}, {18, 0xf2}, {19, 0xd3},
    {20, 0xa4}, {20, 0x30}, {21, 0xd5}, {22, 0xd6}, {23, 0xf4}, {23, 0xf7},
    {23, 0x10}, {24, 0xf8}, {25, 0xf4}, {25, 0xf9}, {25, 0x10}, {26, 0xd5},
    {27, 0xf6}, {28, 0xf5}, {29, 0xd6}, {30, 0xa7}, {30, 0x30}, {31, 0xd8},
    {32, 0xf7}, {32, 0xf9}, {32, 0x10}, {33, 0xd8}, {34, 0xa9}, {34, 0x30}};

/* The correction is a group (removing s then s' removes s + s'), so the
 * moments move to s2 from the correction they carry by the table applied
 * with d = s2 - that, in place: backwards, every low moment (degree <= 2)
 * is read before its own terms (degree 2, first in the table) change it. */
IFIT_NEAR_FP IFIT_NOINLINE void ifit_denoise(ifit_centred *cd, float s2) {
  const float d = s2 - cd->noise_var;
  cd->noise_var = s2;
  float *mu = cd->mu;
  for (const uint8_t(*t)[2] = CORRECTION + IFIT_CORRECTION_TERMS; t != CORRECTION;) {
    t--;
    const uint8_t b = ifit_flash_u8(&(*t)[1]);
    const int8_t coef = (int8_t)((int8_t)b >> 4);
    float term = (float)coef * d * mu[b & 15u];
    if (coef > 0) {
      term *= d;
    }
    mu[ifit_flash_u8(&(*t)[0])] += term;
  }
}

/* s + entry (ci, cj) of S / n = mean(D D^T) in w coordinates: the moments
 * of the products of the columns' terms (R2 has three: ci's expanded
 * first, each against cj's, added in that order), each times its power of
 * two (coefficients 2, scale 2^(-k degree)): exact. */
IFIT_NOINLINE static float s_entry(const ifit_wmom *w, uint8_t ci, uint8_t cj, float s) {
  IFIT_SAVES("r11");
  if (ci == R2 || cj == R2) {
    for (uint8_t a = 0; a < 3; a++) {
      const uint8_t m = ifit_flash_u8(&R2_TERMS[a]);
      s = ci == R2 ? s_entry(w, m, cj, s) : s_entry(w, ci, m, s);
    }
    return s;
  }
  const uint8_t info = (uint8_t)(ifit_flash_u8(&MONO[ci]) + ifit_flash_u8(&MONO[cj]));
  return s + ldexpf(w->mu[ifit_flash_u8(&PRODUCT[ifit_pk(ci, cj)])],
                    (info >> 3) - (int8_t)(info & 7u) * w->k);
}

/* The ridge (docs/MODELS.md) once S's linear columns are factored, into
 * r->delta and onto the trailing diagonal: try 0 2^-22 trace(M) / p (M's
 * diagonal is S11's less Y^T's rows squared), try 1 the rounding floor
 * 2^-20 trace(S11). Returns delta > 0. */
IFIT_NEAR_FP IFIT_NOINLINE static uint8_t ridge(ifit_reduced *r, uint8_t attempt) {
  float t = 0.0f;
  float *ri = r->f + IFIT_PK(r->q, 0);
  for (uint8_t pass = 0; pass < 2; pass++) {  /* the trace, then delta onto the diagonal */
    float *row = ri;
    for (uint8_t i = r->q; i < r->n; i++) {
      float *d = row + i;  /* the diagonal entry (i, i) */
      if (pass) {
        *d += r->delta;
      } else {
        t += *d;
        if (!attempt) {
          t -= ifit_dot(row, row, r->q);
        }
      }
      row = d + 1;
    }
    r->delta = attempt ? ldexpf(t, -20) : ldexpf(t / (float)r->p, -22);
  }
  return ifit_positive(r->delta);
}

/* The model's columns and block sizes into r. */
static void columns(ifit_model model, ifit_reduced *r) {
  const uint8_t *cols = MODEL_COLS[model - 1];
  r->col = cols + 2;
  r->q = ifit_flash_u8(&cols[0]);
  r->p = ifit_flash_u8(&cols[1]);
  r->n = (uint8_t)(r->q + r->p);
}

/* The model's columns and S / n of them, packed lower, into r (out of
 * line where the noise correction calls it too). */
#if IFIT_ALS
IFIT_NOINLINE
#endif
void ifit_scatter(const ifit_wmom *w, ifit_model model, ifit_reduced *r) {
  columns(model, r);
  float *f = r->f;
  for (uint8_t i = 0; i < r->n; i++) {
    for (uint8_t j = 0; j <= i; j++) {
      *f++ = s_entry(w, ifit_flash_u8(&r->col[i]), ifit_flash_u8(&r->col[j]), 0.0f);
    }
  }
}

/* Out of line: see solve_quadric in ifit_fit.c (flash). */
IFIT_NEAR_FP IFIT_NOINLINE ifit_status ifit_reduce(const ifit_wmom *w, ifit_model model,
                                                ifit_reduced *r) {
  /* Where float32 cannot make M + delta I positive definite with the plain
   * ridge, the floor: the second try starts again from the moments, as the
   * first one's factorisation overwrote S. */
  for (uint8_t attempt = 0; attempt < 2; attempt++) {
    ifit_scatter(w, model, r);
    const uint8_t q = r->q, n = r->n;
    if (!ifit_chol_cols(r->f, n, 0, q)) {  /* L22 and Y^T */
      break;
    }
    if (ridge(r, attempt) && ifit_chol_cols(r->f, n, q, n)) {
      return IFIT_OK;
    }
  }
  return IFIT_E_NUMERIC;
}

#if IFIT_ALS
IFIT_NEAR_FP IFIT_NOINLINE float ifit_raw_mean_square(const ifit_wmom *w,
                                                      const float v[IFIT_NV]) {
  ifit_denoise(IFIT_WMOM_CD(w), 0.0f);
  float sum = 0.0f;
  for (uint8_t i = 0; i < 10; i++) {
    const float vi = v[ifit_flash_u8(&V_POS[i])];
    for (uint8_t j = 0; j < 10; j++) {
      sum += vi * v[ifit_flash_u8(&V_POS[j])] * s_entry(w, i, j, 0.0f);
    }
  }
  return sum;
}
#endif

/* x <- C x in place (p floats), C one row of C_TABLE: within the leading
 * block x_m <- d_m x_m + off (sum of the block), below it d_m x_m. The d
 * and off of the table are 0 or powers of two: exact products. */
IFIT_AFTER_FP IFIT_NOINLINE static void apply_c(const int8_t *c, float *x, uint8_t p) {
  const uint8_t blk = (uint8_t)ifit_flash_i8(&c[C_BLK]);
  float sum = 0.0f;
  for (uint8_t m = 0; m < blk; m++) {
    sum += x[m];
  }
  sum *= (float)ifit_flash_i8(&c[C_OFF]);
  const int8_t *d = c + C_DIAG;
  for (uint8_t m = 0; m < p; m++, x++) {
    float y = (float)ifit_flash_i8(d++) * *x;
    if (m < blk) {
      y += sum;
    }
    *x = y;
  }
}

/* -K = L1^-1 (-C) L1^-T, packed p x p, column by column: column i is
 * L1^-1 (-C) L1^-T e_i, and by symmetry its entries 0..i are row i of the
 * packed -K. Each column is made in the storage of the last row (written
 * last). */
IFIT_NEAR_FP static void build_k(const ifit_reduced *r, const int8_t *c, float *k) {
  IFIT_SAVES("r17");
  const uint8_t p = r->p;
  float *x = k + IFIT_PK(p - 1, 0);
  float *row = k;  /* the packed rows, one after the other */
  for (uint8_t i = 0; i < p; i++) {
    for (uint8_t j = 0; j < p; j++) {
      x[j] = i == j ? 1.0f : 0.0f;
    }
    ifit_tri_solve_t(r->f, r->n, x, r->q);
    apply_c(c, x, p);
    ifit_tri_solve(r->f, r->n, x, r->q);
    for (uint8_t j = 0; j <= i; j++) {
      *row++ = x[j];  /* for the last row, in place */
    }
  }
}

/* Where the solve leaves x = [v2; v1], the fit in the model's column
 * order: in K's upper part, clear of v. */
#define X_OF(work) ((work)->solve.k + IFIT_NV + 1)

/* A branch's constraint: its row of C_TABLE. */
static const int8_t *branch_c(ifit_model model, uint8_t branch) {
  return C_TABLE[branch == IFIT_BRANCH_FROBENIUS ? model + 2 : model - 1];
}

/* A branch's first half, the shift for its inverse iteration into *bound:
 * k holds -K. Jacobi sweeps until the largest eigenvalue of K is known to
 * 2^-10 of the norm (K has one eigenvalue far above the rest for data on
 * an ellipsoid: one or two sweeps); the shift lies just above it by
 * Weyl's bound (diagonal + off-diagonal norm). */
static IFIT_ALWAYS_INLINE ifit_status branch_shift(const ifit_reduced *r, const int8_t *c,
                                                   float *k, float *bound) {
  const uint8_t p = r->p;
  build_k(r, c, k);
  const float norm = sqrtf(ifit_sym_norm2(k, p, 0));
  if (!ifit_jacobi(k, NULL, p, IFIT_K_LOCATE)) {
    return IFIT_E_NUMERIC;
  }
  /* mu: the largest diagonal entry of K, if positive (0 otherwise) */
  float mu = 0.0f;
  for (uint8_t i = 0, d = 0; i < p; i++, d = (uint8_t)(d + i + 1)) {  /* d = IFIT_PK(i, i) */
    mu = ifit_max(mu, -k[d]);
  }
  if (!ifit_positive(mu)) {
    return IFIT_E_NUMERIC;  /* Sylvester: C has a positive eigenvalue, so K must */
  }
  *bound = mu + sqrtf(ifit_sym_norm2(k, p, 1)) + ldexpf(norm, -16);
  return IFIT_OK;
}

/* Its second half: the eigenvector by inverse iteration shifted to bound,
 * mapped back to the quadric. */
static IFIT_ALWAYS_INLINE ifit_status branch_vector(const ifit_reduced *r, const int8_t *c,
                                                    ifit_branch_work *work, float bound,
                                                    float *v1_norm2) {
  const uint8_t p = r->p, q = r->q, n = r->n;
  float *k = work->solve.k, *w = work->solve.w;
  /* -K again for the inverse iteration: rebuilding it costs less stack than
   * keeping a copy through Jacobi. */
  build_k(r, c, k);
  if (!ifit_top_eigvec(k, p, bound, w)) {
    return IFIT_E_NUMERIC;
  }
  /* x = [v2; v1] = L^-T [0; w] in the model's column order, in K's upper
   * part: v1 = L1^-T w, and v2 = -S22^-1 S21 v1 through the rows of Y^T. */
  float *x = X_OF(work);
  memset(x, 0, q * sizeof *x);
  memcpy(x + q, w, p * sizeof *x);
  ifit_tri_solve_t(r->f, n, x, 0);
  *v1_norm2 = ifit_dot(x + q, x + q, p);
  float *v = work->quad.v;  /* K's first floats: spent */
  memset(v, 0, IFIT_NV * sizeof *v);
  const uint8_t *cols = r->col;
  for (const float *xj = x; xj < x + n; xj++) {
    const uint8_t col = ifit_flash_u8(cols++);
    if (col == R2) {
      v[0] = v[2] = v[5] = *xj;  /* a = b = c */
    } else {
      v[ifit_flash_u8(&V_POS[col])] = *xj;
    }
  }
  return IFIT_OK;
}

/* Out of line: see solve_quadric in ifit_fit.c (flash). */
IFIT_NEAR_FP IFIT_NOINLINE ifit_status ifit_solve_branch(const ifit_reduced *r, ifit_model model,
                                            uint8_t branch, ifit_branch_work *work,
                                            float *v1_norm2) {
  const int8_t *c = branch_c(model, branch);
  float bound;
  const ifit_status st = branch_shift(r, c, work->solve.k, &bound);
  if (st != IFIT_OK) {
    return st;
  }
  return branch_vector(r, c, work, bound, v1_norm2);
}

#if IFIT_ENG_ELLIPSOID_GATE
ifit_status ifit_branch_shift(const ifit_reduced *r, ifit_model model, uint8_t branch,
                              ifit_branch_work *work, float *bound) {
  return branch_shift(r, branch_c(model, branch), work->solve.k, bound);
}

ifit_status ifit_branch_vector(const ifit_reduced *r, ifit_model model, uint8_t branch,
                               ifit_branch_work *work, float bound, float *v1_norm2) {
  return branch_vector(r, branch_c(model, branch), work, bound, v1_norm2);
}
#endif

/* Inverse iterations for the weak direction: the eigenvalue converges as
 * (lambda2 / lambda3)^i; on partial coverage, where the answer matters,
 * lambda2 lies far below lambda3, and on a whole sphere, where they are
 * close, the figure is within 20% of the converged one (accuracy suite). */
#define IFIT_WEAK_ITERS 3

/* Predicted worst-direction error per unit of sqrt(residual / (n lambda2)),
 * degrees (docs/MODELS.md, "Predicted error"): 2 rad, which the accuracy
 * suite's whole-sphere cases bear out. */
#define IFIT_ERROR_DEG 114.59156f

/* The fit's predicted error, IFIT_ERROR_DEG sqrt(residual / (n lambda2 |y|^2)).
 * y is the fit's quadratic part v1 and lambda2 the smallest eigenvalue of
 * the ridged Schur complement M' = L1 L1^T on the complement of v1 (a
 * sphere, whose v1 is one number: all of x and S' = L L^T), by inverse
 * iteration deflated against y from all ones; residual is the mean square
 * of x's residuals, as unexplained is (v1^T M' v1 = 1). The eigenvector is
 * the fit's worst-determined direction. Its vector on this frame: no deeper
 * than the branch solve's. */
IFIT_NEAR_FP IFIT_NOINLINE float ifit_error_deg(const ifit_reduced *r, const ifit_branch_work *work,
                                                float unexplained, uint16_t n_samples) {
  const uint8_t n = r->n, off = r->p > 1 ? r->q : 0, m = (uint8_t)(n - off);
  const float *y = X_OF(work) + off;
  float z[IFIT_NV];
  const float y2 = ifit_dot(y, y, m);
  for (float *zi = z; zi < z + m;) {
    *zi++ = 1.0f;
  }
  float norm;
  for (uint8_t it = 0;; it++) {
    ifit_axpy(z, y, -ifit_dot(z, y, m) / y2, m);
    norm = sqrtf(ifit_dot(z, z, m));  /* after the first: |M'^-1 z| for a unit z, 1 / lambda2 */
    if (it == IFIT_WEAK_ITERS) {
      break;
    }
    ifit_axpy(z, z, 1.0f / norm - 1.0f, m);  /* z / norm; a zero norm ends in NaN, refused */
    ifit_llt_solve(r->f, n, z, off);
  }
  return IFIT_ERROR_DEG * sqrtf(fabsf(unexplained) * norm / (y2 * (float)n_samples));
}
