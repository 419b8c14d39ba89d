/*
 * ifit_engine: the calibration state machine of the board.
 *
 * States (numbered and frozen: `cal status` sends their names):
 *
 *   IDLE (0)        after init; no collection has run yet. The sums are
 *                   empty.
 *   COLLECTING (1)  start() discarded the previous sums and opened a new
 *                   collection. add() feeds each sample into the core's
 *                   exact moment sums and the coverage bins; nothing is
 *                   solved except a cheap running estimate (below).
 *   DONE (2)        stop() solved the sums and the fit succeeded. The sums
 *                   and the figures stay readable until the next start().
 *   FAILED (3)      stop() solved and the fit failed (the result says why).
 *
 * Legal transitions, all through one function (eng_set_state): any state
 * but COLLECTING -> COLLECTING (start), COLLECTING -> DONE or FAILED (stop).
 * Everything else is refused with a status and changes nothing: start()
 * while collecting is IFIT_ENG_E_BUSY, add() and stop() outside COLLECTING
 * are IFIT_ENG_E_NOT_COLLECTING. There is no way back to IDLE.
 *
 * Cheap intake, explicit solve: add() only updates the sums and bins; the
 * full fit runs in stop(), which the owner calls (also when add() says the
 * target count was reached). The engine never writes storage and never
 * chooses whether a result is used: that is the owner's step.
 *
 * Coverage on the board. There is no sample buffer, so each sample's
 * direction is binned (core's ifit_cov, 72 equal-area bins) as it arrives,
 * relative to an "anchor": a running estimate of the centre (counts) and
 * radius. Every IFIT_ENG_ESTIMATE_EVERY samples taken, the engine fits the
 * sums so far (ifit_fit with `sphere`; `planar` for a planar collection, and
 * for `auto` when the sphere fit finds the data coplanar). Two points follow
 * that estimate (distances are measured against anchor_r, the radius at the
 * drift point):
 *   - the binning centre (anchor_c) moves to the estimate when the estimate
 *     is more than 1/IFIT_ENG_MOVE_DIV of the radius away from it, so the
 *     directions are binned about a centre that is nearly right;
 *   - the drift point (drift_c, anchor_r) moves with it only when the bins
 *     have grown since the drift point was set: then the estimate moved
 *     because new directions came in (it lies off while only part of the
 *     ellipsoid is seen, and walks as the sweep goes on).
 * The bins are cleared (and binning starts over) only when the estimate has
 * drifted more than 1/IFIT_ENG_CLEAR_DIV of the radius from the drift point,
 * in its centre or its radius, or its model (sphere or planar) changed. So a
 * hard-iron jump (a magnet added), which the estimate of the growing sums
 * reaches in many small steps that bring no new directions, clears the
 * bins, while one slow sweep of the board, and noise, keep them.
 * Until the first estimate there is no anchor and samples are counted in
 * the sums only; the first estimate sets both points. The coverage figure is
 * therefore an estimate from the samples since the last clear, binned
 * about a centre within 1/IFIT_ENG_MOVE_DIV of the radius of the running
 * estimate; the host's figure (bins of every calibrated sample after the
 * fit) is the reference.
 *
 * The residual in the progress figures is the residual_rms of that same
 * running estimate (sphere or planar), not of the model being collected:
 * it costs nothing extra, and it falls as the data pin the centre down. The
 * final residual comes from stop().
 *
 * The turn hint names the body direction (+x, -x, +y, -y, +z, -z) with the
 * most empty bins: each bin counts for the axis its centre lies nearest to
 * in the coarse sense of ifit_engine.c (the polar bands for +-z, the middle
 * bands by their sector's quarter of the horizon); a planar collection
 * counts empty azimuth sectors only. Turn the board until the field points
 * that way in sensor axes.
 *
 * Saturated samples (the caller's flag) never enter the sums or the bins.
 *
 * Outlier gate. A sensor sample outside the gate's band about the
 * anchor's centre, gate_lo..gate_hi 64ths of anchor_r, is a spike (a
 * glitch, a magnet passing by), not the field: it is not taken
 * (IFIT_ENG_GATED). Each estimate sets the band (ifit_engine.c, set_band):
 * the widest, 1/8 to 7/4, until half the bins are hit; then its own spread
 * (4 residuals), widened by 1/32, by the uncertainty of its centre (5
 * residuals at 32 samples, falling as 1 / sqrt(n), and 4 more at half the
 * bins, none at all) and by the binning centre's lag (at most 1/32 of the
 * radius), within the widest band. A sphere with 1 % noise
 * narrows to about 0.88..1.12 radii by 1,000 samples; an elongated ellipsoid keeps the
 * widest (a 3:3:1 one spans 0.4 to 1.2 radii of its sphere fit), and so
 * passes the spikes that land in it. Built with IFIT_ENG_ELLIPSOID_GATE
 * (ironfit.h: the Mega's default), a 3-D sensor collection also fits the
 * full model to its sums after the warm-up, in steps spread over the
 * samples after a running estimate (below), after every one below
 * IFIT_ENG_ELLIPSOID_DENSE_N samples and every IFIT_ENG_ELLIPSOID_EVERY
 * after; once such an estimate fits the sums about as well as the
 * sphere's or better (its residual at most 1.25 times, its field within a
 * factor 2 of the sphere's radius) the band is about it instead:
 * |A_inv (m - b)| within 1 +- (4 residuals + 1/32). A run of
 * IFIT_ENG_GATE_RUN gated samples in a row is not a spike but a wrong
 * anchor (a short arc fitted early) or a changed field: from then on the
 * gate takes every sample until one falls inside the band again, so at
 * most IFIT_ENG_GATE_RUN samples of a stretch are lost. Samples of auto
 * against its planar fallback anchor, and host collections (`feed`: for
 * verification every sample counts) are not gated.
 *
 * Warm-up. Samples before the first anchor pass no gate, and one spike
 * among them costs the fit degrees. So a sensor collection's sums start
 * over at its first IFIT_ENG_WARM_UPS estimates the gate follows (normally
 * at 32 and 64 samples): the first 32 find an anchor, the next 32 are
 * gated against it and give a second one a spike before it cannot have
 * pulled, and the sums proper start behind that. A target of N samples
 * therefore takes N + IFIT_ENG_WARM_UP_N. If no such estimate has come by
 * IFIT_ENG_WARM_UP_N samples (auto against a planar anchor, or the board
 * held still), the warm-up ends and the samples so far stay.
 *
 * Portable C99: no Arduino headers, no heap, no static state.
 */
#ifndef IFIT_ENGINE_H
#define IFIT_ENGINE_H

#include <stdint.h>

#include "ironfit.h"

#ifdef __cplusplus
extern "C" {
#endif

/* ---- states (frozen) ---------------------------------------------------- */
#define IFIT_ENG_IDLE        0
#define IFIT_ENG_COLLECTING  1
#define IFIT_ENG_DONE        2
#define IFIT_ENG_FAILED      3
#define IFIT_ENG_STATE_COUNT 4
/* "idle", "collecting", "done", "failed"; flash on AVR. */
const char *ifit_engine_state_name(uint8_t state);

/* ---- where samples come from ------------------------------------------ */
#define IFIT_ENG_SRC_SENSOR 0  /* the board's magnetometer */
#define IFIT_ENG_SRC_HOST   1  /* `feed` lines from the host only */

/* ---- results of the calls -------------------------------------------- */
#define IFIT_ENG_OK               0  /* done (add: the sample was taken) */
#define IFIT_ENG_E_BUSY           1  /* start while collecting */
#define IFIT_ENG_E_NOT_COLLECTING 2  /* add / stop outside COLLECTING */
#define IFIT_ENG_E_BAD_ARG        3  /* null pointer, unknown model or source */
#define IFIT_ENG_SKIPPED          4  /* add: saturated sample, not taken */
#define IFIT_ENG_TARGET           5  /* add: the target count is reached (this sample
                                        completed it, or it came after and was not
                                        taken): call stop() */
#define IFIT_ENG_GATED            6  /* add: an outlier (see the gate above), not taken */
typedef uint8_t ifit_eng_status;

/* ---- turn hints ------------------------------------------------------- */
#define IFIT_ENG_HINT_NONE 0  /* no anchor yet, or every bin hit */
#define IFIT_ENG_HINT_PX   1  /* +x */
#define IFIT_ENG_HINT_NX   2  /* -x */
#define IFIT_ENG_HINT_PY   3
#define IFIT_ENG_HINT_NY   4
#define IFIT_ENG_HINT_PZ   5
#define IFIT_ENG_HINT_NZ   6
/* "-", "+x", "-x", "+y", "-y", "+z", "-z"; flash on AVR. */
const char *ifit_engine_hint_name(uint8_t hint);

/* Samples between two running estimates: at 50 Hz about 0.6 s. */
#define IFIT_ENG_ESTIMATE_EVERY 32u
/* The centre the samples are binned against follows the estimate past 1/32
 * of the radius (the gate's band allows for that lag); the bins are
 * cleared past 1/2 of it from the drift point. */
#define IFIT_ENG_MOVE_DIV  32
#define IFIT_ENG_CLEAR_DIV 2
/* The outlier gate's longest run: */
#define IFIT_ENG_GATE_RUN 8u
/* A sensor collection's warm-up: its sums start over at its first
 * IFIT_ENG_WARM_UPS estimates the gate follows, if they come by
 * IFIT_ENG_WARM_UP_N samples (normally at 32 and 64 samples). */
#define IFIT_ENG_WARM_UPS 2u
#define IFIT_ENG_WARM_UP_N (2u * IFIT_ENG_ESTIMATE_EVERY)

/* The ellipsoid anchor's estimate (IFIT_ENG_ELLIPSOID_GATE, ironfit.h) is
 * split into four steps (ifit_fit_int.h, ifit_ellipsoid_step), none a
 * longer stall than the sphere estimate itself, IFIT_ENG_ELL_SPACING taken
 * samples apart, its state kept in between in ell_stage. */
#define IFIT_ELL_STAGE_FLOATS 144
#define IFIT_ENG_ELL_SPACING 4u  /* taken samples between two of its steps */
#define IFIT_ENG_ELLIPSOID_DENSE_N 512u  /* below it, at every estimate */
#define IFIT_ENG_ELLIPSOID_EVERY 128u    /* beyond it, every this many samples */

/* Fields are read-only for callers: change them only through the calls.
 * The small ones come first (cheap to reach on AVR), then the sums, then
 * (IFIT_ENG_ELLIPSOID_GATE) the ellipsoid anchor. */
typedef struct {
  uint8_t      state;      /* IFIT_ENG_* state */
  uint8_t      model;      /* model requested at start (IFIT_MODEL_*) */
  uint8_t      source;     /* IFIT_ENG_SRC_* */
  uint8_t      result_model;  /* model the last stop() used (its requested one on error) */
  uint8_t      anchor_model;  /* IFIT_MODEL_SPHERE or _PLANAR: how the anchor was found */
  uint8_t      drift_hits; /* bins hit when drift_c was set */
  uint16_t     target_n;   /* stop after this many samples; 0: until stop() */
  int16_t      anchor_c[3];/* centre the bins are relative to, counts */
  int16_t      drift_c[3]; /* the drift point: the centre the drift is measured from, counts */
  uint16_t     anchor_r;   /* the radius at the drift point, counts; 0: no anchor yet */
  uint16_t     gated;      /* samples the outlier gate kept out (up to 65535) */
  float        residual;   /* residual_rms of the latest estimate (after stop: of the
                              result); negative: none yet */
  uint8_t      gate_run;   /* outliers gated in a row, up to IFIT_ENG_GATE_RUN */
  uint8_t      gate_lo;    /* the gate's band about the anchor, 1/64 of anchor_r */
  uint8_t      gate_hi;
  uint8_t      warming;    /* the warm-up's starts over still to come */
  ifit_cov     cov;        /* bins hit since the anchor was set */
  ifit_moments mom;        /* exact sums of the samples taken */
#if IFIT_ENG_ELLIPSOID_GATE
  float        ell[12];    /* the ellipsoid anchor: A_inv (row-major), then b, counts */
  float        ell_lo2;    /* its band on |A_inv (m - b)|^2; ell_hi2 0: none yet */
  float        ell_hi2;
  uint8_t      ell_step;   /* the staged estimate's steps done (in ell_stage); 0: none */
  union { float f[IFIT_ELL_STAGE_FLOATS]; void *align; } ell_stage;  /* ifit_fit_int.h */
#endif
} ifit_engine;

/* Floats first, then the 16-bit and 8-bit fields: the same offsets on AVR
 * and on hosts (the device prints it through a table of offsets). */
typedef struct {
  float    coverage;  /* 0..1, estimated (see above) */
  float    residual;  /* running estimate's residual_rms; negative: none yet */
  uint16_t n;         /* samples taken */
  uint16_t gated;     /* samples the outlier gate kept out */
  uint8_t  hint;      /* IFIT_ENG_HINT_* */
  uint8_t  state;     /* IFIT_ENG_* state */
  uint8_t  model;     /* the requested model; after stop the one used (result_model) */
} ifit_eng_progress;

void ifit_engine_init(ifit_engine *e);  /* IDLE, empty sums; NULL is ignored */

/* Opens a collection: model IFIT_MODEL_AUTO..PLANAR, target_n samples
 * (0: until stop), source IFIT_ENG_SRC_*. Previous sums are discarded. */
ifit_eng_status ifit_engine_start(ifit_engine *e, uint8_t model, uint16_t target_n,
                                  uint8_t source);

/* One raw sample (counts). saturated != 0: the sensor clipped it; it is
 * refused (IFIT_ENG_SKIPPED). An outlier of a sensor collection is refused
 * as IFIT_ENG_GATED. At the target count, or when the sums are full
 * (65,535 samples), IFIT_ENG_TARGET. Every IFIT_ENG_ESTIMATE_EVERY
 * samples this call also runs the running estimate (a sphere fit; with
 * IFIT_ENG_ELLIPSOID_GATE also a full one, see "Outlier gate"). */
ifit_eng_status ifit_engine_add(ifit_engine *e, int16_t x, int16_t y, int16_t z,
                                uint8_t saturated);

/* Ends the collection and solves the requested model. *out is the fit
 * (ifit_fit_work on the caller's `work`: IFIT_FIT_WORK_BYTES bytes,
 * float-aligned, idle during the solve, so the solve's largest temporary
 * is not on the stack) with coverage set to the engine's estimate; the
 * state becomes DONE (out->status == IFIT_OK) or FAILED. IFIT_ENG_OK
 * whatever the fit gave; IFIT_ENG_E_NOT_COLLECTING (and *out untouched)
 * outside COLLECTING. */
ifit_eng_status ifit_engine_stop(ifit_engine *e, ifit_result *out, void *work);

/* Figures of the collection (running, or the last one). */
void ifit_engine_progress(const ifit_engine *e, ifit_eng_progress *out);

#ifdef __cplusplus
}
#endif

#endif /* IFIT_ENGINE_H */
