/*
 * Small float32 kernels: Cholesky, triangular solves, cyclic Jacobi, and
 * inverse iteration for one eigenvector. Written for flash on the AVR,
 * where every float operation is a library call with its operands shuffled
 * through registers: rows of packed storage are walked by pointer, and the
 * inner loops are the two helpers ifit_dot and ifit_axpy, not copies of
 * them.
 */
#include "ifit_linalg.h"

#include <float.h>
#include <math.h>
#include <stddef.h>
#include <string.h>

#include "ifit_pgm.h"

/* The helpers below are IFIT_NOINLINE: with -flto avr-gcc would copy each
 * into every caller, which costs more flash than the calls (measured). */

IFIT_AFTER_FP uint8_t ifit_finite(const float *x, uint8_t n) {
  while (n--) {
    if (!isfinite(*x++)) {
      return 0;
    }
  }
  return 1;
}

IFIT_NEAR_FP IFIT_NOINLINE uint8_t ifit_positive(float x) {
  return x > 0.0f;
}

IFIT_NOINLINE float ifit_max(float lo, float x) {
  /* Non-negative floats order as their bits, up to +inf's 0x7F800000;
   * a negative x or a NaN has more (or its sign bit): never above lo. */
  uint32_t l, u;
  memcpy(&l, &lo, sizeof l);
  memcpy(&u, &x, sizeof u);
  if (u > l && u <= 0x7F800000ul) {
    l = u;
  }
  memcpy(&lo, &l, sizeof lo);
  return lo;
}

IFIT_AFTER_FP IFIT_NOINLINE uint8_t ifit_exp_bits(float x) {
  uint32_t b;
  memcpy(&b, &x, sizeof b);
  return (uint8_t)((uint8_t)(b >> 24) << 1 | (uint8_t)(b >> 16) >> 7);
}

IFIT_NEAR_FP IFIT_NOINLINE float ifit_sum3(const float *a, uint8_t mid, uint8_t dim) {
  return a[0] + a[mid] + (dim == 3 ? a[5] : 0.0f);
}

IFIT_NEAR_FP IFIT_NOINLINE uint8_t ifit_pk(uint8_t i, uint8_t j) {
  return i >= j ? IFIT_PK(i, j) : IFIT_PK(j, i);
}

IFIT_NEAR_FP float ifit_dot(const float *a, const float *b, uint8_t n) {
  float s = 0.0f;
  while (n--) {
    s += *a++ * *b++;
  }
  return s;
}

IFIT_NEAR_FP IFIT_NOINLINE void ifit_axpy(float *y, const float *x, float a, uint8_t n) {
  IFIT_SAVES("r12", "r13", "r17");
  while (n--) {
    *y++ += a * *x++;
  }
}


IFIT_NEAR_FP uint8_t ifit_chol_cols(float *a, uint8_t n, uint8_t from, uint8_t to) {
  float *rj = a + IFIT_PK(from, 0);  /* row j */
  for (uint8_t j = from; j < to; j++) {
    float *ri = rj;
    float inv = 0.0f;
    for (uint8_t i = j; i < n; i++) {
      float s = ri[j] - ifit_dot(ri, rj, j);
      if (i == j) {
        if (!ifit_positive(s)) {  /* also catches NaN */
          return 0;
        }
        s = sqrtf(s);
        inv = 1.0f / s;
      } else {
        s *= inv;
      }
      ri[j] = s;
      ri += i + 1;
    }
    rj += j + 1;
  }
  return 1;
}

/* &a(i, j) of the packed symmetric a, in either order. */
IFIT_NEAR_FP IFIT_NOINLINE static float *elem(float *a, uint8_t i, uint8_t j) {
  return a + ifit_pk(i, j);
}

IFIT_NEAR_FP void ifit_tri_solve_dir(const float *l, uint8_t n, float *b, uint8_t off, uint8_t passes) {
  /* Forward: row i of L against the x_j found so far. Back substitution is
   * column-oriented: once x_i is known, row i of L (column i of L^T) is
   * taken out of the equations above it. */
  const uint8_t m = (uint8_t)(n - off);
  for (uint8_t transposed = 0; transposed < 2; transposed++, passes >>= 1) {
    if (!(passes & 1u)) {
      continue;
    }
    for (uint8_t step = 0; step < m; step++) {
      const uint8_t i = transposed ? (uint8_t)(m - 1u - step) : step;
      const float *ri = elem((float *)l, (uint8_t)(off + i), off);  /* row off + i from column off */
      float *bi = b + i;
      if (!transposed) {
        *bi -= ifit_dot(ri, b, i);
      }
      *bi /= ri[i];
      if (transposed) {
        ifit_axpy(b, ri, -*bi, i);
      }
    }
  }
}

IFIT_NEAR_FP float ifit_sym_norm2(const float *a, uint8_t n, uint8_t off_only) {
  float s = 0.0f;
  for (uint8_t i = 0; i < n; i++) {
    for (uint8_t j = 0; j <= i; j++) {
      const float x = *a++, x2 = x * x;
      if (i != j) {
        s += x2 + x2;  /* = 2 x^2 exactly */
      } else if (!off_only) {
        s += x2;
      }
    }
  }
  return s;
}

/* (x, y) <- (c x - s y, s x + c y), cs = {c, s} */
IFIT_NEAR_FP IFIT_NOINLINE static void rotate(float *x, float *y, const float cs[2]) {
  const float a = *x, b = *y;
  *x = cs[0] * a - cs[1] * b;
  *y = cs[1] * a + cs[0] * b;
}

/* The Jacobi rotation in the (p, q) plane, q > p, that zeroes a_qp; its
 * columns also rotate v if v is not NULL. */
IFIT_NEAR_FP IFIT_NOINLINE static void jacobi_rotate(float *a, float *v, uint8_t n, uint8_t p, uint8_t q) {
  float *app = elem(a, p, p), *aqq = elem(a, q, q), *aqp = elem(a, q, p);
  /* t = tan of the angle that zeroes a_qp, the smaller root of
   * t^2 + 2 theta t - 1 = 0 with theta = d / h: h / (|d| + sqrt(d^2 + h^2)),
   * signed like d (Numerical Recipes' root, without dividing by x first;
   * the squares stay far from overflow for the fit's matrices). */
  const float x = *aqp, h = x + x, d = *aqq - *app;
  float t = h / (fabsf(d) + sqrtf(d * d + h * h));
  if (signbit(d)) {
    t = -t;
  }
  float cs[2];
  cs[0] = 1.0f / sqrtf(t * t + 1.0f);
  cs[1] = t * cs[0];
  t *= x;
  *app -= t;
  *aqq += t;
  *aqp = 0.0f;
  for (uint8_t r = 0; r < n; r++) {
    if (r != p && r != q) {
      rotate(elem(a, r, p), elem(a, r, q), cs);
    }
    if (v != NULL) {
      rotate(v + p, v + q, cs);
      v += n;  /* row r + 1 of v */
    }
  }
}

IFIT_NEAR_FP uint8_t ifit_jacobi(float *a, float *v, uint8_t n, float tol2) {
  IFIT_SAVES("r8");  /* closes the gap r8 in r4..r17 (see ifit_pgm.h) */
  /* Rotations keep the Frobenius norm, so the target is fixed; an entry
   * whose square is below target / 32 is skipped, which ends the sweeps
   * once all are (n <= 6: at most 30 of them, so their squares then sum to
   * less than the target). */
  const float target = tol2 * ifit_sym_norm2(a, n, 0);
  const float skip2 = target * 0.03125f;
  if (v != NULL) {
    memset(v, 0, (size_t)(n * n) * sizeof *v);
    for (float *d = v; d < v + n * n; d += n + 1) {
      *d = 1.0f;
    }
  }
  for (uint8_t sweep = 0; sweep < IFIT_JACOBI_SWEEPS; sweep++) {
    if (ifit_sym_norm2(a, n, 1) <= target) {
      return 1;
    }
    const float *aqp = a;  /* walks the packed rows: a(q, p) */
    for (uint8_t q = 0; q < n; q++, aqp++) {
      for (uint8_t p = 0; p < q; p++, aqp++) {
        if (*aqp * *aqp > skip2) {
          jacobi_rotate(a, v, n, p, q);
        }
      }
    }
  }
  return 0;
}

uint8_t ifit_top_eigvec(float *k, uint8_t n, float mu_bound, float *w) {
  /* B = mu_bound I - K = k + mu_bound I is positive definite; each solve
   * with B shrinks the other eigen-components against this one by
   * (mu_bound - mu) / (mu_bound - mu_i), and the solution of a unit vector
   * grows towards 1 / (mu_bound - mu): iterate until that growth settles. */
  float *b = k;
  for (uint8_t i = 0; i < n; i++) {
    *b += mu_bound;
    b += i + 2;  /* the next diagonal entry */
  }
  if (!ifit_chol(k, n)) {
    return 0;
  }
  /* A start with no special direction (its length does not matter);
   * rounding alone would rescue one orthogonal to the answer within the
   * iterations allowed. */
  static const int8_t START[IFIT_NMAX] IFIT_FLASH = {5, -3, 4, -2, 3, 1};
  for (uint8_t i = 0; i < n; i++) {
    w[i] = (float)ifit_flash_i8(&START[i]);
  }
  float growth = 0.0f;
  for (uint8_t iter = 0; iter < IFIT_INVERSE_ITERATIONS; iter++) {
    ifit_llt_solve(k, n, w, 0);
    const float len = sqrtf(ifit_dot(w, w, n));
    if (!(ifit_positive(len) && len <= FLT_MAX)) {
      return 0;
    }
    const float inv = 1.0f / len;
    for (float *wi = w; wi < w + n; wi++) {
      *wi *= inv;
    }
    if (fabsf(len - growth) <= IFIT_INVERSE_SETTLED * len) {
      break;
    }
    growth = len;
  }
  return 1;  /* settled, or a gap so small the vector is as good as the data allow */
}
