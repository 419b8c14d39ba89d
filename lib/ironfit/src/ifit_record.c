/*
 * ifit_record: calibration record, A/B slots in EEPROM (docs/RECORD.md).
 *
 * Save order, which makes a power cut at any byte harmless: the target slot
 * is the one NOT holding the newest valid record; its magic[0] is voided
 * first, then bytes 1..71 (body, then the CRC at the end) are written, and
 * magic[0] last. Until that last byte lands the target is invalid and the
 * other slot (untouched) is what load returns.
 *
 * Written for flash on the AVR: one loop (xfer) walks a slot's bytes 0..71
 * between the storage and a record, computing the CRC on the way, and
 * serves reading, comparing, voiding and writing (a write voids byte 0 as it
 * passes it and commits byte 0 after the loop, which is the order above);
 * the in-memory codec (encode, parse, decode) is that same loop on a RAM
 * store. No slot image buffer: the bytes go straight to and from the
 * record's own fields. Load, save and clear share one frame and one search
 * of the newest slot (update). The positive-definite check is the core's
 * Cholesky and the finite check the core's, and every limit compare is one
 * helper.
 */
#include "ifit_record.h"

#include <math.h>
#include <stddef.h>
#include <string.h>

#include "ifit_linalg.h"  /* ifit_chol, ifit_finite: shared with the fit */
#include "ifit_pgm.h"     /* strings and tables in flash on AVR */
#include "ifit_shell.h"   /* ifit_shell_nth: the walk of a NUL-separated list */

#define IFIT_REC_NO_SLOT 0xFFu

/* ---- status names and messages (one flash list each, NUL-separated) --- */

static const char rec_names[] IFIT_FLASH =
    "ok\0bad_arg\0none\0magic\0version\0crc\0model\0source\0full_scale\0"
    "not_finite\0field\0offset\0asymmetric\0not_pd\0scale\0quality\0fit\0"
    "write\0coverage\0uncertain\0unknown";

/* The n-th string of a list of IFIT_REC_STATUS_COUNT + 1; past the end, the
 * last one ("unknown"). The walk is the shell's (one copy in flash). */
static const char *rec_nth(const char *list, ifit_rec_status n) {
  return ifit_shell_nth(list, IFIT_REC_STATUS_COUNT + 1u,
                        n > IFIT_REC_STATUS_COUNT ? IFIT_REC_STATUS_COUNT : n);
}

const char *ifit_rec_status_name(ifit_rec_status s) { return rec_nth(rec_names, s); }

#if IFIT_MESSAGES
/* Short (they follow the name on the wire, and the host client shows them as
 * they are) and never longer than 30 characters. */
static const char rec_messages[] IFIT_FLASH =
    "no error\0"
    "bad argument\0"
    "nothing stored\0"
    "empty slot\0"
    "unknown version\0"
    "CRC mismatch\0"
    "unknown model\0"
    "unknown source\0"
    "not 2, 4, 8 or 12 gauss\0"
    "NaN or infinity\0"
    "not 100..1000 mgauss\0"
    "beyond 32768 counts\0"
    "A_inv not symmetric\0"
    "A_inv not positive definite\0"
    "det(A_inv) field^3 not 1\0"
    "res or cov not in 0..1\0"
    "fit failed\0"
    "write not kept\0"
    "too few directions seen\0"
    "predicted error too large\0"
    "unknown";

const char *ifit_rec_status_message(ifit_rec_status s) { return rec_nth(rec_messages, s); }
#else
/* The NUL that ends the name list: an empty string in flash. */
const char *ifit_rec_status_message(ifit_rec_status s) {
  (void)s;
  return rec_names + sizeof rec_names - 1;
}
#endif

/* ---- slot bytes <-> record ------------------------------------------------ */

/* The slot holds little-endian integers and IEEE-754 floats, which is how
 * every supported target (AVR, x86, ARM) keeps them in memory: so slot
 * bytes 3..69 are the record's own object bytes, in three runs. */
#if !defined(__BYTE_ORDER__) || __BYTE_ORDER__ != __ORDER_LITTLE_ENDIAN__
#error "ifit_record: the slot image needs a little-endian target"
#endif
#define REC_NF 15  /* a_inv[9], b[3], field, residual_rms, coverage, in a row */
typedef char ifit_rec_layout_check[
    (sizeof(float) == 4 && sizeof(ifit_record) == 68 && offsetof(ifit_record, seq) == 0 &&
     offsetof(ifit_record, model) == 2 && offsetof(ifit_record, source) == 3 &&
     offsetof(ifit_record, full_scale_gauss) == 4 && offsetof(ifit_record, n) == 6 &&
     offsetof(ifit_record, a_inv) == IFIT_REC_OFF_A_INV &&
     offsetof(ifit_record, coverage) == IFIT_REC_OFF_COVERAGE &&
     offsetof(ifit_result, coverage) ==
         offsetof(ifit_result, a_inv) + (REC_NF - 1) * sizeof(float) &&
     IFIT_REC_OFF_SEQ == 3 && IFIT_REC_OFF_FULL_SCALE == 7 && IFIT_REC_OFF_N == 68 &&
     IFIT_REC_OFF_CRC == 70 && IFIT_REC_SIZE == 72)
        ? 1
        : -1];

/* Modes of xfer, as bit sets (a bit test is the cheapest branch on AVR). */
#define X_FILL   1u  /* the slot's body bytes go into the record */
#define X_VALID  2u  /* then validate the record */
#define X_STORE  4u  /* write the storage (else compare with it) */
#define X_ONLY0  8u  /* stop after byte 0 */
#define X_PARSE  X_FILL              /* slot -> record: magic, version, CRC */
#define X_READ   (X_FILL | X_VALID)  /* the same, then validate */
#define X_CMP    0u                  /* does the slot hold exactly the image of the record? */
#define X_VOID   (X_STORE | X_ONLY0) /* void the slot: magic[0] -> 0x00 if it is 0x49 */
#define X_WRITE  X_STORE             /* void, image of the record -> bytes 1..71, commit byte 0 */

static uint8_t rd(const ifit_rec_store *st, uint16_t addr) { return st->read(st->ctx, addr); }

/* A write, then read back: 1 if the storage kept it. */
static IFIT_NOINLINE uint8_t write_byte(const ifit_rec_store *st, uint16_t addr, uint8_t v) {
  st->write(st->ctx, addr, v);
  return rd(st, addr) == v;
}

/* Image bytes 0..2: magic, version. */
static const uint8_t rec_head[3] IFIT_FLASH = {IFIT_REC_MAGIC0, IFIT_REC_MAGIC1, IFIT_REC_VERSION};

/* Slot `slot` and *rec, byte by byte from 0 to 71. Image byte k (3..69) is
 * record byte k - 3 for seq, model, source and full scale (3..7), k for the
 * 15 floats (8..67), k - 62 for n (68..69); rec->seq is the sequence number
 * written.
 * X_PARSE / X_READ: the first failed check, in byte order, which is the
 * documented order magic, version, CRC (then validate); a failure leaves
 * *rec partly filled. X_CMP: OK if every byte matches. X_VOID (rec unused)
 * and X_WRITE: OK, or IFIT_REC_E_WRITE at the first byte the storage did not
 * keep; X_WRITE voids byte 0, writes 1..71 and commits byte 0 last (rec is
 * only read). */
static IFIT_NOINLINE ifit_rec_status xfer(const ifit_rec_store *st, uint8_t slot,
                                          ifit_record *rec, uint8_t mode) {
  const uint16_t addr = (uint16_t)(st->base + (uint8_t)(slot * IFIT_REC_SIZE));
  uint16_t crc = 0xFFFFu;
  uint8_t i = 0;
  do {
    const uint16_t at = (uint16_t)(addr + i);
    const uint8_t got = rd(st, at);
    uint8_t *p = NULL, v;
    if (i < IFIT_REC_OFF_SEQ) {
      v = ifit_flash_u8(&rec_head[i]);
    } else if (i < IFIT_REC_OFF_CRC) {
      p = (uint8_t *)rec + (i < IFIT_REC_OFF_A_INV ? i - IFIT_REC_OFF_SEQ
                            : i < IFIT_REC_OFF_N   ? i
                                                   : i - (IFIT_REC_OFF_N - 6));
      v = *p;
    } else {
      v = (uint8_t)crc;  /* little-endian: low byte at 70, then the high one */
      crc >>= 8;
    }
    if (mode & X_STORE) {
      /* Byte 0 is voided first (only if it holds the magic), so the slot
       * stays invalid until the commit after the loop. EEPROM.update rule:
       * a byte is written only if it differs, then read back. */
      uint8_t u = v;
      if (i == 0) u = got == IFIT_REC_MAGIC0 ? IFIT_REC_MAGIC0_VOID : got;
      if (got != u && !write_byte(st, at, u)) return IFIT_REC_E_WRITE;
      if (mode & X_ONLY0) return IFIT_REC_OK;
    } else {
      if (p && (mode & X_FILL)) {
        *p = got;
      } else if (got != v) {
        return i < IFIT_REC_OFF_SEQ ? IFIT_REC_E_MAGIC + (i >> 1) : IFIT_REC_E_CRC;
      }
      v = got;
    }
    if (i < IFIT_REC_OFF_CRC) {
      /* CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, no reflection) of the
       * image bytes 0..69, bitwise: a 512-byte table would not fit */
      crc ^= (uint16_t)((uint16_t)v << 8);
      for (uint8_t bit = 0; bit < 8; bit++)
        crc = (crc & 0x8000u) ? (uint16_t)((crc << 1) ^ 0x1021u) : (uint16_t)(crc << 1);
    }
  } while (++i < IFIT_REC_SIZE);
  /* The commit: byte 0 was verified not to hold the magic, so it differs. */
  if (mode & X_STORE) return write_byte(st, addr, IFIT_REC_MAGIC0) ? IFIT_REC_OK : IFIT_REC_E_WRITE;
  return mode & X_VALID ? ifit_rec_validate(rec) : IFIT_REC_OK;
}

/* s, with *out zeroed unless s is OK. */
static IFIT_NOINLINE ifit_rec_status zero_unless_ok(ifit_rec_status s, ifit_record *out) {
  if (s != IFIT_REC_OK) memset(out, 0, sizeof *out);
  return s;
}

/* ---- in memory: the same loop on a RAM "store" ------------------------------ */

static uint8_t ram_read(void *ctx, uint16_t addr) { return ((const uint8_t *)ctx)[addr]; }
static void ram_write(void *ctx, uint16_t addr, uint8_t v) { ((uint8_t *)ctx)[addr] = v; }

/* xfer on the 72 bytes at img (only read unless mode is X_WRITE). */
static ifit_rec_status ram_xfer(const uint8_t *img, ifit_record *rec, uint8_t mode) {
  const ifit_rec_store st = {ram_read, ram_write, (void *)(uintptr_t)img, 0, IFIT_REC_SIZE};
  return xfer(&st, 0, rec, mode);
}

void ifit_rec_encode(const ifit_record *r, uint8_t out[IFIT_REC_SIZE]) {
  if (!r || !out) return;
  memset(out, 0, IFIT_REC_SIZE);  /* xfer reads each byte before it writes it */
  (void)ram_xfer(out, (ifit_record *)(uintptr_t)r, X_WRITE);  /* only read in this mode */
}

static ifit_rec_status codec(const uint8_t *in, ifit_record *out, uint8_t mode) {
  if (!out) return IFIT_REC_E_BAD_ARG;
  memset(out, 0, sizeof *out);  /* also the reserved byte, which no slot byte fills */
  return zero_unless_ok(in ? ram_xfer(in, out, mode) : IFIT_REC_E_BAD_ARG, out);
}

ifit_rec_status ifit_rec_parse(const uint8_t in[IFIT_REC_SIZE], ifit_record *out) {
  return codec(in, out, X_PARSE);
}

ifit_rec_status ifit_rec_decode(const uint8_t in[IFIT_REC_SIZE], ifit_record *out) {
  return codec(in, out, X_READ);
}

/* ---- validation --------------------------------------------------------- */

/* A float from a flash table (one out-of-line copy of the read). */
IFIT_AFTER_FP static IFIT_NOINLINE float flash_f32(const float *p) {
#if defined(__AVR__)
  return pgm_read_float(p);
#else
  return *p;
#endif
}

static const float fs_mgauss[4] IFIT_FLASH = {0.080f, 0.160f, 0.320f, 0.479f};

/* Indexed by full_scale_gauss / 4 (2, 4, 8, 12 -> 0, 1, 2, 3): 2, or a
 * multiple of 4 from 4 to 12 (no bit but 2 and 3 set). */
IFIT_AFTER_FP float ifit_rec_mgauss_per_count(uint8_t full_scale_gauss) {
  float f = 0.0f;
  if (full_scale_gauss == 2 || (full_scale_gauss != 0 && !(full_scale_gauss & 0xF3u)))
    f = flash_f32(&fs_mgauss[full_scale_gauss >> 2]);
  return f;
}
/* Limits {lo, hi} in flash and one compare helper: each check is then a
 * short call. */
#define LIM_FIELD   0  /* mgauss */
#define LIM_OFFSET  1  /* b_i, counts */
#define LIM_SCALE   2  /* det(A_inv) field^3 */
#define LIM_UNIT    3  /* residual_rms, coverage */
static const float limits[4][2] IFIT_FLASH = {
    {IFIT_REC_FIELD_MIN_MGAUSS, IFIT_REC_FIELD_MAX_MGAUSS},
    {-IFIT_REC_OFFSET_MAX_COUNTS, IFIT_REC_OFFSET_MAX_COUNTS},
    {1.0f - IFIT_REC_SCALE_TOL, 1.0f + IFIT_REC_SCALE_TOL},
    {0.0f, 1.0f},
};

/* lo <= x <= hi for limit pair k (-0 counts as 0); false for NaN. */
IFIT_AFTER_FP static IFIT_NOINLINE uint8_t in_range(float x, uint8_t k) {
  IFIT_SAVES("r16", "r17");  /* closes the gap above r12..r15 (see ifit_pgm.h) */
  return x >= flash_f32(&limits[k][0]) && x <= flash_f32(&limits[k][1]);
}

/* The checks of docs/RECORD.md in their order, which is also the order of
 * their codes: s is the code of the check under way. */
typedef char ifit_rec_order_check[
    (IFIT_REC_E_SOURCE == IFIT_REC_E_MODEL + 1 && IFIT_REC_E_FULL_SCALE == IFIT_REC_E_MODEL + 2 &&
     IFIT_REC_E_NOT_FINITE == IFIT_REC_E_MODEL + 3 && IFIT_REC_E_FIELD == IFIT_REC_E_MODEL + 4 &&
     IFIT_REC_E_OFFSET == IFIT_REC_E_MODEL + 5 && IFIT_REC_E_ASYMMETRIC == IFIT_REC_E_MODEL + 6 &&
     IFIT_REC_E_NOT_PD == IFIT_REC_E_MODEL + 7 && IFIT_REC_E_SCALE == IFIT_REC_E_MODEL + 8 &&
     IFIT_REC_E_QUALITY == IFIT_REC_E_MODEL + 9) ? 1 : -1];

IFIT_AFTER_FP ifit_rec_status ifit_rec_validate(const ifit_record *r) {
  const float *a;
  float per_count, diag = 0.0f, tol, l[IFIT_PK_SIZE(3)];
  uint32_t fs_ok;
  uint8_t k;
  ifit_rec_status s = IFIT_REC_E_MODEL;
  if (!r) return IFIT_REC_E_BAD_ARG;
  if ((uint8_t)(r->model - IFIT_MODEL_SPHERE) > IFIT_MODEL_PLANAR - IFIT_MODEL_SPHERE) return s;
  if (r->source >= IFIT_REC_SRC_COUNT) return ++s;  /* source */
  per_count = ifit_rec_mgauss_per_count(r->full_scale_gauss);
  s = IFIT_REC_E_FULL_SCALE;
  memcpy(&fs_ok, &per_count, sizeof fs_ok);  /* exactly +0, all bits 0, if unknown */
  if (!fs_ok) return s;
  a = (const float *)((const uint8_t *)r + offsetof(ifit_record, a_inv));  /* the 15 floats */
  if (!ifit_finite(a, REC_NF)) return ++s;  /* not_finite */
  s = IFIT_REC_E_FIELD;
  if (!in_range(r->field * per_count, LIM_FIELD)) return s;
  s++;  /* offset */
  for (k = 0; k < 3; k++) {
    if (!in_range(r->b[k], LIM_OFFSET)) return s;
  }
  for (const float *d = a; d < a + 9; d += 4) {
    diag = ifit_max(diag, fabsf(*d));  /* largest |a_kk|: the matrix's scale */
  }
  s++;  /* asymmetric */
  tol = diag * IFIT_REC_SYM_TOL;
  /* field A_inv, packed: det(field A_inv) = det(A_inv) field^3 for check 9. */
  {
    /* a_m = a_ij (m = 3i + j) against its mirror a_ji at 3j + i = 3m - 8i;
     * the lower triangle (j <= i), by rows, is IFIT_PK order */
    float *o = l;
    uint8_t i = 0, j = 0;
    for (k = 0; k < 9; k++) {
      const float x = a[k];
      if (fabsf(x - a[(uint8_t)(3 * k - 8 * i)]) > tol) return s;
      if (j <= i) *o++ = x * r->field;
      if (++j == 3) {
        j = 0;
        i++;
      }
    }
  }
  s++;  /* not_pd: positive definite exactly when every Cholesky pivot is positive
         * (for a symmetric matrix the same as Sylvester's leading minors) */
  if (!ifit_chol(l, 3)) return s;
  s++;  /* scale: h = A_inv (m - b) lands on the unit sphere only if
         * det(A_inv) field^3 = 1; that det is (l00 l11 l22)^2 */
  tol = l[IFIT_PK(0, 0)] * l[IFIT_PK(1, 1)] * l[IFIT_PK(2, 2)];
  if (!in_range(tol * tol, LIM_SCALE)) return s;
  s++;  /* quality */
  if (!in_range(r->residual_rms, LIM_UNIT) || !in_range(r->coverage, LIM_UNIT)) return s;
  return IFIT_REC_OK;
}

/* ---- storage ------------------------------------------------------------ */

/* The newest valid slot and its sequence number (registers, not memory). */
typedef struct {
  uint8_t slot;  /* IFIT_REC_NO_SLOT: none */
  uint16_t seq;
} newest;

/* base + size <= 65536, written as 16-bit arithmetic (size >= 144 > 0). */
IFIT_NOINLINE static uint8_t store_ok(const ifit_rec_store *st) {
  return st && st->read && st->write && st->size >= IFIT_REC_SLOTS * IFIT_REC_SIZE &&
         st->base <= (uint16_t)(0u - st->size);
}

/* A tie goes to slot 0. Newer is modulo 2^16 (littlefs lfs_scmp): a - b in
 * 1..32767. *b is scratch (left holding the last slot read). */
static newest newest_slot(const ifit_rec_store *st, ifit_record *b) {
  newest n = {IFIT_REC_NO_SLOT, 0};
  for (uint8_t s = 0; s < IFIT_REC_SLOTS; s++) {
    if (xfer(st, s, b, X_READ) != IFIT_REC_OK) continue;
    if (n.slot == IFIT_REC_NO_SLOT || (uint16_t)(b->seq - n.seq - 1u) < 0x7FFFu) {
      n.slot = s;
      n.seq = b->seq;
    }
  }
  return n;
}

ifit_rec_status ifit_rec_read_slot(const ifit_rec_store *st, uint8_t slot, ifit_record *out) {
  ifit_rec_status s = IFIT_REC_E_BAD_ARG;
  if (!out) return s;
  out->reserved = 0;  /* no slot byte fills it */
  if (store_ok(st) && slot < IFIT_REC_SLOTS) s = xfer(st, slot, out, X_READ);
  return zero_unless_ok(s, out);
}

/* Load into out (r NULL), save r (out NULL), or clear (both NULL): one
 * frame and one search for all three. */
static IFIT_NOINLINE ifit_rec_status update(const ifit_rec_store *st, const ifit_record *r,
                                            ifit_record *out) {
  ifit_record w;
  newest n;
  uint8_t other;
  ifit_rec_status s = IFIT_REC_E_BAD_ARG;
  if (!store_ok(st)) return s;
  if (r) {
    s = ifit_rec_validate(r);
    if (s != IFIT_REC_OK) return s;
  }
  n = newest_slot(st, &w);
  if (out) return n.slot == IFIT_REC_NO_SLOT ? IFIT_REC_E_NONE : xfer(st, n.slot, out, X_READ);
  other = n.slot == 0;  /* the slot not holding the newest; slot A if none is valid */
  if (!r) {
    /* Clear: the older slot first, so a cut in between leaves the newest,
     * never brings back the older. */
    s = xfer(st, other, NULL, X_VOID);
    return s != IFIT_REC_OK ? s : xfer(st, !other, NULL, X_VOID);
  }
  w = *r;
  w.seq = n.seq;
  if (n.slot != IFIT_REC_NO_SLOT) {
    /* The same calibration is already newest if its image matches byte for byte. */
    if (xfer(st, n.slot, &w, X_CMP) == IFIT_REC_OK) return IFIT_REC_OK;
    w.seq++;
  }
  return xfer(st, other, &w, X_WRITE);
}

IFIT_NO_SHRINK_WRAP ifit_rec_status ifit_rec_load(const ifit_rec_store *st, ifit_record *out) {
  if (!out) return IFIT_REC_E_BAD_ARG;
  out->reserved = 0;  /* no slot byte fills it */
  return zero_unless_ok(update(st, NULL, out), out);
}

ifit_rec_status ifit_rec_save(const ifit_rec_store *st, const ifit_record *r) {
  return r ? update(st, r, NULL) : IFIT_REC_E_BAD_ARG;
}

ifit_rec_status ifit_rec_clear(const ifit_rec_store *st) { return update(st, NULL, NULL); }

/* ---- conversion to and from ifit_result ---------------------------------- */

#define REC_FLOAT_BYTES (REC_NF * sizeof(float))

ifit_rec_status ifit_rec_from_result(const ifit_result *res, uint8_t source,
                                     uint8_t full_scale_gauss, ifit_record *out) {
  ifit_rec_status s;
  if (!out) return IFIT_REC_E_BAD_ARG;
  memset(out, 0, sizeof *out);
  if (!res) return IFIT_REC_E_BAD_ARG;
  if (res->status != IFIT_OK) return IFIT_REC_E_FIT;
  out->model = res->model;
  out->source = source;
  out->full_scale_gauss = full_scale_gauss;
  out->n = res->n;
  memcpy((uint8_t *)out + offsetof(ifit_record, a_inv),  /* the 15 floats, in a row in both */
         (const uint8_t *)res + offsetof(ifit_result, a_inv), REC_FLOAT_BYTES);
  s = ifit_rec_validate(out);
  if (s != IFIT_REC_OK) memset(out, 0, sizeof *out);
  return s;
}

/* to_result leaves status, reason and branch at zero, which must mean this: */
typedef char ifit_rec_zero_check[(IFIT_OK == 0 && IFIT_REASON_REQUESTED == 0 &&
                                  IFIT_BRANCH_LG == 0) ? 1 : -1];

void ifit_rec_to_result(const ifit_record *r, ifit_result *out) {
  if (!r || !out) return;
  memset(out, 0, sizeof *out);
  out->model = r->model;
  out->n = r->n;
  memcpy((uint8_t *)out + offsetof(ifit_result, a_inv),
         (const uint8_t *)r + offsetof(ifit_record, a_inv), REC_FLOAT_BYTES);
}
