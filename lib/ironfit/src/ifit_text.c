/*
 * Number text for the protocol, compact: a float is scaled by powers of ten
 * as a 32-bit mantissa and a binary exponent (one multiply or divide by ten
 * a step, each rounded to 31 bits or more), so every conversion is within a
 * fraction of an ulp (the header gives the bounds) with 32-bit integer
 * arithmetic only: no float library calls, no 64-bit arithmetic.
 */
#include "ifit_text.h"

#include <math.h>
#include <string.h>

#include "ifit_pgm.h"

static uint8_t is_digit(char c) { return (uint8_t)(c >= '0' && c <= '9'); }

/* ---- integers ----------------------------------------------------------- */

/* Optional '-' (when neg) and at least `width` decimal digits of v, with a
 * '.' before the last `point` of them (none for 0), NUL-terminated; returns
 * the length. Digits are written backwards and then turned around: no
 * buffer of its own. */
static IFIT_NOINLINE uint8_t put_dec(char *buf, uint32_t v, uint8_t neg, uint8_t width,
                                     uint8_t point) {
  buf[0] = '-';
  char *lo = buf + neg, *hi = lo;
  uint8_t n = 0;  /* digits so far */
  do {
    if (n == point && n != 0u) {
      *hi++ = '.';
    }
    *hi++ = (char)('0' + (uint8_t)(v % 10u));
    v /= 10u;
    n++;
  } while (v != 0u || n < width);
  *hi = '\0';
  const uint8_t len = (uint8_t)(hi - buf);
  while (lo < --hi) {
    const char c = *lo;
    *lo++ = *hi;
    *hi = c;
  }
  return len;
}

uint8_t ifit_text_u32(char *buf, uint32_t v) { return put_dec(buf, v, 0, 1, 0); }

uint8_t ifit_text_i32(char *buf, int32_t v) {
  return put_dec(buf, v < 0 ? 0u - (uint32_t)v : (uint32_t)v, v < 0, 1, 0);
}

/* ---- m 2^e: a 32-bit mantissa, top bit set -------------------------------- */

typedef struct {
  uint32_t m;
  int16_t e;
} xf;

/* x = x 10^p, each step rounded to nearest: a relative error of at most
 * 3.8e-10 a step (the mantissa keeps 30.3 bits or more). Returns round(x)
 * as an integer, 0xFFFFFFFF for 2^31 or more. */
static IFIT_NOINLINE uint32_t xf_scale(xf *x, int8_t p) {
  uint32_t m = x->m;
  int16_t e = x->e;
  for (;; p = (int8_t)(p > 0 ? p - 1 : p + 1)) {
    while (!(m & 0x80000000ul)) {  /* normalised (m != 0) */
      m <<= 1;
      e--;
    }
    if (p == 0) {
      break;
    }
    if (p > 0) {  /* 10 x = (5 m / 8) 2^(e + 4) */
      const uint32_t t = m >> 3;
      m = t + (t << 2) + (uint8_t)(((uint8_t)m & 7u) * 5u + 4u) / 8u;
      e = (int16_t)(e + 4);
    } else {  /* x / 10 = (4 m / 5) 2^(e - 3) */
      const uint32_t q = m / 5u;
      const uint8_t r = (uint8_t)(m - (q + (q << 2)));
      m = (q << 2) + (uint8_t)(r * 4u + 2u) / 5u;
      e = (int16_t)(e - 3);
    }
  }
  x->m = m;
  x->e = e;
  if (e >= 0) {
    return 0xFFFFFFFFul;
  }
  while (++e < 0) {
    m >>= 1;  /* one bit more than the result */
  }
  return (m >> 1) + (m & 1u);
}

/* |v| as m 2^e for finite nonzero v, from its bits: 1.f 2^(E - 127) is
 * (2^31 + f 2^8) 2^(E - 158), a subnormal 0.f 2^-126 is f 2^8 2^-157
 * (normalised by xf_scale; the same m and e as frexpf would give). */
#if !defined(__BYTE_ORDER__) || __BYTE_ORDER__ != __ORDER_LITTLE_ENDIAN__
#error "ifit_text: xf_of reads a float's bytes little-endian"
#endif
static void xf_of(xf *x, float v) {
  uint8_t b[4];  /* f in b[0], b[1] and b[2]'s low 7 bits; E from b[2] and b[3] */
  memcpy(b, &v, sizeof b);
  const uint8_t be = (uint8_t)(b[3] << 1 | b[2] >> 7);
  const uint8_t m[4] = {0, b[0], b[1], (uint8_t)((b[2] & 0x7Fu) | (be != 0u ? 0x80u : 0u))};
  memcpy(&x->m, m, sizeof m);
  x->e = (int16_t)((be != 0u ? be : 1) - 158);
  (void)xf_scale(x, 0);
}

/* ---- float formatting --------------------------------------------------- */

/* Fixed point with `decimals` (0..6) digits after the point, or
 * scientific notation for SCI and for what fixed point cannot hold: one
 * path for both (the same special cases, one conversion). */
#define SCI 0xFFu
static IFIT_NOINLINE uint8_t put_float(char *buf, float v, uint8_t decimals) {
  static const char NAMES[] IFIT_FLASH = "0\0nan\0inf";
  uint32_t u;
  memcpy(&u, &v, sizeof u);
  const uint32_t a = u << 1;  /* the bits without the sign: 0 for a zero, 0xFF000000 or more
                                 for inf and nan */
  const uint8_t finite = a < 0xFF000000ul;
  const uint8_t neg = (u >> 31) != 0u && a != 0u && a <= 0xFF000000ul;  /* v < 0 */
  xf x;
  if (decimals != SCI && finite) {
    uint32_t q = 0;
    if (a != 0u) {
      xf_of(&x, v);
      q = xf_scale(&x, (int8_t)decimals);
    }
    if (q <= 0x80000000ul) {
      return put_dec(buf, q, neg && q != 0u, (uint8_t)(decimals + 1u), decimals);
    }
  }
  char *d = buf + neg;  /* the digits (or name); -0 and nan have no sign */
  buf[0] = '-';                /* overwritten by the first character when positive */
  if (a == 0u || !finite) {    /* "0", "nan", "inf", "-inf" */
    const uint8_t at = a == 0u ? 0u : a == 0xFF000000ul ? 6u : 2u;
    uint8_t n = 0;
    while ((d[n] = (char)ifit_flash_u8(&NAMES[at + n])) != '\0') {
      n++;
    }
    return (uint8_t)(d - buf + n);
  }
  xf_of(&x, v);
  /* floor(log10 |v|) or one off from |v| >= 2^(e + 31): 77 / 256 ~ log10(2)
   * (the offset keeps the sum positive, so the shift is a floor) */
  int8_t k = (int8_t)((int16_t)((uint16_t)((x.e + 31) * 77 + 256u * 150u) >> 8) - 150);
  uint32_t q = xf_scale(&x, (int8_t)(IFIT_TEXT_SCI_DIGITS - 1 - k));
  for (;;) {  /* one step more on the scaled value while q has not 9 digits */
    int8_t off;
    if (q < 100000000ul) {
      off = -1;
    } else if (q >= 1000000000ul) {
      off = 1;
    } else {
      break;
    }
    k = (int8_t)(k + off);
    q = xf_scale(&x, (int8_t)-off);
  }
  uint8_t n = put_dec(d, q, 0, 1, IFIT_TEXT_SCI_DIGITS - 1);  /* d.dddddddd */
  while (d[n - 1u] == '0') {
    n--;  /* trailing zeros of the fraction dropped (the first digit is not 0) */
  }
  n = (uint8_t)(n - (d[n - 1u] == '.'));
  d[n++] = 'e';
  d[n++] = k < 0 ? '-' : '+';
  const uint8_t mag = (uint8_t)(k < 0 ? -k : k);  /* at most 46: as a byte, no int32 of it */
  return (uint8_t)(d - buf + n + put_dec(d + n, mag, 0, 2, 0));
}

uint8_t ifit_text_sci(char *buf, float v) { return put_float(buf, v, SCI); }

uint8_t ifit_text_fixed(char *buf, float v, uint8_t decimals) {
  return put_float(buf, v, decimals > 6u ? 6u : decimals);
}

/* ---- parsing ------------------------------------------------------------ */

/* A decimal word: value = d 10^p. */
typedef struct {
  uint32_t d;  /* the leading significant digits, while they fit 32 bits */
  int16_t p;
  uint8_t nd;  /* significant digits in d */
} dec;

/* The digits at s into w (after a point when `point`): the end of them. */
static IFIT_NOINLINE const char *digits(const char *s, dec *w, uint8_t point) {
  for (; is_digit(*s); s++) {
    if (w->d > 429496728ul) {  /* ten times more and a digit: beyond 32 bits */
      w->p = (int16_t)(w->p + !point);  /* dropped: an integer digit still scales */
      continue;
    }
    w->nd = (uint8_t)(w->nd + (w->d != 0u || *s != '0'));  /* leading zeros only move the point */
    w->d = w->d * 10u + (uint8_t)(*s - '0');
    w->p = (int16_t)(w->p - point);
  }
  return s;
}

/* An optional sign: 1 for '-', and s moved past it. */
static uint8_t sign(const char **s) {
  const uint8_t neg = (uint8_t)(**s == '-');
  *s += neg || **s == '+';
  return neg;
}

/* Sign, digits, and (when `real`) a point and an exponent: 1 when the
 * whole word is such a number; the sign is returned in *neg. */
static IFIT_NOINLINE uint8_t scan(const char *s, dec *w, uint8_t real, uint8_t *neg) {
  memset(w, 0, sizeof *w);
  *neg = sign(&s);
  const char *at = s;
  s = digits(s, w, 0);
  uint8_t seen = s != at;
  if (real && *s == '.') {
    at = ++s;
    s = digits(s, w, 1);
    seen |= s != at;
  }
  if (real && seen && (*s | 0x20) == 'e') {
    s++;
    const uint8_t eneg = sign(&s);
    int16_t e = 0;
    at = s;
    for (; is_digit(*s); s++) {
      if (e <= 999) {
        e = (int16_t)(e * 10 + (*s - '0'));
      }
    }
    seen = s != at;
    if (e > 999) {
      e = 999;  /* beyond: over- or underflow */
    }
    w->p = (int16_t)(eneg ? w->p - e : w->p + e);
  }
  return (uint8_t)(seen && *s == '\0');
}

uint8_t ifit_text_parse_int(const char *s, int32_t lo, int32_t hi, int32_t *out) {
  dec w;
  uint8_t neg;
  if (!scan(s, &w, 0, &neg) || w.p != 0 || w.d > 0x7FFFFFFFul + neg) {
    return 0;
  }
  const int32_t v = neg ? (int32_t)(0u - w.d) : (int32_t)w.d;  /* -2^31 wraps to itself */
  if (v < lo || v > hi) {
    return 0;
  }
  *out = v;
  return 1;
}

uint8_t ifit_text_parse_f32(const char *s, float *out) {
  dec w;
  uint8_t neg;
  if (!scan(s, &w, 1, &neg)) {
    return 0;
  }
  float f = 0.0f;
  const int16_t mag = (int16_t)(w.p + w.nd - 1);  /* floor(log10 |value|) */
  if (w.d != 0u && mag > 38) {
    return 0;
  }
  if (w.d != 0u && mag >= -38) {
    xf x = {w.d, 0};
    (void)xf_scale(&x, (int8_t)w.p);  /* normalises too */
    f = ldexpf((float)x.m, x.e);  /* rounded to 24 bits by the conversion */
    uint32_t u;  /* f >= 0: its bits order as it does */
    memcpy(&u, &f, sizeof u);
    if (u > 0x7F7FFFFFul) {  /* > FLT_MAX */
      return 0;
    }
    if (u < 0x00800000ul) {  /* < FLT_MIN: below the smallest normal, zero */
      f = 0.0f;
    }
  }
  *out = neg ? -f : f;
  return 1;
}
