/*
 * 96-bit two's complement arithmetic for the exact moment sums (internal).
 *
 * Everything is modulo 2^96; callers keep their values inside the signed
 * range (docs/MODELS.md bounds the sums), so the results are exact. The
 * integers are handled byte by byte, least significant first: one short
 * loop per operation is the smallest code on AVR, where every wider
 * operation is a chain of byte instructions anyway.
 */
#ifndef IFIT_I96_H
#define IFIT_I96_H

#include "ifit_pgm.h"  /* IFIT_SAVES */
#include "ironfit.h"

#if defined(__BYTE_ORDER__) && __BYTE_ORDER__ != __ORDER_LITTLE_ENDIAN__
#error "ifit_i96 reads integers byte by byte, least significant first: little-endian targets only"
#endif

#ifdef __cplusplus
extern "C" {
#endif

/* r = the `width`-byte little-endian integer at src (2..12 bytes), sign- or
 * zero-extended. */
void    ifit_i96_load(ifit_i96 *r, const void *src, uint8_t width, uint8_t is_signed);
/* acc += x for two `width`-byte little-endian integers, modulo 2^(8 width). */
void    ifit_i96_add_bytes(void *acc, const void *x, uint8_t width);
/* acc += v */
void    ifit_i96_add_i64(ifit_i96 *acc, int64_t v);
/* acc += x * t for |t| <= 65535 */
void    ifit_i96_mul_add(ifit_i96 *acc, const ifit_i96 *x, int32_t t);
uint8_t ifit_i96_is_zero(const ifit_i96 *v);
/* a b, 16 x 16 -> 32 bits in one library multiply (inlined into a loop,
 * avr-gcc widens it to a 32 x 32 call); the engine's squares use it too. */
uint32_t ifit_mul16(uint16_t a, uint16_t b);
/* Nearest float (ties to even): the one rounding docs/MODELS.md allows. */
float   ifit_i96_to_float(const ifit_i96 *v);

#ifdef __cplusplus
}
#endif

#endif /* IFIT_I96_H */
