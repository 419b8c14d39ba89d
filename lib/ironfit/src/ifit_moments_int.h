/*
 * Internal interface of the moment sums: the per-sample update (so an AVR
 * assembly version can replace the C one) and the exact shift to the centre
 * that every fit starts from.
 */
#ifndef IFIT_MOMENTS_INT_H
#define IFIT_MOMENTS_INT_H

#include "ironfit.h"

#ifdef __cplusplus
extern "C" {
#endif

/* The per-sample update: n += 1 and every sum += its monomial of (x, y, z).
 * No checks (ifit_mom_add does them). Defining IFIT_MOM_ACCUMULATE_EXTERNAL
 * removes the C version so an assembly one with the same name and the
 * ifit_moments layout of ironfit.h (n at 0, s1 at 4, s2 at 16, s3 at 64,
 * s4 at 144, little-endian) can be linked instead. */
void ifit_mom_accumulate(ifit_moments *m, int16_t x, int16_t y, int16_t z);

/* On AVR the assembly version in ifit_moments_avr.S is the one linked: about
 * 6,100 cycles a sample against 15,000 for the C. IFIT_MOM_PORTABLE keeps the
 * C version (test/avr_moments builds both and compares them bit for bit). */
#if defined(__AVR__) && !defined(IFIT_MOM_PORTABLE)
#define IFIT_MOM_ACCUMULATE_EXTERNAL 1
#endif

/* Canonical index (docs/MODELS.md) of S[a,b,c], a + b + c <= 4. */
uint8_t ifit_mom_index(uint8_t a, uint8_t b, uint8_t c);
/* Degree a + b + c of sum number `index` (0..34). */
uint8_t ifit_mom_degree(uint8_t index);

/* round(s / n), ties away from zero (n > 0); the mean of int16 values
 * rounds into the int16 range. */
int16_t ifit_mom_rounded_mean(int32_t s, uint16_t n);

/* The 35 sums about the centre c, exact: sum (x-cx)^a (y-cy)^b (z-cz)^c.
 * |v - c| <= 65535 keeps every value (and intermediate) below 2^80. */
void ifit_mom_centred_sums(const ifit_moments *m, const int16_t c[3],
                           ifit_i96 s[IFIT_MOM_COUNT]);

/* The sums shifted exactly to the integer centre c and then rounded once
 * each to float and divided by n: mean moments of (m - c) in input units. */
typedef struct {
  /* first: within the AVR's 63-byte reach of a pointer */
  float    noise_var;           /* per-axis noise variance mu is corrected for now, input
                                   units^2 (ifit_denoise) */
  float    noise_est;           /* the one the 3-D models' solves remove */
  uint8_t  error_wanted;        /* the solve predicts its error (error_deg) */
  uint16_t n;                   /* samples */
  int16_t  c[3];                /* centre, round(S_i / n), ties away from zero, counts */
  float    mu[IFIT_MOM_COUNT];  /* mean of (x-cx)^a (y-cy)^b (z-cz)^c, input units^(a+b+c) */
} ifit_centred;

/* Requires m->n > 0. */
void ifit_mom_centre(const ifit_moments *m, ifit_centred *out);

#ifdef __cplusplus
}
#endif

#endif /* IFIT_MOMENTS_INT_H */
