/*
 * ironfit: portable magnetometer calibration core.
 *
 * Samples go into exact integer moment sums (no sample buffer); a fit turns
 * the sums into a hard-iron / soft-iron calibration in fixed-size float32
 * math. The math is specified in docs/MODELS.md; this header is the API.
 *
 * Portable C99: no Arduino headers, no heap, no C++ standard library. Every
 * object is caller-owned. The same source builds for AVR, for the native
 * tests and as the host shared library the Python tools load with ctypes, so
 * the structs below have a fixed layout (explicit widths, no enums in
 * structs) that host_tools/ironfit/core.py mirrors.
 */
#ifndef IRONFIT_H
#define IRONFIT_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define IFIT_VERSION_STRING "0.1.0"

/* ---- status codes (frozen: they go out on the wire) ------------------- */
#define IFIT_OK               0
#define IFIT_E_TOO_FEW        1  /* fewer samples than the model needs */
#define IFIT_E_ALL_ALIKE      2  /* every sample identical */
#define IFIT_E_COLLINEAR      3  /* samples on a line */
#define IFIT_E_COPLANAR       4  /* 3-D model, samples in a plane */
#define IFIT_E_NOT_ELLIPSOID  5  /* best quadric is not an ellipsoid */
#define IFIT_E_OVERFLOW       6  /* moment sums full (65,535 samples) */
#define IFIT_E_BAD_ARG        7  /* null pointer, unknown model */
#define IFIT_E_NUMERIC        8  /* float solve broke down */
#define IFIT_STATUS_COUNT     9
typedef uint8_t ifit_status;

/* Short wire name ("ok", "too_few", ...) and a one-line message. On AVR the
 * strings live in flash (PROGMEM): read them with pgm_read_byte or print
 * them as __FlashStringHelper; the AVR build leaves the messages out (an
 * empty string) unless built with -DIFIT_MESSAGES=1. Unknown codes give
 * "unknown". */
const char *ifit_status_name(ifit_status s);
const char *ifit_status_message(ifit_status s);

/* ---- models --------------------------------------------------------- */
#define IFIT_MODEL_AUTO    0
#define IFIT_MODEL_SPHERE  1  /* hard iron + radius, 4 parameters */
#define IFIT_MODEL_AXIS    2  /* hard iron + axis-aligned soft iron, 7 */
#define IFIT_MODEL_FULL    3  /* hard iron + symmetric soft iron, 10 (Li-Griffiths k=4) */
#define IFIT_MODEL_PLANAR  4  /* x-y ellipse, for boards turned about z only, 5 */
#define IFIT_MODEL_COUNT   5
typedef uint8_t ifit_model;
const char *ifit_model_name(ifit_model m);  /* "auto", "sphere", ...; flash on AVR */

/* ---- exact moment sums --------------------------------------------- */
#define IFIT_MOM_COUNT  35
#define IFIT_MOM_MAX_N  65535u

/* 96-bit two's complement integer, w[0] least significant. */
typedef struct { uint32_t w[3]; } ifit_i96;

/* The 35 sums S[a,b,c] = sum x^a y^b z^c, a+b+c <= 4, of raw int16 samples.
 * Fields are private: read them with ifit_mom_get. Canonical index order is
 * in docs/MODELS.md and ifit_mom_exponent(). */
typedef struct {
  uint16_t n;         /* samples taken */
  uint8_t  refused;   /* nonzero once a sample or a merge was refused: the fit reports overflow */
  uint8_t  reserved;  /* zero; keeps s1 at offset 4 on AVR as on 32/64-bit hosts */
  int32_t  s1[3];     /* x y z */
  int64_t  s2[6];     /* xx xy xz yy yz zz */
  int64_t  s3[10];    /* xxx xxy xxz xyy xyz xzz yyy yyz yzz zzz */
  ifit_i96 s4[15];    /* xxxx ... zzzz, canonical order */
} ifit_moments;

/* Buffer size for ifit_i96_to_dec: sign + 29 digits of 2^95 + NUL. */
#define IFIT_I96_DEC_SIZE 31

void        ifit_mom_init(ifit_moments *m);  /* NULL is ignored */
/* Adds one sample. IFIT_E_OVERFLOW once n == 65,535: the sums and n stay
 * unchanged and `refused` is set, so a later fit reports overflow. */
ifit_status ifit_mom_add(ifit_moments *m, int16_t x, int16_t y, int16_t z);
/* dst += src. IFIT_E_OVERFLOW if the total would exceed the limit or src had
 * refused samples: dst's sums and n stay unchanged, its `refused` is set. */
ifit_status ifit_mom_merge(ifit_moments *dst, const ifit_moments *src);
/* Exact sum number `index` (0..34, canonical order) as a 96-bit integer.
 * IFIT_E_BAD_ARG (and *out zeroed when out is not NULL) for a bad index. */
ifit_status ifit_mom_get(const ifit_moments *m, uint8_t index, ifit_i96 *out);
/* Exponents (a, b, c) of sum number `index`; IFIT_E_BAD_ARG (zeros) past 34. */
ifit_status ifit_mom_exponent(uint8_t index, uint8_t abc[3]);
/* Decimal text ("-123", NUL-terminated) of a 96-bit integer into buf, which
 * holds at least IFIT_I96_DEC_SIZE bytes; returns the length (0 for NULL). */
uint8_t     ifit_i96_to_dec(const ifit_i96 *v, char *buf);

/* ---- fit ------------------------------------------------------------- */
#define IFIT_BRANCH_LG        0  /* Li-Griffiths k = 4 (or Fitzgibbon for planar) */
#define IFIT_BRANCH_FROBENIUS 1  /* elongated ellipsoid outside the k = 4 set */

#define IFIT_REASON_REQUESTED 0  /* the caller named the model */
#define IFIT_REASON_COPLANAR  1  /* auto: data in a plane, so planar */
#define IFIT_REASON_BIC       2  /* auto: lowest BIC among sphere/axis/full */

typedef struct {
  uint8_t  status;          /* IFIT_OK or an error code */
  uint8_t  model;           /* model used (never AUTO) */
  uint8_t  reason;          /* IFIT_REASON_* */
  uint8_t  branch;          /* IFIT_BRANCH_* */
  uint16_t n;               /* samples used */
  uint8_t  noise_rejected;  /* 1 if the noise estimate was implausible, the spread more than
                               sensor noise: with IFIT_ALS its own (the fit is then
                               uncorrected), without it auto's (the one its residual implies) */
  uint8_t  reserved;
  float    a_inv[9];        /* row-major 3x3, 1 / input unit: h = A_inv (m - b) */
  float    b[3];            /* hard iron, input units */
  float    field;           /* field magnitude, input units */
  float    residual_rms;    /* RMS of (|h|^2 - 1) / 2, fraction of the field */
  float    coverage;        /* 0..1: ifit_fit leaves 0; the caller bins calibrated samples */
  float    error_deg;       /* predicted worst-direction error, degrees (docs/MODELS.md,
                               "Predicted error"); 0 on error */
  float    model_residual[3]; /* auto: residual_rms of sphere, axis, full (0 = failed) */
} ifit_result;

/* Solves `model` from the sums. Always fills *out and returns out->status.
 * On error every float is zero (never NaN or Inf); status, model, reason
 * and n still say what was tried on how many samples. */
ifit_status ifit_fit(const ifit_moments *m, ifit_model model, ifit_result *out);

/* Build option: IFIT_ALS 1 makes ifit_fit remove the noise bias from the
 * moments before the solve (adjusted least squares with its own noise
 * estimate, docs/MODELS.md "Noise-bias correction"). It costs about
 * 1.1 KB of AVR flash, more than the Uno firmware has free, so by default
 * it is on only for AVRs with more than 64 KB of flash (the Mega's
 * ATmega2560 and 1280: those with ELPM) and off elsewhere (the Uno, and
 * the host's build/native/libironfit.so, which models it; the host's
 * libironfit_als.so is built with it). Define it to override. */
#ifndef IFIT_ALS
#if defined(__AVR_HAVE_ELPM__)
#define IFIT_ALS 1
#else
#define IFIT_ALS 0
#endif
#endif

/* Build option: IFIT_ENG_ELLIPSOID_GATE 1 adds the outlier gate's
 * ellipsoid anchor (ifit_engine.h, "Outlier gate"; docs/MODELS.md): 57
 * bytes of anchor and IFIT_ELL_STAGE_FLOATS floats of staged estimate in
 * each engine, more RAM than the Uno has. By default on with IFIT_ALS on
 * the AVRs that have it by default (the Mega's); the host's
 * libironfit_als.so, which models the Mega, is built with it. */
#ifndef IFIT_ENG_ELLIPSOID_GATE
#if IFIT_ALS && defined(__AVR_HAVE_ELPM__)
#define IFIT_ENG_ELLIPSOID_GATE 1
#else
#define IFIT_ENG_ELLIPSOID_GATE 0
#endif
#endif

/* ifit_fit with caller-lent scratch: `work` (IFIT_FIT_WORK_BYTES bytes,
 * float-aligned, overlapping neither *m nor *out) holds the solve's largest
 * temporary (the centred float moments) instead of the stack, for callers
 * short of stack that have memory idle during the solve. The same numbers
 * as ifit_fit, bit for bit; the bytes of work are undefined afterwards.
 * A NULL work is IFIT_E_BAD_ARG (filled in as ifit_fit does). */
#define IFIT_FIT_WORK_BYTES 160
ifit_status ifit_fit_work(const ifit_moments *m, ifit_model model, ifit_result *out, void *work);

/* h = A_inv (m - b) in unit-sphere units. IFIT_E_BAD_ARG (h zeroed) for a
 * NULL pointer, a result that is not IFIT_OK, or a non-finite m. */
ifit_status ifit_apply(const ifit_result *r, const float m[3], float h[3]);

/* ---- direction bins (coverage) -------------------------------------- */
#define IFIT_COV_BANDS   6
#define IFIT_COV_SECTORS 12
#define IFIT_COV_BINS    72

typedef struct { uint8_t bits[(IFIT_COV_BINS + 7) / 8]; } ifit_cov;

#define IFIT_COV_NO_BIN  0xFF

void    ifit_cov_init(ifit_cov *c);  /* NULL is ignored */
/* Bin of direction h (docs/MODELS.md): 12 band + sector, or IFIT_COV_NO_BIN
 * for a zero, non-finite or NULL vector. */
uint8_t ifit_cov_bin(const float h[3]);
/* Marks h's bin as hit; returns the bin (IFIT_COV_NO_BIN: nothing marked). */
uint8_t ifit_cov_add(ifit_cov *c, const float h[3]);
/* The same for a vector of whole numbers (e.g. counts about a centre):
 * the bin ifit_cov_add gives for the same values as floats, for less code. */
uint8_t ifit_cov_add_counts(ifit_cov *c, const int32_t h[3]);
uint8_t ifit_cov_count(const ifit_cov *c);          /* bins hit */
uint8_t ifit_cov_sector_count(const ifit_cov *c);   /* azimuth sectors hit */
float   ifit_cov_fraction(const ifit_cov *c, ifit_model model);  /* planar: sectors */

#ifdef __cplusplus
}
#endif

#endif /* IRONFIT_H */
