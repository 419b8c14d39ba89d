/*
 * Tilt-compensated heading (conventions in ifit_heading.h). E = h x a points
 * east and N = a x E north, both horizontal; the heading of the body x axis
 * is atan2(E_x / |E|, N_x / |N|). Since a is perpendicular to E,
 * |N| = |a| |E|, so atan2(E_x |a|, N_x) gives the same angle with one square
 * root instead of two. The formula is a program for ifit_dev_calc.
 */
#include "ifit_heading.h"

#include <string.h>

#include "ifit_dev_calc.h"
#include "ifit_pgm.h"

typedef char ifit_heading_check_out[sizeof(ifit_attitude) == 3 * sizeof(float) ? 1 : -1];

/* Registers (the first ones and the constants' are ifit_heading.h's). */
#define R_M     IFIT_HEADING_R_MAG    /* mag, 3 */
#define R_A     IFIT_HEADING_R_ACC    /* accel, 3 */
#define R_E     6   /* east = h x a, 3 */
#define R_N     9   /* north = a x east, 3 */
#define R_A2    12  /* |a|^2 */
#define R_YZ2   13  /* a_y^2 + a_z^2 */
#define R_HEAD  IFIT_HEADING_R_OUT    /* out: heading, pitch, roll (degrees) */
#define R_PITCH 15
#define R_ROLL  16
#define R_ZERO  IFIT_HEADING_R_ZERO   /* constants */
#define R_MICRO IFIT_HEADING_R_MICRO
#define R_COUNT IFIT_HEADING_REGS
typedef char ifit_heading_check_regs[R_HEAD == R_YZ2 + 1 && R_ZERO == R_ROLL + 1 &&
                                             R_MICRO == R_ZERO + 1 && R_COUNT == R_MICRO + 1 ? 1 : -1];

/* |E|^2 below 1e-6 |h|^2 |a|^2: field within 0.06 degrees of the vertical,
 * no usable north; horizontal part of body x below 1e-6 |a|^2 (x within
 * 0.06 degrees of the vertical): heading undefined. The C_NEEDS codes are
 * the IFIT_HEADING_E_* codes. */
static const uint8_t HEADING[] IFIT_FLASH = {
  C_DOT(R_A, R_A), C_ST(R_A2),
  C_LD(R_A2), C_LD(R_ZERO), C_NEEDS(IFIT_HEADING_E_NO_GRAVITY),
  C_LD(R_A + 1), C_LD(R_A + 1), C_MUL, C_LD(R_A + 2), C_LD(R_A + 2), C_MUL, C_ADD, C_ST(R_YZ2),
  C_LD(R_A), C_LD(R_YZ2), C_SQRT, C_ATAN2, C_ST(R_PITCH),
  C_LD(R_A + 1), C_LD(R_A + 2), C_ATAN2, C_ST(R_ROLL),
  C_CROSS(R_M, R_A, R_E), C_CROSS(R_A, R_E, R_N),
  C_DOT(R_E, R_E), C_LD(R_MICRO), C_DOT(R_M, R_M), C_MUL, C_LD(R_A2), C_MUL,
  C_NEEDS(IFIT_HEADING_E_VERTICAL),
  C_LD(R_YZ2), C_LD(R_MICRO), C_LD(R_A2), C_MUL, C_NEEDS(IFIT_HEADING_E_X_VERTICAL),
  C_LD(R_E), C_LD(R_A2), C_SQRT, C_MUL, C_LD(R_N), C_ATAN2, C_ST(R_HEAD),
  C_END,
};

IFIT_AFTER_FP IFIT_NOINLINE uint8_t ifit_heading_regs(float *r) {
  r[R_ZERO] = 0.0f;
  r[R_MICRO] = 1e-6f;
  const uint8_t st = ifit_dev_calc(HEADING, r);
  float deg = st == IFIT_HEADING_OK ? r[R_HEAD] : 0.0f;
  if (deg < 0.0f) {
    deg += 360.0f;
  }
  r[R_HEAD] = deg >= 360.0f ? 0.0f : deg;  /* -tiny + 360 rounds to 360 */
  return st;
}

uint8_t ifit_heading(const float mag[3], const float accel[3], ifit_attitude *out) {
  if (mag == 0 || accel == 0 || out == 0) {
    return IFIT_HEADING_E_BAD_ARG;
  }
  float r[R_COUNT];
  memset(r, 0, sizeof r);
  memcpy(r + R_M, mag, 3 * sizeof(float));
  memcpy(r + R_A, accel, 3 * sizeof(float));
  const uint8_t st = ifit_heading_regs(r);
  memcpy(out, r + R_HEAD, sizeof *out);  /* heading, pitch, roll */
  return st;
}
