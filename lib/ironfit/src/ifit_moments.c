/*
 * Exact moment sums of int16 samples (docs/MODELS.md, "Moment sums").
 *
 * Each sample adds its 35 monomials x^a y^b z^c (a + b + c <= 4) to integer
 * sums wide enough for 65,535 samples of |v| <= 32768: int32 for degree 1,
 * int64 for degrees 2 and 3, 96 bits for degree 4. Integer sums do not
 * depend on the order of the samples and merge by adding.
 */
#include "ifit_moments_int.h"

#include <stddef.h>

#include "ifit_i96.h"
#include "ifit_pgm.h"

/* Number of sums of degree below d (d = 0..4) and triangular numbers
 * k (k + 1) / 2 (k = 0..5; degree d holds TRIANGLE[d + 1] sums), as
 * tables: divisions are slow on AVR. */
static const uint8_t DEGREE_OFFSET[5] IFIT_FLASH = {0, 1, 4, 10, 20};
static const uint8_t TRIANGLE[6] IFIT_FLASH = {0, 1, 3, 6, 10, 15};

uint8_t ifit_mom_degree(uint8_t index) {
  uint8_t d = 0;
  while (d < 4 && index >= ifit_flash_u8(&DEGREE_OFFSET[d + 1])) {
    d++;
  }
  return d;
}

uint8_t ifit_mom_index(uint8_t a, uint8_t b, uint8_t c) {
  /* Within degree d the order is a descending, then b descending: the
   * groups with a larger power of x hold 1 + 2 + ... + (d - a) sums. */
  const uint8_t d = (uint8_t)(a + b + c);
  const uint8_t k = (uint8_t)(d - a);
  return (uint8_t)(ifit_flash_u8(&DEGREE_OFFSET[d]) + ifit_flash_u8(&TRIANGLE[k]) + (k - b));
}

ifit_status ifit_mom_exponent(uint8_t index, uint8_t abc[3]) {
  if (abc == NULL) {
    return IFIT_E_BAD_ARG;
  }
  abc[0] = abc[1] = abc[2] = 0;
  if (index >= IFIT_MOM_COUNT) {
    return IFIT_E_BAD_ARG;
  }
  /* degree d: the sums before it are 1 + 3 + ... ; then within it the
   * group k = d - a holds k + 1 sums */
  uint8_t d = 0, pos = index;
  while (pos >= ifit_flash_u8(&TRIANGLE[d + 1])) {
    pos = (uint8_t)(pos - ifit_flash_u8(&TRIANGLE[d + 1]));
    d++;
  }
  uint8_t k = 0;
  while (pos > k) {
    pos = (uint8_t)(pos - (k + 1));
    k++;
  }
  abc[0] = (uint8_t)(d - k);
  abc[1] = (uint8_t)(k - pos);
  abc[2] = pos;
  return IFIT_OK;
}

void ifit_mom_init(ifit_moments *m) {
  if (m == NULL) {
    return;
  }
  unsigned char *p = (unsigned char *)m;
  for (size_t i = 0; i < sizeof *m; i++) {
    p[i] = 0;
  }
}

/* The AVR assembly update (ifit_moments_avr.S) and the Python binding rely
 * on this layout; a mismatch fails the build here. */
typedef char ifit_mom_layout_check[(offsetof(ifit_moments, s1) == 4 &&
                                    offsetof(ifit_moments, s2) == 16 &&
                                    offsetof(ifit_moments, s3) == 64 &&
                                    offsetof(ifit_moments, s4) == 144) ? 1 : -1];

#ifndef IFIT_MOM_ACCUMULATE_EXTERNAL
void ifit_mom_accumulate(ifit_moments *m, int16_t x, int16_t y, int16_t z) {
  /* Degree 2 in int32 (|product| <= 2^30); degrees 3 and 4 as products of
   * those (<= 2^45 and 2^60), all exact. Written out in full: the fastest
   * C on AVR (about 15,000 cycles), which an assembly version replaces. */
  const int32_t xx = (int32_t)x * x, xy = (int32_t)x * y, xz = (int32_t)x * z;
  const int32_t yy = (int32_t)y * y, yz = (int32_t)y * z, zz = (int32_t)z * z;
  m->n++;
  m->s1[0] += x;
  m->s1[1] += y;
  m->s1[2] += z;
  m->s2[0] += xx;
  m->s2[1] += xy;
  m->s2[2] += xz;
  m->s2[3] += yy;
  m->s2[4] += yz;
  m->s2[5] += zz;
  m->s3[0] += (int64_t)xx * x;
  m->s3[1] += (int64_t)xx * y;
  m->s3[2] += (int64_t)xx * z;
  m->s3[3] += (int64_t)xy * y;
  m->s3[4] += (int64_t)xy * z;
  m->s3[5] += (int64_t)xz * z;
  m->s3[6] += (int64_t)yy * y;
  m->s3[7] += (int64_t)yy * z;
  m->s3[8] += (int64_t)yz * z;
  m->s3[9] += (int64_t)zz * z;
  ifit_i96_add_i64(&m->s4[0], (int64_t)xx * xx);
  ifit_i96_add_i64(&m->s4[1], (int64_t)xx * xy);
  ifit_i96_add_i64(&m->s4[2], (int64_t)xx * xz);
  ifit_i96_add_i64(&m->s4[3], (int64_t)xx * yy);
  ifit_i96_add_i64(&m->s4[4], (int64_t)xx * yz);
  ifit_i96_add_i64(&m->s4[5], (int64_t)xx * zz);
  ifit_i96_add_i64(&m->s4[6], (int64_t)xy * yy);
  ifit_i96_add_i64(&m->s4[7], (int64_t)xy * yz);
  ifit_i96_add_i64(&m->s4[8], (int64_t)xy * zz);
  ifit_i96_add_i64(&m->s4[9], (int64_t)xz * zz);
  ifit_i96_add_i64(&m->s4[10], (int64_t)yy * yy);
  ifit_i96_add_i64(&m->s4[11], (int64_t)yy * yz);
  ifit_i96_add_i64(&m->s4[12], (int64_t)yy * zz);
  ifit_i96_add_i64(&m->s4[13], (int64_t)yz * zz);
  ifit_i96_add_i64(&m->s4[14], (int64_t)zz * zz);
}
#endif

ifit_status ifit_mom_add(ifit_moments *m, int16_t x, int16_t y, int16_t z) {
  if (m == NULL) {
    return IFIT_E_BAD_ARG;
  }
  if (m->n >= IFIT_MOM_MAX_N) {
    m->refused = 1;
    return IFIT_E_OVERFLOW;
  }
  ifit_mom_accumulate(m, x, y, z);
  return IFIT_OK;
}

/* Where sum number `index` (0..34) is stored and its width in bytes: n
 * (unsigned), then s1, s2 + s3 (one run of int64) and s4, so the byte offset
 * is width * index less a constant per run (the layout checked above). */
static uint8_t *sum_field(const ifit_moments *m, uint8_t index, uint8_t *width) {
  uint8_t w = 12, less = 96;
  if (index < 20) {
    w = 8, less = 16;
  }
  if (index < 4) {
    w = index ? 4 : 2, less = 0;
  }
  *width = w;
  return (uint8_t *)m + (uint16_t)(w * index - less);
}

ifit_status ifit_mom_merge(ifit_moments *dst, const ifit_moments *src) {
  if (dst == NULL || src == NULL) {
    return IFIT_E_BAD_ARG;
  }
  /* With at most 65,535 samples in total every sum stays in range. */
  if (src->refused || (uint32_t)dst->n + src->n > IFIT_MOM_MAX_N) {
    dst->refused = 1;
    return IFIT_E_OVERFLOW;
  }
  for (uint8_t i = 0; i < IFIT_MOM_COUNT; i++) {
    uint8_t width;
    uint8_t *d = sum_field(dst, i, &width);
    ifit_i96_add_bytes(d, sum_field(src, i, &width), width);
  }
  return IFIT_OK;
}

/* Sum number `index` (checked by the caller) as 96 bits. */
static void get_sum(const ifit_moments *m, uint8_t index, ifit_i96 *out) {
  uint8_t width;
  const uint8_t *p = sum_field(m, index, &width);
  ifit_i96_load(out, p, width, index != 0);
}

ifit_status ifit_mom_get(const ifit_moments *m, uint8_t index, ifit_i96 *out) {
  if (out == NULL) {
    return IFIT_E_BAD_ARG;
  }
  if (m == NULL || index >= IFIT_MOM_COUNT) {
    out->w[0] = out->w[1] = out->w[2] = 0;
    return IFIT_E_BAD_ARG;
  }
  get_sum(m, index, out);
  return IFIT_OK;
}

int16_t ifit_mom_rounded_mean(int32_t s, uint16_t n) {
  /* floor(|s| / n + 1/2) = floor((2 |s| + n) / 2n): |s| < 2^31, so no overflow */
  const uint32_t mag = s < 0 ? (uint32_t)0u - (uint32_t)s : (uint32_t)s;
  const int32_t q = (int32_t)((2u * mag + n) / (2u * (uint32_t)n));
  return (int16_t)(s < 0 ? -q : q);
}

/* Out of line: inlined into ifit_mom_centre, its spill slots would sit
 * above the 420 bytes of sums, past the AVR's 63-byte reach of Y + d (8
 * bytes of address arithmetic per access). */
IFIT_NOINLINE void ifit_mom_centred_sums(const ifit_moments *m, const int16_t c[3],
                                         ifit_i96 s[IFIT_MOM_COUNT]) {
  ifit_i96 *si = s;
  for (uint8_t i = 0; i < IFIT_MOM_COUNT; i++) {
    get_sum(m, i, si++);
  }
  /* Translate by t = -c along each axis with the Taylor shift: round r
   * (1..4) adds t S[.., a - 1, ..] to every S[.., a, ..] with a >= r, higher
   * powers first (reverse canonical order), so S'[a] = sum_i C(a, i)
   * t^(a-i) S[i] on every line of sums at once. |v - c| <= 65535, so every
   * intermediate is below 2^80 in magnitude.
   * Sum i = DEGREE_OFFSET[d] + TRIANGLE[k] + pos holds x^(d-k) y^(k-pos)
   * z^pos (ifit_mom_index), so one power less of x, y or z is the sum
   * tri = TRIANGLE[d] (the sums of degree d - 1), tri + k, tri + k + 1
   * before it; walking the sums down in that (d, k, pos) order needs no
   * index to exponent conversion. */
  for (uint8_t axis = 0; axis < 3; axis++) {
    const int32_t t = -(int32_t)c[axis];
    for (uint8_t r = 1; t != 0 && r <= 4; r++) {
      ifit_i96 *si = s + IFIT_MOM_COUNT;
      uint8_t tri = 15;  /* the sums of degree d: (d + 1) (d + 2) / 2 */
      for (uint8_t d = 5; d-- > 0;) {
        tri = (uint8_t)(tri - d - 1u);  /* now those of degree d - 1 */
        for (uint8_t k = (uint8_t)(d + 1); k-- > 0;) {
          for (uint8_t pos = (uint8_t)(k + 1); pos-- > 0;) {
            si--;
            const uint8_t e[3] = {(uint8_t)(d - k), (uint8_t)(k - pos), pos};
            if (e[axis] >= r) {
              const uint8_t back = (uint8_t)(tri + (axis ? k + axis - 1u : 0u));
              ifit_i96_mul_add(si, si - back, t);
            }
          }
        }
      }
    }
  }
}

/* The 420 bytes of exact sums live only in this frame, which is gone
 * before the float solve needs its own stack. */
void ifit_mom_centre(const ifit_moments *m, ifit_centred *out) {
  IFIT_SAVES("r8", "r9");  /* closes the gap in r2..r17 (see ifit_pgm.h) */
  ifit_i96 s[IFIT_MOM_COUNT];
  out->n = m->n;
  out->noise_var = 0.0f;  /* the moments as they are */
  for (uint8_t i = 0; i < 3; i++) {
    out->c[i] = ifit_mom_rounded_mean(m->s1[i], m->n);
  }
  ifit_mom_centred_sums(m, out->c, s);
  const float n = (float)m->n;
  const ifit_i96 *si = s;
  for (float *mu = out->mu; mu < out->mu + IFIT_MOM_COUNT; mu++) {
    *mu = ifit_i96_to_float(si++) / n;
  }
}
