/*
 * Timing markers for the simulated board's benchmarks (docs/SIMULATOR.md,
 * "Probes"): writing V to GPIOR0 starts section V, V | 0x80 ends it, and the
 * harness counts the cycles in between. Two instructions on AVR, nothing on
 * other targets. Section numbers are frozen: bench/avr reads them.
 */
#ifndef IFIT_PROBE_H
#define IFIT_PROBE_H

#if defined(__AVR__)
#include <avr/io.h>
#define IFIT_MARK_BEGIN(v) (GPIOR0 = (uint8_t)(v))
#define IFIT_MARK_END(v)   (GPIOR0 = (uint8_t)((v) | 0x80u))
#else
#define IFIT_MARK_BEGIN(v) ((void)0)
#define IFIT_MARK_END(v)   ((void)0)
#endif

#define IFIT_MARK_SAMPLE   0x01  /* a magnetometer sample through ifit_device_on_sample */
#define IFIT_MARK_ACCUM    0x02  /* one sample into the moment sums (ifit_mom_add) */
#define IFIT_MARK_SOLVE    0x03  /* the solve of a collection (cal stop / target reached) */
#define IFIT_MARK_ESTIMATE 0x04  /* the engine's running estimate while collecting */
#define IFIT_MARK_LINE     0x05  /* one command line, from its '\n' to its final reply */
#define IFIT_MARK_POLL     0x06  /* one sensor poll in the sketch */
#define IFIT_MARK_ELLIPSOID 0x07  /* 0x07 + k: step k of the ellipsoid anchor's estimate (the
                                     Mega; 0x07..0x0A) */

#endif /* IFIT_PROBE_H */
