/*
 * ifit_record: the calibration record in EEPROM.
 *
 * One calibration (A_inv, b, field in raw counts at one magnetometer full
 * scale, plus quality figures) is kept in two fixed-size slots, A and B, each
 * with a sequence number and a CRC. A save writes the slot that does not hold
 * the newest valid record and commits with its last byte, so a power cut at
 * any byte leaves the previous calibration loadable. The byte layout, the
 * write order and the validation limits are specified in docs/RECORD.md; the
 * offsets below must match its table (a test checks them).
 *
 * Storage sits behind two callbacks (read a byte, write a byte) so the same
 * code runs on the AVR's EEPROM and on a RAM emulator in the native tests.
 * The module never writes a byte that already holds the value (EEPROM wear).
 *
 * Portable C99: no Arduino headers, no heap, no static state.
 */
#ifndef IFIT_RECORD_H
#define IFIT_RECORD_H

#include <stdint.h>

#include "ironfit.h"

#ifdef __cplusplus
extern "C" {
#endif

/* ---- status codes (frozen: the shell sends them to the host) ---------- */
#define IFIT_REC_OK             0
#define IFIT_REC_E_BAD_ARG      1  /* null pointer, unknown slot, store too small */
#define IFIT_REC_E_NONE         2  /* load: no valid record in either slot */
#define IFIT_REC_E_MAGIC        3  /* slot holds no record (erased or cleared) */
#define IFIT_REC_E_VERSION      4  /* record of another format version */
#define IFIT_REC_E_CRC          5  /* CRC mismatch: torn or corrupted */
#define IFIT_REC_E_MODEL        6  /* model not sphere/axis/full/planar */
#define IFIT_REC_E_SOURCE       7  /* unknown IFIT_REC_SRC_* */
#define IFIT_REC_E_FULL_SCALE   8  /* full scale not 2, 4, 8 or 12 gauss */
#define IFIT_REC_E_NOT_FINITE   9  /* a float is NaN or infinite */
#define IFIT_REC_E_FIELD       10  /* field outside the plausible range */
#define IFIT_REC_E_OFFSET      11  /* |b| component beyond the sensor range */
#define IFIT_REC_E_ASYMMETRIC  12  /* A_inv not symmetric within tolerance */
#define IFIT_REC_E_NOT_PD      13  /* A_inv not positive definite */
#define IFIT_REC_E_SCALE       14  /* det(A_inv) * field^3 != 1: not unit-sphere */
#define IFIT_REC_E_QUALITY     15  /* residual_rms or coverage outside 0..1 */
#define IFIT_REC_E_FIT         16  /* from_result: the fit itself failed */
#define IFIT_REC_E_WRITE       17  /* storage did not keep a written byte */
#define IFIT_REC_E_COVERAGE    18  /* not from validation: the device refuses a fit of a
                                      sensor collection that saw too few directions */
#define IFIT_REC_E_UNCERTAIN  19  /* not from validation: the device refuses a fit of a
                                      sensor collection whose predicted error is too large */
#define IFIT_REC_STATUS_COUNT  20
typedef uint8_t ifit_rec_status;

/* Short wire name ("ok", "crc", ...) and a one-line message. On AVR both are
 * in flash (PROGMEM): read them with pgm_read_byte or print them as
 * __FlashStringHelper. Unknown codes give "unknown". The AVR build leaves the
 * messages out (flash) and gives the empty string unless IFIT_MESSAGES=1;
 * the native build has them. */
const char *ifit_rec_status_name(ifit_rec_status s);
const char *ifit_rec_status_message(ifit_rec_status s);

/* ---- where a calibration came from --------------------------------- */
#define IFIT_REC_SRC_BOARD      0  /* fitted on the board */
#define IFIT_REC_SRC_HOST       1  /* uploaded by the host (`cal set`) */
#define IFIT_REC_SRC_MOTIONCAL  2  /* MotionCal packet (MotionCal mode, ifit_dev_motioncal.c) */
#define IFIT_REC_SRC_COUNT      3

/* ---- validation limits (docs/RECORD.md, "Validation") --------------- */
#define IFIT_REC_FIELD_MIN_MGAUSS  100.0f    /* 10 uT: weakest plausible field */
#define IFIT_REC_FIELD_MAX_MGAUSS  1000.0f   /* 100 uT: Earth's 0.65 G plus margin */
#define IFIT_REC_OFFSET_MAX_COUNTS 32768.0f  /* |b_i|: the int16 sensor range */
#define IFIT_REC_SYM_TOL           1e-4f     /* |a_ij - a_ji| / max |a_kk| */
#define IFIT_REC_SCALE_TOL         1e-3f     /* |det(A_inv) field^3 - 1| */

/* ---- the record ------------------------------------------------------ */
typedef struct {
  uint16_t seq;              /* sequence number: assigned by save, reported by load */
  uint8_t  model;            /* IFIT_MODEL_SPHERE..PLANAR (never AUTO) */
  uint8_t  source;           /* IFIT_REC_SRC_* */
  uint8_t  full_scale_gauss; /* 2, 4, 8 or 12: the counts below are at this scale */
  uint8_t  reserved;         /* keeps the layout explicit; not stored */
  uint16_t n;                /* samples the fit used, count (0 if unknown) */
  float    a_inv[9];         /* row-major 3x3, 1/count: h = A_inv (m - b), |h| = 1 */
  float    b[3];             /* hard-iron offset, counts */
  float    field;            /* field magnitude, counts (det(A_inv)^(-1/3)) */
  float    residual_rms;     /* fraction of the field, 0..1 */
  float    coverage;         /* fraction of direction bins hit, 0..1 */
} ifit_record;

/* Byte layout of one slot (little-endian, IEEE-754 float32). */
#define IFIT_REC_MAGIC0        0x49u  /* 'I': written last, invalidated first */
#define IFIT_REC_MAGIC1        0x46u  /* 'F' */
#define IFIT_REC_MAGIC0_VOID   0x00u  /* magic[0] of an invalidated slot */
#define IFIT_REC_VERSION       1u

#define IFIT_REC_OFF_MAGIC        0   /* 2 bytes */
#define IFIT_REC_OFF_VERSION      2   /* u8 */
#define IFIT_REC_OFF_SEQ          3   /* u16 */
#define IFIT_REC_OFF_MODEL        5   /* u8 */
#define IFIT_REC_OFF_SOURCE       6   /* u8 */
#define IFIT_REC_OFF_FULL_SCALE   7   /* u8 */
#define IFIT_REC_OFF_A_INV        8   /* 9 x f32 */
#define IFIT_REC_OFF_B           44   /* 3 x f32 */
#define IFIT_REC_OFF_FIELD       56   /* f32 */
#define IFIT_REC_OFF_RESIDUAL    60   /* f32 */
#define IFIT_REC_OFF_COVERAGE    64   /* f32 */
#define IFIT_REC_OFF_N           68   /* u16 */
#define IFIT_REC_OFF_CRC         70   /* u16: CRC-16/CCITT-FALSE of bytes 0..69 */
#define IFIT_REC_SIZE            72   /* bytes per slot */
#define IFIT_REC_SLOTS            2

/* ---- storage ----------------------------------------------------------- */
/* Slot s (0 = A, 1 = B) occupies addresses base + s * IFIT_REC_SIZE onwards;
 * size (bytes available from base) must be at least 2 * IFIT_REC_SIZE and
 * base + size must not exceed 65,536. */
typedef struct {
  uint8_t (*read)(void *ctx, uint16_t addr);
  void    (*write)(void *ctx, uint16_t addr, uint8_t value);
  void     *ctx;
  uint16_t  base;
  uint16_t  size;
} ifit_rec_store;

/* Checks a record against the limits above. IFIT_REC_OK or the first failed
 * check's code, in the order of docs/RECORD.md. */
ifit_rec_status ifit_rec_validate(const ifit_record *r);

/* Serialises r (any content) with magic, version and CRC into out. */
void ifit_rec_encode(const ifit_record *r, uint8_t out[IFIT_REC_SIZE]);
/* Parses one slot image (magic, version, CRC) without validating the
 * numbers: for diagnostics and tests. On failure *out is zeroed. */
ifit_rec_status ifit_rec_parse(const uint8_t in[IFIT_REC_SIZE], ifit_record *out);
/* Parses and validates one slot image (what load uses). On failure *out is zeroed. */
ifit_rec_status ifit_rec_decode(const uint8_t in[IFIT_REC_SIZE], ifit_record *out);

/* The newest valid record of the two slots into *out, or IFIT_REC_E_NONE
 * (*out zeroed). Never writes. */
ifit_rec_status ifit_rec_load(const ifit_rec_store *st, ifit_record *out);
/* What slot `slot` holds (diagnostics: magic, crc, ...); *out as decode. */
ifit_rec_status ifit_rec_read_slot(const ifit_rec_store *st, uint8_t slot,
                                   ifit_record *out);
/* Validates r and stores it with the next sequence number (r->seq is
 * ignored; load reports it). An invalid r changes nothing. If the newest
 * valid record already holds exactly this calibration, nothing is written
 * and the result is IFIT_REC_OK (it is stored). IFIT_REC_E_WRITE if the
 * storage did not keep a byte (the previous record stays loadable). */
ifit_rec_status ifit_rec_save(const ifit_rec_store *st, const ifit_record *r);
/* Invalidates both slots (older first, so a cut leaves the newest or none). */
ifit_rec_status ifit_rec_clear(const ifit_rec_store *st);

/* ---- conversion to and from the core's fit result ---------------------- */
/* Record of a successful fit made at full_scale_gauss, validated.
 * IFIT_REC_E_FIT if res->status is not IFIT_OK; *out zeroed on any failure. */
ifit_rec_status ifit_rec_from_result(const ifit_result *res, uint8_t source,
                                     uint8_t full_scale_gauss, ifit_record *out);
/* An ifit_result that ifit_apply() can use (status OK, reason "requested",
 * branch and model residuals zero: the record does not keep them). */
void ifit_rec_to_result(const ifit_record *r, ifit_result *out);

/* Magnetometer sensitivity, mgauss per count, at a full scale (LSM303D
 * datasheet: 0.080 / 0.160 / 0.320 / 0.479); 0 for an unknown full scale. */
float ifit_rec_mgauss_per_count(uint8_t full_scale_gauss);

#ifdef __cplusplus
}
#endif

#endif /* IFIT_RECORD_H */
