/*
 * From quadric coefficients to a calibration (docs/MODELS.md, "From the
 * quadric to the calibration"): the sign rule, the eigen-decomposition
 * Q = U diag(e) U^T, the ellipsoid checks, and A_inv = sqrtm(Q / s),
 * b = -Q^-1 u, field = geometric-mean radius, all through U and e.
 */
#include "ifit_fit_int.h"

#include <math.h>
#include <string.h>

#include "ifit_pgm.h"  /* IFIT_NOINLINE */

/* sqrt(e_max / e_min) above this is not a plausible magnetometer ellipsoid. */
#define IFIT_MAX_AXIS_RATIO2 400.0f  /* 20^2 */

/* Sign rule: the first `count` floats of v into out (v itself allowed),
 * negated if trace(Q) < 0. Q is v's first six, packed (a; h b; g f c):
 * for dim 2 its first three. Returns the trace after the sign rule (the
 * sum of the negated terms is exactly the negated sum). */
IFIT_NEAR_FP static float signed_copy(const float *v, uint8_t dim, float *out, uint8_t count) {
  /* negation flips the sign bit, the top bit of a float's last byte
   * (little-endian, like ifit_i96): decided once, applied bytewise */
  const float trace = ifit_sum3(v, 2, dim);
  const uint8_t sign = (uint8_t)(ifit_positive(-trace) << 7);
  const uint8_t *s = (const uint8_t *)v;
  uint8_t *d = (uint8_t *)out;
  for (uint8_t i = 0; i < (uint8_t)(4u * count); i++) {
    d[i] = (uint8_t)(s[i] ^ ((i & 3u) == 3u ? sign : 0u));
  }
  return sign ? -trace : trace;
}

ifit_status ifit_quadric_eig(const float vin[IFIT_NV], uint8_t dim, ifit_quadric *q) {
  IFIT_SAVES("r12");
  (void)signed_copy(vin, dim, q->v, IFIT_NV);
  q->dim = dim;
  /* in place: the packed Q in v is not needed after its eigenvalues */
  if (!ifit_jacobi(q->v, q->u, dim, IFIT_JACOBI_FULL)) {
    return IFIT_E_NUMERIC;
  }
  uint8_t d = 0;  /* the diagonal: IFIT_PK(i, i) */
  for (uint8_t i = 0; i < 3; i++) {
    q->e[i] = i < dim ? q->v[d] : 0.0f;
    d = (uint8_t)(d + i + 2);
  }
  return IFIT_OK;
}

uint8_t ifit_quadric_frobenius_stands(const float v[IFIT_NV], uint8_t any_ellipsoid) {
  IFIT_SAVES("r16", "r17");
  /* After the sign rule (trace > 0): Q positive definite if its Cholesky
   * factorisation goes through, and with I = trace and J the sum of the
   * principal 2 x 2 minors, 2 J = I^2 - ||Q||_F^2, so 4J - I^2 <= 0 reads
   * I^2 <= 2 ||Q||_F^2. Invariants only: no eigen-decomposition is spent
   * on a candidate that is then discarded. */
  float q[IFIT_PK_SIZE(3)];
  const float trace = signed_copy(v, 3, q, IFIT_PK_SIZE(3));
  if (!any_ellipsoid && trace * trace > 2.0f * ifit_sym_norm2(q, 3, 0)) {
    return 0;
  }
  return ifit_chol(q, 3);
}

/* x^(1/3) for x > 0 by Newton's method from a power-of-two start (libm's
 * cbrt costs 400 bytes of AVR flash): quadratic convergence, so a few
 * steps reach float precision for any exponent. */
IFIT_AFTER_FP IFIT_NOINLINE static float cube_root(float x) {
  /* frexpf's exponent for a normal x (the radii of a fit in counts are) */
  const int16_t e = (int16_t)ifit_exp_bits(x) - 126;
  /* e / 3 toward zero, without a 16-bit signed division (linked for this
   * alone): |e| <= 149, and a / 3 = a 171 / 512 rounded down for any byte a */
  const uint8_t neg = (uint8_t)(-(e < 0));
  int8_t third = (int8_t)((uint16_t)((uint8_t)(((uint8_t)e ^ neg) - neg) * 171u) >> 9);
  third = (int8_t)((third ^ neg) - neg);
  float y = ldexpf(1.0f, third);  /* within a factor 2 of the root */
  for (uint8_t i = 0; i < 6; i++) {
    y = (2.0f * y + x / (y * y)) * (1.0f / 3.0f);
  }
  return y;
}

/* 1 if every eigenvalue is positive and sqrt(e_max / e_min) <= 20. */
IFIT_NEAR_FP IFIT_NOINLINE static uint8_t plausible(const float *e, uint8_t n) {
  float hi = 0.0f;
  const float *end = e + n, *ek;
  for (ek = e; ek < end; ek++) {
    hi = ifit_max(hi, *ek);
  }
  for (ek = e; ek < end; ek++) {  /* the smallest decides */
    if (!(ifit_positive(*ek) && hi <= IFIT_MAX_AXIS_RATIO2 * *ek)) {
      return 0;
    }
  }
  return 1;
}

/* Out of line: see solve_quadric in ifit_fit.c (flash). */
IFIT_NEAR_FP IFIT_NOINLINE ifit_status ifit_quadric_calibrate(const ifit_quadric *q,
                                                               const int16_t c[3], int8_t k,
                                                               ifit_result *out, float *s_out) {
  const uint8_t n = q->dim;
  const float *e = q->e;
  const float *u = q->u;  /* row i: component i of every eigenvector */
  if (!plausible(e, n)) {
    return IFIT_E_NOT_ELLIPSOID;
  }
  /* t = U^T u_lin (rows of U, weighted), z = t / e: Q^-1 u_lin = U z, and
   * s = u_lin^T Q^-1 u_lin - d = t . z - d */
  float t[3], z[3];  /* n of each used */
  memset(t, 0, sizeof t);
  const float *ui = u;
  for (uint8_t i = 0; i < n; i++, ui += n) {
    ifit_axpy(t, ui, q->v[6 + i], n);
  }
  for (uint8_t j = 0; j < n; j++) {
    z[j] = t[j] / e[j];
  }
  const float s = ifit_dot(t, z, n) - q->v[9];
  if (!ifit_positive(s)) {
    return IFIT_E_NOT_ELLIPSOID;
  }
  *s_out = s;
  /* The inverse radii sqrt(e_j / s), in input units (times 2^-k, exact),
   * in t; their product. Then b = c - 2^k U z, A_inv = U diag(t) U^T. */
  float inv_volume = 1.0f;
  for (uint8_t j = 0; j < n; j++) {
    t[j] = ldexpf(sqrtf(e[j] / s), -k);
    inv_volume *= t[j];
  }
  ui = u;
  for (uint8_t i = 0; i < n; i++, ui += n) {
    out->b[i] = (float)c[i] - ldexpf(ifit_dot(ui, z, n), k);
    float y[3];  /* row i of U diag(t) */
    for (uint8_t j = 0; j < n; j++) {
      y[j] = ui[j] * t[j];
    }
    const float *uj = u;
    float *row = out->a_inv + 3 * i, *col = out->a_inv + i;  /* a_ij, a_ji */
    for (uint8_t j = 0; j <= i; j++, uj += n, col += 3) {
      const float a = ifit_dot(y, uj, n);
      *row++ = a;
      *col = a;  /* symmetric */
    }
  }
  /* the geometric mean of the radii; planar's z is scaled by it, not offset */
  const float radii = 1.0f / inv_volume;
  if (n == 3) {
    out->field = cube_root(radii);
  } else {
    out->field = sqrtf(radii);
    out->a_inv[8] = 1.0f / out->field;
  }
  return IFIT_OK;
}
