/*
 * The calibration state machine and its running coverage estimate (the
 * method is described in ifit_engine.h).
 */
#include "ifit_engine.h"

#include <math.h>
#include <stddef.h>
#include <string.h>

#include "ifit_fit_int.h"
#include "ifit_i96.h"   /* ifit_mul16 */
#include "ifit_pgm.h"
#include "ifit_probe.h"
#include "ifit_shell.h"

/* ---- names ---------------------------------------------------------------- */

static const char STATE_NAMES[] IFIT_FLASH = "idle\0collecting\0done\0failed\0unknown";

const char *ifit_engine_state_name(uint8_t state) {
  return ifit_flash_nth(STATE_NAMES, state < IFIT_ENG_STATE_COUNT ? state : IFIT_ENG_STATE_COUNT);
}

/* Two characters each, NUL-separated, in hint order. */
static const char HINT_NAMES[] IFIT_FLASH = "-\0\0+x\0-x\0+y\0-y\0+z\0-z";

const char *ifit_engine_hint_name(uint8_t hint) {
  return &HINT_NAMES[3u * (hint <= IFIT_ENG_HINT_NZ ? hint : 0u)];
}

/* ---- the one transition function --------------------------------------- */

static uint8_t eng_set_state(ifit_engine *e, uint8_t to) {
  const uint8_t collecting = e->state == IFIT_ENG_COLLECTING;
  const uint8_t legal = (to == IFIT_ENG_COLLECTING) != collecting;  /* start, or a stop */
  if (legal) {
    e->state = to;
  }
  return legal;
}

/* ---- running estimate -------------------------------------------------- */

static uint8_t planar_coverage(const ifit_engine *e) {
  return e->model == IFIT_MODEL_PLANAR ||
         (e->model == IFIT_MODEL_AUTO && e->anchor_r != 0u &&
          e->anchor_model == IFIT_MODEL_PLANAR);
}

/* Bins hit (0 without an anchor) and the turn hint ("progress and the turn
 * hint" below). */
static IFIT_NOINLINE uint8_t scan_bins(const ifit_engine *e, uint8_t *hint);

/* The coverage figure (ifit_cov_fraction's): of the bins, of the sectors when planar. */
static IFIT_NOINLINE float fraction_of(const ifit_engine *e, uint8_t *hint) {
  const uint8_t hits = scan_bins(e, hint);
  return (float)hits / (planar_coverage(e) ? (float)IFIT_COV_SECTORS : (float)IFIT_COV_BINS);
}

/* Everything but the state to init's values (start then sets its own):
 * empty sums and bins (what ifit_mom_init and ifit_cov_init do: all bytes
 * 0), no anchor, no residual; auto, sensor, no target. */
IFIT_NOINLINE static void reset(ifit_engine *e) {
  memset(&e->model, 0, sizeof *e - offsetof(ifit_engine, model));
  e->anchor_model = IFIT_MODEL_SPHERE;
  e->residual = -1.0f;
}
typedef char ifit_eng_check_reset[offsetof(ifit_engine, state) == 0 &&
                                          offsetof(ifit_engine, model) == 1 ? 1 : -1];

/* Whether centre c lies more than r / 2^shift from ref (counts). In
 * integers: d^2 > r^2 / 4^shift holds exactly when d^2 > floor(r^2 /
 * 4^shift). A difference of 32768 or more is past any limit (r < 65536,
 * shift >= 1); below it three squares fit 32 bits. */
IFIT_AFTER_FP static IFIT_NOINLINE uint8_t far_from(const int16_t ref[3], const int16_t c[3],
                                                    uint16_t r, uint8_t shift) {
  uint32_t d2 = 0;
  for (uint8_t i = 0; i < 3; i++) {
    const uint16_t d = (uint16_t)(c[i] > ref[i] ? (uint16_t)c[i] - (uint16_t)ref[i]
                                                : (uint16_t)ref[i] - (uint16_t)c[i]);
    if (d & 0x8000u) {
      return 1;
    }
    d2 += (uint32_t)d * d;
  }
  return d2 > (((uint32_t)r * r) >> (2u * shift));
}

/* (uint16_t)y for 0.5 <= y < 65536, from the float's bits (exponent 126
 * to 142): the conversion's result without libgcc's float to integer
 * routine, linked for this one use. */
IFIT_AFTER_FP static IFIT_NOINLINE uint16_t trunc_u16(float y) {
  uint32_t b;
  memcpy(&b, &y, sizeof b);
  uint16_t m = (uint16_t)((uint16_t)(b >> 8) | 0x8000u);  /* the significand's top 16 bits */
  for (uint8_t s = (uint8_t)(142u - (uint8_t)((uint8_t)(b >> 24) << 1 | (uint8_t)(b >> 16) >> 7));
       s != 0u; s--) {
    m >>= 1;
  }
  return m;
}

/* The gate's band (ifit_engine.h, "Outlier gate") after an estimate of
 * radius (counts) and residual (RMS of (|h|^2 - 1) / 2, about the spread
 * of |h|) whose centre is within 1/IFIT_ENG_MOVE_DIV of anchor_r from the
 * anchor's (update_anchor sees to it). In 64ths of anchor_r, within the
 * widest band (8..112): the estimate's radius +- (4 spreads, the spreads
 * its centre is unsure by, 1/32 of its radius, and the binning centre's
 * lag, 2). */
IFIT_AFTER_FP static void set_band(ifit_engine *e, uint16_t radius, float residual) {
  uint8_t lo = 8u, hi = 112u, hint;
  /* until the bins say half the directions were seen, the widest band: an
   * estimate from a ring (a yaw turn first) fits it well but not the tilts */
  const float cov = fraction_of(e, &hint);
  if (cov >= 0.5f) {
    /* the estimate's radius: 32..96 (past 1/2 the bins clear, and anchor_r
     * is then the estimate's) */
    const uint8_t k = (uint8_t)(((uint32_t)radius << 6) / e->anchor_r);
    const float kf = (float)k;
    /* the centre is unsure by 5 spreads at 32 samples, falling as 1 /
     * sqrt(n) (5 sqrt(32 / n) = sqrt(800 / n)), and by 4 more at half the
     * bins seen, none at all of them (NaN: the widest band) */
    const float w = (12.0f - ldexpf(cov, 3) + sqrtf(800.0f / (float)e->mom.n)) * residual * kf +
                    ldexpf(kf, -5) + 2.0f;
    const uint8_t a = w < 128.0f ? (uint8_t)trunc_u16(w) : 128u;
    if (a + 9u <= k) {
      lo = (uint8_t)(k - 1u - a);
    }
    if (k + a < 111u) {
      hi = (uint8_t)(k + 1u + a);
    }
  }
  e->gate_lo = lo;
  e->gate_hi = hi;
}
typedef char ifit_eng_check_band[64 / IFIT_ENG_MOVE_DIV == 2 ? 1 : -1];

/* A successful estimate r of `model`, if its centre (b, counts) and radius
 * (field) round into range. The bins restart when the model changed, or
 * the centre (in x-y only for a planar anchor: both z are 0) or the radius
 * has drifted more than 1/IFIT_ENG_CLEAR_DIV of anchor_r from the drift
 * point (drift_c, anchor_r). The centre the samples are binned against
 * (anchor_c) follows the estimate more closely: whenever it is more than
 * 1/IFIT_ENG_MOVE_DIV of anchor_r away. When it moves and the bins have
 * grown since the drift point was set, the estimate becomes the drift point:
 * its drift so far came with new directions (the estimate learning during
 * a sweep); drift without new directions (a magnet added) adds up. Then
 * the gate's band follows the estimate (set_band). */
IFIT_AFTER_FP static IFIT_NOINLINE void update_anchor(ifit_engine *e, const ifit_result *r,
                                                     uint8_t model) {
  const float *v = r->b;  /* b[0..2], field: consecutive in ifit_result */
  uint16_t u[4];  /* centre (the bits of int16_t), radius */
  for (uint8_t i = 0; i < 4; i++) {
    const float x = i < 3 ? v[i] + 32768.0f : v[i];  /* -32768 < b < 32767, 1 <= field < 65535 */
    if (!(x > (i < 3 ? 0.0f : 0.99999994f) && x < 65535.0f)) {
      return;  /* keep the anchor: the next estimate may do better */
    }
    u[i] = (uint16_t)(trunc_u16(x + 0.5f) ^ (i < 3 ? 0x8000u : 0u));
  }
  e->residual = r->residual_rms;
  if (model == IFIT_MODEL_PLANAR) {
    u[2] = 0;  /* unobservable; binned as 0 */
  }
  const int16_t *const c = (const int16_t *)u;  /* signed and unsigned may alias */
  const uint16_t ar = e->anchor_r;
  const uint16_t dr = (uint16_t)(u[3] > ar ? u[3] - ar : ar - u[3]);
  /* d > r / 2 holds exactly when d > floor(r / 2) for whole d */
  const uint8_t clear = ar == 0u || model != e->anchor_model || dr > ar / IFIT_ENG_CLEAR_DIV ||
                        far_from(e->drift_c, c, ar, 1);
  if (clear) {
    memset(&e->cov, 0, sizeof e->cov);  /* what ifit_cov_init does */
    e->anchor_model = model;
  }
  if (clear || far_from(e->anchor_c, c, ar, 5)) {
    memcpy(e->anchor_c, c, sizeof e->anchor_c);
    uint8_t hint;
    const uint8_t hits = scan_bins(e, &hint);  /* 0 after a clear */
    if (clear || hits > e->drift_hits) {
      memcpy(e->drift_c, c, sizeof e->drift_c);
      e->drift_hits = hits;
      e->anchor_r = u[3];
    }
  }
  set_band(e, u[3], r->residual_rms);
}
typedef char ifit_eng_check_div[IFIT_ENG_CLEAR_DIV == 1 << 1 && IFIT_ENG_MOVE_DIV == 1 << 5 ? 1 : -1];
typedef char ifit_eng_check_field[offsetof(ifit_result, field) ==
                                          offsetof(ifit_result, b) + 3u * sizeof(float) ? 1 : -1];

/* A sphere fit (a planar one for planar collections, and for auto when the
 * sphere finds the data coplanar) of the sums so far moves the anchor. */
static IFIT_NOINLINE void eng_estimate(ifit_engine *e) {
  ifit_result r;
  uint8_t model = e->model == IFIT_MODEL_PLANAR ? IFIT_MODEL_PLANAR : IFIT_MODEL_SPHERE;
  for (;;) {
    const ifit_status st = ifit_fit_estimate(&e->mom, model, &r);
    if (st == IFIT_OK) {
      update_anchor(e, &r, model);
    }
    if (st != IFIT_E_COPLANAR || e->model != IFIT_MODEL_AUTO || model == IFIT_MODEL_PLANAR) {
      return;  /* failed: keep the anchor, the next estimate may succeed */
    }
    model = IFIT_MODEL_PLANAR;
  }
}

/* ---- calls ------------------------------------------------------------------ */

void ifit_engine_init(ifit_engine *e) {
  if (e == NULL) {
    return;
  }
  e->state = IFIT_ENG_IDLE;
  reset(e);
}

ifit_eng_status ifit_engine_start(ifit_engine *e, uint8_t model, uint16_t target_n,
                                  uint8_t source) {
  if (e == NULL || model >= IFIT_MODEL_COUNT || source > IFIT_ENG_SRC_HOST) {
    return IFIT_ENG_E_BAD_ARG;
  }
  if (!eng_set_state(e, IFIT_ENG_COLLECTING)) {
    return IFIT_ENG_E_BUSY;
  }
  reset(e);
  e->target_n = target_n;
  e->model = model;
  e->source = source;
  e->warming = source == IFIT_ENG_SRC_SENSOR ? IFIT_ENG_WARM_UPS : 0u;
  e->result_model = model;
  return IFIT_ENG_OK;
}

/* (g / 64 of rh)^2 for rh < 32768, g <= 112: under 2^32. The root is
 * taken in halves of rh's unit (under 2^15) and squared as a 16 x 16-bit
 * product (ifit_mul16: written inline, an unsigned one is a 32 x 32 here,
 * libgcc's __mulsi3). */
IFIT_AFTER_FP static IFIT_NOINLINE uint32_t band_sq(uint16_t rh, uint8_t g) {
  const uint16_t v = (uint16_t)(((uint32_t)rh * g) >> 7);
  return ifit_mul16(v, v) << 2;
}

/* 1 when h (counts from the anchor's centre, each within +-65535) lies
 * outside the gate's band, gate_lo..gate_hi 64ths of the anchor's radius
 * (8..112). In halved counts the squares fit uint32: d2 <= 3 * 2^30,
 * (112 (r / 2) / 64)^2 < 2^32. */
IFIT_AFTER_FP static IFIT_NOINLINE uint8_t outlier(const ifit_engine *e, const int32_t *h) {
  uint32_t d2 = 0;
  for (const int32_t *end = h + 3; h != end; h++) {
    const int16_t q = (int16_t)(*h >> 1);  /* arithmetic on AVR and hosts */
    const uint16_t a = q < 0 ? (uint16_t)(0u - (uint16_t)q) : (uint16_t)q;  /* |q| */
    d2 += ifit_mul16(a, a);
  }
  const uint16_t rh = e->anchor_r >> 1;
  return d2 < band_sq(rh, e->gate_lo) || d2 > band_sq(rh, e->gate_hi);
}

/* Whether the gate applies to the next sample: a sensor collection with an
 * anchor, not auto's planar one (auto falls back to it when the sphere
 * finds the data coplanar, which a first tilt about one axis also is: the
 * plane's circle then says nothing of the 3-D samples to come). */
IFIT_AFTER_FP static IFIT_NOINLINE uint8_t gating(const ifit_engine *e) {
  return e->source == IFIT_ENG_SRC_SENSOR && e->anchor_r != 0u &&
         (e->anchor_model == IFIT_MODEL_SPHERE || e->model == IFIT_MODEL_PLANAR);
}

/* The warm-up (ifit_engine.h, "Outlier gate"), after an estimate: while
 * it lasts, an estimate the gate follows drops the sums it came from (their
 * samples passed no gate, or one about an anchor a spike may have pulled). */
static void warm_up(ifit_engine *e) {
  const uint16_t n = e->mom.n;
  if (e->warming != 0u && gating(e) && n <= IFIT_ENG_WARM_UP_N) {
    memset(&e->mom, 0, sizeof e->mom);  /* what ifit_mom_init does */
    e->warming--;
  } else if (n >= IFIT_ENG_WARM_UP_N) {
    e->warming = 0;  /* no anchor to gate against by then: the samples stay */
  }
}

IFIT_AFTER_FP static IFIT_NOINLINE uint8_t target_reached(const ifit_engine *e) {
  const uint16_t n = e->mom.n;
  return n == IFIT_MOM_MAX_N || (e->target_n != 0u && n >= e->target_n);
}

#if IFIT_ENG_ELLIPSOID_GATE
typedef char ifit_eng_check_stage[sizeof(ifit_ell_stage) <= sizeof(((ifit_engine *)0)->ell_stage)
                                      ? 1 : -1];

/* The ellipsoid anchor (ifit_engine.h, "Outlier gate") from its estimate
 * r: taken if it fits the sums about as well as the sphere anchor's
 * estimate did or better (a residual at most 1.25 times: on a sphere the
 * Frobenius solve's runs a little above the sphere's own) and its field
 * is within a factor 2 of the sphere's radius.
 * Its band: |h| within 1 +- (4 residuals + 1/32), as squares. An
 * implausible estimate keeps the last anchor. */
static IFIT_NOINLINE void ellipsoid_anchor(ifit_engine *e, const ifit_result *r) {
  if (!(r->residual_rms <= 1.25f * e->residual) ||
      !(r->field < 2.0f * (float)e->anchor_r && 2.0f * r->field > (float)e->anchor_r)) {
    return;
  }
  memcpy(e->ell, r->a_inv, sizeof e->ell);  /* a_inv[9], b[3]: consecutive in ifit_result */
  const float w = 4.0f * r->residual_rms + 0.03125f;
  e->ell_lo2 = w < 1.0f ? (1.0f - w) * (1.0f - w) : 0.0f;
  e->ell_hi2 = (1.0f + w) * (1.0f + w);
}
typedef char ifit_eng_check_ell[offsetof(ifit_result, b) ==
                                        offsetof(ifit_result, a_inv) + 9u * sizeof(float) ? 1 : -1];

/* The staged estimate: step k on the taken sample IFIT_ENG_ELL_SPACING
 * (k + 1) after a running estimate, so that the light samples between
 * let the loop catch up with the sensor. It starts after the warm-up, for
 * 3-D sensor collections against a sphere anchor, every time below
 * IFIT_ENG_ELLIPSOID_DENSE_N samples and every IFIT_ENG_ELLIPSOID_EVERY
 * after; a failed step ends it. ell_step counts the steps done. */
static IFIT_NOINLINE void ellipsoid_step(ifit_engine *e) {
  const uint16_t n = e->mom.n;
  const uint8_t step = e->ell_step;
  if (n % IFIT_ENG_ESTIMATE_EVERY != IFIT_ENG_ELL_SPACING * (step + 1u) ||
      (step == 0u &&
       !((n < IFIT_ENG_ELLIPSOID_DENSE_N ||
          n % IFIT_ENG_ELLIPSOID_EVERY == IFIT_ENG_ELL_SPACING) &&
         e->warming == 0u && e->model != IFIT_MODEL_PLANAR &&
         gating(e)))) {  /* gating a 3-D collection: against a sphere anchor */
    return;
  }
  ifit_result r;
  e->ell_step = 0;
  IFIT_MARK_BEGIN(IFIT_MARK_ELLIPSOID + step);  /* 0x07 + step: one section per step */
  const ifit_status st = ifit_ellipsoid_step(&e->mom, (ifit_ell_stage *)(void *)&e->ell_stage,
                                             step, &r);
  IFIT_MARK_END(IFIT_MARK_ELLIPSOID + step);
  if (st == IFIT_OK) {
    if (step == IFIT_ELL_STEPS - 1u) {
      ellipsoid_anchor(e, &r);
    } else {
      e->ell_step = (uint8_t)(step + 1u);
    }
  }
}

/* Whether the raw sample v (counts) lies outside the ellipsoid anchor's band. */
static IFIT_NOINLINE uint8_t ellipsoid_outlier(const ifit_engine *e, const int16_t v[3]) {
  float d[3], s = 0.0f;
  for (uint8_t i = 0; i < 3; i++) {
    d[i] = (float)v[i] - e->ell[9 + i];
  }
  for (uint8_t i = 0; i < 3; i++) {
    const float h = ifit_dot(&e->ell[3 * i], d, 3);
    s += h * h;
  }
  return s < e->ell_lo2 || s > e->ell_hi2;
}
#endif

IFIT_AFTER_FP IFIT_NO_SHRINK_WRAP ifit_eng_status ifit_engine_add(ifit_engine *e, int16_t x, int16_t y, int16_t z,
                                              uint8_t saturated) {
  if (e == NULL) {
    return IFIT_ENG_E_BAD_ARG;
  }
  if (e->state != IFIT_ENG_COLLECTING) {
    return IFIT_ENG_E_NOT_COLLECTING;
  }
  if (target_reached(e)) {
    return IFIT_ENG_TARGET;
  }
  if (saturated) {
    return IFIT_ENG_SKIPPED;
  }
  /* relative to the anchor: for the gate, then the bins */
  const int16_t v[3] = {x, y, e->anchor_model == IFIT_MODEL_PLANAR ? 0 : z};
  int32_t h[3];
  for (uint8_t i = 0; i < 3; i++) {
    h[i] = (int32_t)v[i] - e->anchor_c[i];
  }
#if IFIT_ENG_ELLIPSOID_GATE
  /* an ellipsoid anchor exists only in a 3-D collection, whose gating is
   * against a sphere anchor: v is the raw sample */
  if (gating(e) && (e->ell_hi2 != 0.0f ? ellipsoid_outlier(e, v) : outlier(e, h))) {
#else
  if (gating(e) && outlier(e, h)) {
#endif
    if (e->gate_run < IFIT_ENG_GATE_RUN) {
      e->gate_run++;
      e->gated += e->gated != 0xFFFFu;
      return IFIT_ENG_GATED;
    }
  } else {
    e->gate_run = 0;  /* inside the band (or not gated): the gate closes again */
  }
  /* the update without ifit_mom_add's check: target_reached above saw the
   * sums below their limit of IFIT_MOM_MAX_N samples */
  IFIT_MARK_BEGIN(IFIT_MARK_ACCUM);
  ifit_mom_accumulate(&e->mom, x, y, z);
  IFIT_MARK_END(IFIT_MARK_ACCUM);
  if (e->anchor_r != 0u) {  /* bin the direction about the anchor */
    (void)ifit_cov_add_counts(&e->cov, h);
  }
  if (e->mom.n % IFIT_ENG_ESTIMATE_EVERY == 0u) {
    IFIT_MARK_BEGIN(IFIT_MARK_ESTIMATE);
    eng_estimate(e);
    IFIT_MARK_END(IFIT_MARK_ESTIMATE);
    warm_up(e);
  }
#if IFIT_ENG_ELLIPSOID_GATE
  ellipsoid_step(e);
#endif
  return target_reached(e) ? IFIT_ENG_TARGET : IFIT_ENG_OK;
}

static float coverage_of(const ifit_engine *e) {
  uint8_t hint;
  return fraction_of(e, &hint);
}

ifit_eng_status ifit_engine_stop(ifit_engine *e, ifit_result *out, void *work) {
  if (e == NULL || out == NULL) {
    return IFIT_ENG_E_BAD_ARG;
  }
  if (e->state != IFIT_ENG_COLLECTING) {
    return IFIT_ENG_E_NOT_COLLECTING;
  }
  IFIT_MARK_BEGIN(IFIT_MARK_SOLVE);
  const uint8_t ok = ifit_fit_work(&e->mom, e->model, out, work) == IFIT_OK;
  IFIT_MARK_END(IFIT_MARK_SOLVE);
  e->residual = -1.0f;
  if (ok) {
    out->coverage = coverage_of(e);
    e->result_model = out->model;
    e->residual = out->residual_rms;
  }
  (void)eng_set_state(e, ok ? IFIT_ENG_DONE : IFIT_ENG_FAILED);
  return IFIT_ENG_OK;
}

/* ---- progress and the turn hint ------------------------------------------- */

/* The body direction each empty bin counts for: the bottom band -z, the
 * top band +z (their centres lie within 34 degrees of the pole), the four
 * middle bands the horizontal axis of their sector's quarter, sectors
 * 11, 0, 1 (azimuths 330..60 degrees) for +x, then +y, -x, -y. A planar
 * collection counts sectors only. */
static const uint8_t SECTOR_HINT[IFIT_COV_SECTORS] IFIT_FLASH = {  /* by sector */
  IFIT_ENG_HINT_PX, IFIT_ENG_HINT_PX, IFIT_ENG_HINT_PY, IFIT_ENG_HINT_PY,
  IFIT_ENG_HINT_PY, IFIT_ENG_HINT_NX, IFIT_ENG_HINT_NX, IFIT_ENG_HINT_NX,
  IFIT_ENG_HINT_NY, IFIT_ENG_HINT_NY, IFIT_ENG_HINT_NY, IFIT_ENG_HINT_PX,
};

/* The bins hit (planar: the sectors with a bin hit in any band), and in
 * *hint the direction with the most empty bins (the first on a tie; none
 * when every bin is hit). After libgcc (IFIT_AFTER_FP): an rcall to its
 * division. */
IFIT_AFTER_FP static IFIT_NOINLINE uint8_t scan_bins(const ifit_engine *e, uint8_t *hint) {
  *hint = IFIT_ENG_HINT_NONE;
  if (e->anchor_r == 0u) {
    return 0;
  }
  const uint8_t planar = planar_coverage(e);
  const uint8_t bins = planar ? IFIT_COV_SECTORS : IFIT_COV_BINS;
  uint8_t count[IFIT_ENG_HINT_NZ + 1];  /* empty bins per direction; [0] unused */
  memset(count, 0, sizeof count);
  uint8_t hits = 0;
  for (uint8_t bin = 0; bin < bins; bin++) {
    uint8_t hit = 0;
    for (uint8_t b = bin; b < IFIT_COV_BINS; b = (uint8_t)(b + bins)) {
      hit |= (uint8_t)(e->cov.bits[b >> 3] >> (b & 7u));  /* planar: the sector in any band */
    }
    if (hit & 1u) {
      hits++;
    } else {
      /* the bottom band, the top band (planar: bins 0..11 are the sectors) or
       * the sector's axis */
      const uint8_t sector = (uint8_t)(bin % IFIT_COV_SECTORS);
      count[!planar && bin < IFIT_COV_SECTORS           ? IFIT_ENG_HINT_NZ
            : bin >= IFIT_COV_BINS - IFIT_COV_SECTORS ? IFIT_ENG_HINT_PZ
                                                       : ifit_flash_u8(&SECTOR_HINT[sector])]++;
    }
  }
  for (uint8_t d = IFIT_ENG_HINT_PX; d <= IFIT_ENG_HINT_NZ; d++) {
    if (count[d] > count[*hint]) {
      *hint = d;
    }
  }
  return hits;
}

void ifit_engine_progress(const ifit_engine *e, ifit_eng_progress *out) {
  if (out == NULL) {
    return;
  }
  memset(out, 0, sizeof *out);  /* for a NULL engine: nothing collected */
  out->residual = -1.0f;
  if (e == NULL) {
    return;
  }
  out->n = e->mom.n;
  out->gated = e->gated;
  out->coverage = fraction_of(e, &out->hint);
  out->residual = e->residual;
  out->state = e->state;
  out->model = e->result_model;
}
