/*
 * 96-bit two's complement helpers: the exact arithmetic behind the moment
 * sums (add, shift to a centre) and their single rounding to float. An
 * ifit_i96 is 12 bytes, least significant first (ifit_i96.h checks the
 * byte order); every operation is one loop over them, modulo 2^96.
 */
#include "ifit_i96.h"

#include <math.h>

#include "ifit_pgm.h"

#define I96_BYTES 12

void ifit_i96_load(ifit_i96 *r, const void *src, uint8_t width, uint8_t is_signed) {
  const uint8_t *s = (const uint8_t *)src;
  uint8_t *d = (uint8_t *)r->w;
  const uint8_t fill = (uint8_t)(is_signed && (s[width - 1] & 0x80u) ? 0xFFu : 0u);
  for (uint8_t i = 0; i < I96_BYTES; i++) {
    *d++ = i < width ? *s++ : fill;
  }
}

void ifit_i96_add_bytes(void *acc, const void *x, uint8_t width) {
  uint8_t *a = (uint8_t *)acc;
  const uint8_t *b = (const uint8_t *)x;
  uint16_t sum = 0;  /* byte sum plus the carry in its high byte */
  for (uint8_t i = 0; i < width; i++) {
    sum = (uint16_t)(sum + a[i] + b[i]);
    a[i] = (uint8_t)sum;
    sum >>= 8;
  }
}

void ifit_i96_add_i64(ifit_i96 *acc, int64_t v) {
  ifit_i96 x;
  ifit_i96_load(&x, &v, 8, 1);
  ifit_i96_add_bytes(acc, &x, I96_BYTES);
}

/* Out of line (ifit_i96.h). Next to libgcc's multiply (IFIT_NEAR_FP): a
 * 2-byte jump to it. */
IFIT_NEAR_FP IFIT_NOINLINE uint32_t ifit_mul16(uint16_t a, uint16_t b) {
  return (uint32_t)a * b;
}

void ifit_i96_mul_add(ifit_i96 *acc, const ifit_i96 *x, int32_t t) {
  IFIT_SAVES("r8");
  /* Modulo 2^96 a two's complement x times |t| is x|t|: multiply the bytes
   * by the magnitude and add them, or for t < 0 add the complement and 1,
   * in the same pass. */
  const uint8_t neg = t < 0;
  const uint8_t flip = (uint8_t)-neg;
  const uint16_t mag = (uint16_t)(neg ? -t : t);
  const uint8_t *b = (const uint8_t *)x->w;
  uint8_t *a = (uint8_t *)acc->w;
  uint32_t prod = 0;  /* product so far, shifted down by the bytes done */
  uint16_t sum = neg;
  for (uint8_t i = 0; i < I96_BYTES; i++) {
    prod += ifit_mul16(b[i], mag);
    sum = (uint16_t)(sum + a[i] + (uint8_t)((uint8_t)prod ^ flip));
    a[i] = (uint8_t)sum;
    sum >>= 8;
    prod >>= 8;
  }
}

uint8_t ifit_i96_is_zero(const ifit_i96 *v) {
  const uint8_t *b = (const uint8_t *)v->w;
  uint8_t any = 0;
  for (uint8_t i = 0; i < I96_BYTES; i++) {
    any |= b[i];
  }
  return any == 0;
}

/* Magnitude of v as 12 unsigned bytes; returns 1 if v < 0. */
IFIT_AFTER_FP static uint8_t magnitude(const ifit_i96 *v, uint8_t m[I96_BYTES]) {
  const uint8_t *b = (const uint8_t *)v->w;
  const uint8_t neg = (uint8_t)(b[I96_BYTES - 1] >> 7);
  const uint8_t flip = (uint8_t)-neg;
  uint16_t sum = neg;  /* -v = ~v + 1 */
  for (uint8_t i = 0; i < I96_BYTES; i++) {
    sum = (uint16_t)(sum + (uint8_t)(*b++ ^ flip));
    *m++ = (uint8_t)sum;
    sum >>= 8;
  }
  return neg;
}

float ifit_i96_to_float(const ifit_i96 *v) {
  uint8_t m[I96_BYTES];
  const uint8_t neg = magnitude(v, m);
  int8_t top = I96_BYTES - 1;
  while (m[top] == 0) {
    if (--top < 0) {
      return 0.0f;
    }
  }
  /* u = the four bytes from the top one down (zeros below byte 0), next =
   * the byte under them, sticky = whether anything below is nonzero. */
  uint32_t u = 0;
  uint8_t next = 0, sticky = 0;
  for (int8_t i = 0; i <= top; i++) {
    sticky |= next;
    next = (uint8_t)u;
    u = (u >> 8) | ((uint32_t)m[i] << 24);
  }
  int8_t e = (int8_t)(8 * (top - 3));  /* value = u 2^e + the rest */
  while (!(u & 0x80000000u)) {  /* at most 7 steps: the top byte is nonzero */
    u = (u << 1) | (next >> 7);
    next = (uint8_t)(next << 1);
    e--;
  }
  /* u has its top bit set: the conversion rounds it to 24 bits (nearest,
   * ties to even), and bit 0 set for any nonzero bit below u (sticky)
   * makes that the rounding of the whole value. */
  const float f = ldexpf((float)(u | ((next | sticky) != 0)), e);
  return neg ? -f : f;
}

uint8_t ifit_i96_to_dec(const ifit_i96 *v, char *buf) {
  if (v == NULL || buf == NULL) {
    return 0;
  }
  uint8_t m[I96_BYTES];
  const uint8_t neg = magnitude(v, m);
  /* Digits by long division by 10 from the top byte (remainder * 256 +
   * byte stays below 2560), least significant first, from the end of buf
   * down; then the text moved to its start. */
  char *p = buf + IFIT_I96_DEC_SIZE - 1;
  *p = '\0';
  uint8_t nonzero;
  do {
    uint16_t rem = 0;
    nonzero = 0;
    for (uint8_t i = I96_BYTES; i-- > 0;) {
      const uint16_t cur = (uint16_t)(rem << 8 | m[i]);
      m[i] = (uint8_t)(cur / 10u);
      rem = cur % 10u;
      nonzero |= m[i];
    }
    *--p = (char)('0' + rem);
  } while (nonzero);
  if (neg) {
    *--p = '-';
  }
  uint8_t len = 0;
  while ((buf[len] = p[len]) != '\0') {  /* forward: p >= buf */
    len++;
  }
  return len;
}
