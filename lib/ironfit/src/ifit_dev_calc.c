/*
 * The float formula interpreter (ifit_dev_calc.h): a stack of six floats,
 * the caller's registers, and each float operation called from one place.
 */
#include "ifit_dev_calc.h"

#include <float.h>
#include <math.h>

#include "ifit_pgm.h"

#define DEG_PER_RAD 57.2957795f
#define STACK 6

typedef float (*binary)(float a, float b);
static float f_add(float a, float b) { return a + b; }
static float f_sub(float a, float b) { return a - b; }
static float f_mul(float a, float b) { return a * b; }
static float f_atan2(float a, float b) { return atan2f(a, b) * DEG_PER_RAD; }
/* C_ADD, C_SUB, C_MUL, C_ATAN2 */
static const binary BINARY[] IFIT_FLASH = {f_add, f_sub, f_mul, f_atan2};

#if defined(__AVR__)
#define flash_binary(i) ((binary)pgm_read_word(&BINARY[i]))
#else
#define flash_binary(i) (BINARY[i])
#endif

/* After libm (IFIT_AFTER_FP): with the noise-bias correction filling the
 * window before it (IFIT_NEAR_FP), its float calls are shorter from there. */
IFIT_AFTER_FP uint8_t ifit_dev_calc(const uint8_t *p, float *r) {
  float stack[STACK], *sp = stack;  /* sp: just above the top */
  for (uint8_t op; (op = ifit_flash_u8(p++)) != C_END;) {
    const uint8_t n = op & 0x1Fu;
    if (op < C_ST(0)) {
      *sp++ = r[n];
    } else if (op < C_ADD) {
      r[n] = *--sp;
    } else if (op == C_SQRT) {
      sp[-1] = sqrtf(sp[-1]);
    } else {
      const float b = *--sp;
      if (n < 0x10u) {
        sp[-1] = flash_binary(n)(sp[-1], b);
      } else {
        const float a = *--sp;
        if (!(a > b && a <= FLT_MAX)) {  /* C_NEEDS */
          return (uint8_t)(n - 0x10u);
        }
      }
    }
  }
  return 0;
}
