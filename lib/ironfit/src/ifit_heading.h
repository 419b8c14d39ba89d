/*
 * ifit_heading: tilt-compensated compass heading, pitch and roll from a
 * calibrated magnetometer vector and the accelerometer, both in the body
 * frame (docs/CSV.md, "Frames and sign conventions"):
 *
 *   body frame   the sensor's axes, right-handed, z up out of a flat board
 *   accelerometer  reads +1 g upward at rest (a flat board: a = (0, 0, +g))
 *   heading      angle of the body +x axis from magnetic north, clockwise
 *                seen from above, [0, 360) degrees:
 *                E = h x a, N = a x E, heading = atan2(E_x / |E|, N_x / |N|)
 *   pitch        elevation of the body +x axis above the horizontal,
 *                -90..90 degrees: asin(a_x / |a|) (nose up is positive)
 *   roll         rotation about the body +x axis by the right-hand rule,
 *                -180..180 degrees: atan2(a_y, a_z) (the +y side up is
 *                positive; 0 for a flat board)
 *
 * Heading, pitch and roll are the angles of the usual yaw-pitch-roll
 * sequence: turn the flat board to the heading, raise the nose by the
 * pitch, then roll it about its own x axis. Pitch and roll are not in
 * docs/CSV.md; they are defined here (the `s heading` stream line carries
 * them). Units of the inputs do not matter (counts, uT, g): only
 * directions are used.
 *
 * Portable C99: no Arduino headers, no heap, no static state.
 */
#ifndef IFIT_HEADING_H
#define IFIT_HEADING_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

typedef struct {
  float heading_deg;  /* 0 <= heading < 360, degrees clockwise from magnetic north */
  float pitch_deg;    /* -90..90, degrees */
  float roll_deg;     /* -180..180, degrees */
} ifit_attitude;

#define IFIT_HEADING_OK         0
#define IFIT_HEADING_E_NO_GRAVITY 1  /* accelerometer vector zero or not finite */
#define IFIT_HEADING_E_VERTICAL   2  /* field parallel to gravity (or zero): no north */
#define IFIT_HEADING_E_X_VERTICAL 3  /* body x axis vertical: heading undefined */
#define IFIT_HEADING_E_BAD_ARG    4  /* null pointer (nothing written) */

/* Fills *out and returns IFIT_HEADING_OK, or an error code with the heading
 * zero; pitch and roll are still filled when the accelerometer is usable
 * (E_VERTICAL, E_X_VERTICAL) and zero otherwise. */
uint8_t ifit_heading(const float mag[3], const float accel[3], ifit_attitude *out);

/* The same on registers the caller lays out, IFIT_HEADING_REGS floats from
 * r (the device's stream keeps them in its own frame: no copies in and
 * out): the inputs at IFIT_HEADING_R_MAG and IFIT_HEADING_R_ACC (3 each);
 * it sets its constants (IFIT_HEADING_R_ZERO, IFIT_HEADING_R_MICRO). Heading,
 * pitch and roll come back at IFIT_HEADING_R_OUT as ifit_heading gives
 * them (but pitch and roll unwritten for E_NO_GRAVITY); the rest is scratch. */
#define IFIT_HEADING_R_MAG   0
#define IFIT_HEADING_R_ACC   3
#define IFIT_HEADING_R_OUT   14
#define IFIT_HEADING_R_ZERO  17
#define IFIT_HEADING_R_MICRO 18
#define IFIT_HEADING_REGS    19
uint8_t ifit_heading_regs(float *r);

#ifdef __cplusplus
}
#endif

#endif /* IFIT_HEADING_H */
