/*
 * Direction bins (docs/MODELS.md, "Direction bins"): 6 latitude bands of
 * equal height in z / |h| (equal area) times 12 azimuth sectors of 30
 * degrees. Decided by comparisons instead of asinf / atan2f (about 2,900
 * cycles each on AVR): bands by z^2 against |h|^2, sectors by the quadrant
 * and two slopes, so the edges on the axes and at |z| / |h| = 1/3, 2/3 are
 * exact for exactly representable inputs.
 */
#include <math.h>
#include <string.h>

#include "ifit_linalg.h"
#include "ironfit.h"

#define SQRT3 1.7320508f  /* tan 60 = 1 / tan 30 */

/* Sector j holds 30 j <= atan2(y, x) < 30 (j + 1) degrees in [0, 360);
 * x = y = 0 is sector 0. Turned by -90 degrees per quadrant until x > 0,
 * y >= 0 (an angle in [0, 90)), then two slopes split the quadrant. The
 * signs are tested on the bits (x, y finite): x > 0 when they are a
 * positive int32, y >= 0 when they are at most those of -0. */
static uint8_t sector_of(float x, float y) {
  uint32_t ux, uy;
  memcpy(&ux, &x, sizeof ux);
  memcpy(&uy, &y, sizeof uy);
  uint8_t quadrant = 0;
  while (!((int32_t)ux > 0 && uy <= 0x80000000ul)) {
    if (++quadrant == 4) {
      return 0;  /* x = y = 0 */
    }
    const uint32_t t = ux;
    ux = uy;
    uy = t ^ 0x80000000ul;  /* -x */
  }
  memcpy(&x, &ux, sizeof x);
  memcpy(&y, &uy, sizeof y);
  /* angle >= 30 iff y >= x tan 30, >= 60 iff y >= x tan 60 */
  return (uint8_t)(3 * quadrant + (SQRT3 * y >= x) + (y >= SQRT3 * x));
}

/* The bin of v, given that its squares (times 144) neither overflow nor
 * underflow: no scaling needed, so the result is the bin of any v 2^k. */
static uint8_t bin_of(const float v[3]) {
  const float r2 = ifit_dot(v, v, 3);
  if (!ifit_positive(r2)) {
    return IFIT_COV_NO_BIN;  /* the zero vector */
  }
  /* Band k holds -1 + k/3 <= t < -1 + (k+1)/3, t = z / |h|; t = 1 in band
   * 5: (3 t)^2 |h|^2 = 9 z^2 against |h|^2 and 4 |h|^2. */
  const float z9 = 9.0f * v[2] * v[2];
  uint32_t uz;
  memcpy(&uz, &v[2], sizeof uz);
  const uint8_t up = uz <= 0x80000000ul;  /* z >= 0, -0 too (the bits of finite z) */
  uint8_t band = up ? 3 : 2;
  float edge = r2;  /* then 4 |h|^2 (exact) */
  for (uint8_t k = 0; k < 2; k++) {
    if (up) {
      band = (uint8_t)(band + (z9 >= edge));
    } else {
      band = (uint8_t)(band - (z9 > edge));
    }
    edge *= 4.0f;
  }
  return (uint8_t)(IFIT_COV_SECTORS * band + sector_of(v[0], v[1]));
}

uint8_t ifit_cov_bin(const float h[3]) {
  if (h == NULL || !ifit_finite(h, 3)) {
    return IFIT_COV_NO_BIN;
  }
  /* Bring huge or tiny vectors to a safe range by an exact power of two, so
   * the squares neither overflow nor underflow. */
  float big = 0.0f;
  for (uint8_t i = 0; i < 3; i++) {
    big = fmaxf(big, fabsf(h[i]));
  }
  int e;
  (void)frexpf(big, &e);
  float v[3];
  for (uint8_t i = 0; i < 3; i++) {
    v[i] = ldexpf(h[i], -e);
  }
  return bin_of(v);
}

static uint8_t mark(ifit_cov *c, uint8_t bin) {
  if (c == NULL || bin == IFIT_COV_NO_BIN) {
    return IFIT_COV_NO_BIN;
  }
  c->bits[bin >> 3] |= (uint8_t)(1u << (bin & 7u));
  return bin;
}

uint8_t ifit_cov_add_counts(ifit_cov *c, const int32_t h[3]) {
  /* Whole numbers: a nonzero one is at least 1 and an int32 below 2^31,
   * so 144 h^2 stays well inside the float range: the bin is that of
   * ifit_cov_bin() on the same values, without its scaling. */
  float v[3];
  for (uint8_t i = 0; i < 3; i++) {
    v[i] = (float)h[i];
  }
  return mark(c, bin_of(v));
}

void ifit_cov_init(ifit_cov *c) {
  if (c == NULL) {
    return;
  }
  for (uint8_t i = 0; i < sizeof c->bits; i++) {
    c->bits[i] = 0;
  }
}

uint8_t ifit_cov_add(ifit_cov *c, const float h[3]) { return mark(c, ifit_cov_bin(h)); }

static uint8_t hit(const ifit_cov *c, uint8_t bin) {
  return (uint8_t)((c->bits[bin >> 3] >> (bin & 7u)) & 1u);
}

/* Bins hit, or with `sectors` the azimuth sectors with a bin hit: each
 * bin, or each sector with the bins of every band in it. */
static uint8_t hits(const ifit_cov *c, uint8_t sectors) {
  uint8_t n = 0;
  if (c != NULL) {
    const uint8_t step = sectors ? IFIT_COV_SECTORS : IFIT_COV_BINS;
    for (uint8_t s = 0; s < step; s++) {
      uint8_t any = 0;
      for (uint8_t bin = s; bin < IFIT_COV_BINS; bin = (uint8_t)(bin + step)) {
        any |= hit(c, bin);
      }
      n = (uint8_t)(n + any);
    }
  }
  return n;
}

uint8_t ifit_cov_count(const ifit_cov *c) {
  return hits(c, 0);
}

uint8_t ifit_cov_sector_count(const ifit_cov *c) {
  return hits(c, 1);
}

float ifit_cov_fraction(const ifit_cov *c, ifit_model model) {
  const uint8_t planar = model == IFIT_MODEL_PLANAR;
  return (float)hits(c, planar) / (planar ? (float)IFIT_COV_SECTORS : (float)IFIT_COV_BINS);
}
