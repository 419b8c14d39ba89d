/*
 * The calibration commands (cal ..., feed) and the end of a collection.
 *
 * A collection ends in cal stop, or by itself when the engine reaches its
 * target (then `! cal done` / `! cal failed` reports it). Either way the
 * result is reported; for a sensor collection it becomes the calibration
 * in use only if the fit succeeded AND its record passes ifit_rec_validate
 * (plausible field, offsets, a unit-sphere A_inv), and with autosave it is
 * stored first, so a failed EEPROM write leaves the calibration in use as
 * it was. A host collection (`cal start ... host`, fed with `feed`) is only
 * reported: the calibration in use, its saved state and the EEPROM stay as
 * they were (ironfit verify compares such a fit with its reference).
 */
#include <stddef.h>
#include <string.h>

#include "ifit_dev_int.h"
#include "ifit_shell.h"
#include "ifit_text.h"

static uint8_t cal_saved(const ifit_device *dev) { return (dev->flags & IFIT_DEV_F_SAVED) != 0u; }

void ifit_dev_set_saved(ifit_device *dev, uint8_t saved) {
  dev->flags = saved ? (uint8_t)(dev->flags | IFIT_DEV_F_SAVED)
                     : (uint8_t)(dev->flags & ~IFIT_DEV_F_SAVED);
}

/* One copy of the record's copy loop for every new calibration. */
IFIT_NOINLINE void ifit_dev_use_cal(ifit_device *dev, const ifit_record *r, uint8_t saved) {
  dev->cal = *r;
  ifit_dev_set_saved(dev, saved);
}

void ifit_dev_set_identity(ifit_device *dev) {
  memset(&dev->cal, 0, sizeof dev->cal);
  for (uint8_t i = 0; i < 9u; i += 4u) {
    dev->cal.a_inv[i] = 1.0f;  /* the diagonal: cal get prints it */
  }
  ifit_dev_set_saved(dev, 0);
}

/* " saved=yes seq=S" or " saved=no" (also the report's, F_SUB). */
const char ifit_dev_sub_saved[] IFIT_FLASH = " saved=yes" F_SUB SUB_SEQ;
const char ifit_dev_sub_unsaved[] IFIT_FLASH = " saved=no";
static void saved_fields(const ifit_device *dev, uint8_t saved, const ifit_record *r) {
  ifit_dev_print(dev, saved ? ifit_dev_sub_saved : ifit_dev_sub_unsaved, r);
}

const char ifit_dev_cal_active[] IFIT_FLASH = "* cal active";

void ifit_dev_cal_fields(const ifit_device *dev, const char *prefix, const ifit_record *r,
                         uint8_t saved) {
  ifit_dev_print(dev, prefix, r);
  if (r == NULL) {
    ifit_dev_print(dev, IFIT_P(" none"), r);
    return;
  }
  if (r->model == 0u) {
    ifit_dev_print(dev, IFIT_P(" model=identity"), r);
    return;
  }
  ifit_dev_print(dev, IFIT_P(F_SUB SUB_MODEL " status=ok n=" F_U16 R_N F_SUB
                             SUB_NUMBERS " fs=" F_U8 R_FS " source=" F_NAME R_SRC N_SOURCE),
                 r);
  saved_fields(dev, saved, r);
}

void ifit_dev_cal_boot(ifit_device *dev) {
  if (ifit_rec_load(dev->io->store, &dev->cal) == IFIT_REC_OK) {
    ifit_dev_set_saved(dev, 1);
  } else {
    ifit_dev_set_identity(dev);
  }
}

/* ---- solving, reporting, accepting ----------------------------------------- */

/* Stores *r; r->seq becomes the stored sequence number. IFIT_ERR_EEPROM
 * unless the save kept it and it loads back as the newest record. The save
 * reads back every byte it writes (ifit_rec_save), so a kept record is the
 * one asked for; loading it gives its sequence number. */
uint8_t ifit_dev_save_verified(const ifit_device *dev, ifit_record *r) {
  ifit_record back;
  if (ifit_rec_save(dev->io->store, r) != IFIT_REC_OK ||
      ifit_rec_load(dev->io->store, &back) != IFIT_REC_OK) {
    return IFIT_ERR_EEPROM;
  }
  r->seq = back.seq;
  return 0;
}

/* What the end of a collection reports: the result as a record (what would
 * be used and stored), the fit's own fields, and the bytes the report
 * formats choose by (F_IF, F_IFZ: nonzero or zero). */
typedef struct {
  ifit_record rec;
  float   err_deg;   /* the fit's predicted worst-direction error, degrees */
  float   mres[3];   /* the model residuals of an auto fit */
  uint8_t status;    /* ifit_status of the fit: IFIT_OK (0) when it succeeded */
  uint8_t branch, reason;
  uint8_t bic;       /* auto on 3-D data: the model residuals are sent */
  uint8_t why;       /* ifit_rec_status of a calibration the validation refused, else 0 */
  uint8_t eeprom;    /* IFIT_ERR_EEPROM when autosave failed, else 0 */
  uint8_t good;      /* the fit succeeded and nothing went wrong after it */
  uint8_t host;      /* a host collection: only reported */
  uint8_t saved;     /* (a good sensor collection) stored by autosave */
  uint8_t hint;      /* refused for its coverage: which way to turn (IFIT_ENG_HINT_*) */
} report;
#define X_ERR     "\x44"
#define X_MRES    "\x48"
#define X_STATUS  "\x54"
#define X_BRANCH  "\x55"
#define X_REASON  "\x56"
#define X_BIC     "\x57"
#define X_WHY     "\x58"
#define X_EEPROM  "\x59"
#define X_GOOD    "\x5A"
#define X_HOST    "\x5B"
#define X_SAVED   "\x5C"
#define X_HINT    "\x5D"
typedef char ifit_dev_check_report[offsetof(report, err_deg) == 0x44 && offsetof(report, mres) == 0x48 &&
                                           offsetof(report, status) == 0x54 &&
                                           offsetof(report, saved) == 0x5C &&
                                           offsetof(report, hint) == 0x5D ? 1 : -1];

/* Shared by both reports (F_SUB, ifit_dev_out.c's table): the numbers
 * after the status, and how a good result ends its line (" source=host",
 * " saved=yes seq=S", " saved=no"). */
const char ifit_dev_sub_report[] IFIT_FLASH =
    F_SUB SUB_MODEL " n=" F_U16 R_N F_IFZ X_STATUS F_SUB SUB_NUMBERS " perr=" F_FIX2 X_ERR F_FI " fs=" F_U8 R_FS
    F_IF X_HINT " hint=" F_NAME X_HINT N_HINT F_FI;
const char ifit_dev_sub_tail[] IFIT_FLASH =
    F_IF X_HOST " source=host" F_FI F_IFZ X_HOST F_IF X_SAVED F_SUB SUB_SAVED F_FI
    F_IFZ X_SAVED F_SUB SUB_UNSAVED F_FI F_FI;
#define REPORT F_SUB SUB_REPORT
#define TAIL F_SUB SUB_TAIL

static const char RESULT_LINES[] IFIT_FLASH =
    "* result status=" F_NAME X_STATUS N_STATUS REPORT
    F_IFZ X_STATUS " branch=" F_NAME X_BRANCH N_BRANCH " reason=" F_NAME X_REASON N_REASON "\n" F_SUB SUB_MATRIX
      F_IF X_BIC "* residuals sphere=" F_SCI X_MRES " axis=" F_SCI "\x4C" " full=" F_SCI "\x50" "\n" F_FI
    F_FI F_IF X_STATUS "\nerr " F_NAME X_STATUS N_STATUS F_MSG(X_STATUS N_STATUSMSG) "\n" F_FI
    F_IF X_WHY "err invalid_cal " F_NAME X_WHY N_RECST F_MSG(X_WHY N_RECMSG) "\n" F_FI
    F_IF X_EEPROM "err " F_NAME X_EEPROM N_ERR F_MSG(X_EEPROM N_ERRMSG) "\n" F_FI
    F_IF X_GOOD "ok" F_SUB SUB_MODEL TAIL "\n" F_FI;

static const char EVENT_LINE[] IFIT_FLASH =
    "! cal " F_IF X_GOOD "done status=ok" F_FI
    F_IFZ X_GOOD "failed status=" F_IF X_STATUS F_NAME X_STATUS N_STATUS F_FI
      F_IF X_WHY "invalid_cal reason=" F_NAME X_WHY N_RECST F_FI F_IF X_EEPROM "eeprom" F_FI F_FI
    REPORT F_IF X_GOOD TAIL F_FI "\n";
typedef char ifit_dev_check_ok_is_zero[IFIT_OK == 0 && IFIT_REC_OK == 0 && IFIT_REC_SRC_BOARD == 0 ? 1 : -1];

typedef char ifit_dev_check_report_copy[
    offsetof(report, rec) == 0 && offsetof(ifit_record, a_inv) == offsetof(ifit_result, a_inv) &&
            offsetof(ifit_record, coverage) == offsetof(ifit_result, coverage) &&
            sizeof(ifit_record) == offsetof(ifit_record, coverage) + sizeof(float) &&
            offsetof(report, err_deg) == sizeof(ifit_record) &&
            offsetof(report, err_deg) == offsetof(ifit_result, error_deg) &&
            offsetof(report, mres) == offsetof(ifit_result, model_residual) &&
            sizeof(((report *)0)->mres) == sizeof(((ifit_result *)0)->model_residual)
        ? 1 : -1];

/* The top 16 bits of a float (sign, exponent, 7 bits of significand): for
 * x >= 0 and a limit with zero low bits, x < limit iff they are below the
 * limit's. */
static uint16_t float_high(const float *x) {
  uint16_t h;
  memcpy(&h, (const char *)x + 2, sizeof h);  /* little-endian (ifit_record.c) */
  return h;
}

/* Whether the board trusts a good fit of a sensor collection that passed
 * validation (docs/MODELS.md, "When the board refuses"): IFIT_REC_OK, or
 * IFIT_REC_E_COVERAGE (too few directions seen, for what the data fix) or
 * IFIT_REC_E_UNCERTAIN. Both numbers are >= 0 (validated, and a square
 * root), so their bits order as they do; a NaN error lies above all
 * (limits: ifit_device.h, whose tests check their bits). */
static IFIT_NOINLINE uint8_t distrust(const ifit_result *res, uint16_t gated) {
  const uint8_t partial = float_high(&res->coverage) < IFIT_DEV_COV_MIN_HIGH;
  /* without IFIT_ALS partial coverage is never enough: the uncorrected
   * fit's noise bias, which the prediction leaves out, grows as it shrinks;
   * with it, not after spikes (IFIT_DEV_PARTIAL_GATED_MAX). And no fit
   * whose noise estimate was rejected is used (the spread is more than
   * sensor noise: spikes, or a field that changes) */
  if (!res->noise_rejected && !(partial && (!IFIT_ALS || gated > IFIT_DEV_PARTIAL_GATED_MAX)) &&
      float_high(&res->error_deg) < (partial ? IFIT_DEV_ERR_PARTIAL_HIGH : IFIT_DEV_ERR_MAX_HIGH)) {
    return IFIT_REC_OK;
  }
  return partial ? IFIT_REC_E_COVERAGE : IFIT_REC_E_UNCERTAIN;
}

/* After a solve: for a good fit of a sensor collection, make it the
 * calibration in use (saved first with autosave); then report it (cal stop:
 * `* result` lines and the final line; a collection that ended by itself:
 * one `! cal` event line). */
static IFIT_NOINLINE void finish(ifit_device *dev, const ifit_result *res, uint8_t event) {
  report x;
  memset(&x, 0, sizeof x);  /* source: board */
  x.rec.model = res->model;
  x.rec.full_scale_gauss = dev->coll_fs;
  x.rec.n = res->n;
  /* a_inv .. coverage, the predicted error and the model residuals: at the
   * same offsets in both (checked above), so one copy */
  memcpy(x.rec.a_inv, res->a_inv, offsetof(report, mres) + sizeof x.mres - offsetof(ifit_record, a_inv));
  x.status = res->status;
  x.branch = res->branch;
  x.reason = res->reason;
  x.bic = x.reason == IFIT_REASON_BIC;
  x.host = dev->eng.source == IFIT_ENG_SRC_HOST;
  x.good = x.status == IFIT_OK;
  if (x.good && !x.host) {
    x.why = ifit_rec_validate(&x.rec);
    if (x.why == IFIT_REC_OK) {
      x.why = distrust(res, dev->eng.gated);
    }
    if (x.why == IFIT_REC_E_COVERAGE) {
      /* with the way to turn */
      ifit_eng_progress p;
      ifit_engine_progress(&dev->eng, &p);
      x.hint = p.hint;
    }
    x.saved = dev->set.autosave;
    if (x.why == IFIT_REC_OK && x.saved) {
      x.eeprom = ifit_dev_save_verified(dev, &x.rec);
    }
    x.good = (x.why | x.eeprom) == 0u;
    if (x.good) {
      ifit_dev_use_cal(dev, &x.rec, x.saved);
    }
  }
  ifit_dev_print(dev, event ? EVENT_LINE : RESULT_LINES, &x);
}

/* Ends the collection and reports it; IFIT_ERR_NOT_COLLECTING if none runs.
 * The result is in this frame only while the fit runs and is reported; the
 * fit's scratch is `work` (ifit_engine_stop). */
static IFIT_NOINLINE IFIT_NO_SHRINK_WRAP uint8_t solve(ifit_device *dev, uint8_t event,
                                                        void *work) {
  ifit_result res;
  if (ifit_engine_stop(&dev->eng, &res, work) != IFIT_ENG_OK) {
    return IFIT_ERR_NOT_COLLECTING;
  }
  finish(dev, &res, event);
  return IFIT_DEV_REPLIED;  /* cal stop's final line is in the report */
}

void ifit_dev_cal_finish_event(ifit_device *dev, void *work) { (void)solve(dev, 1, work); }

/* A command's line is parsed before its handler runs, so cal stop and feed
 * lend the line buffer to the solve: the deepest stack of a calibration is
 * then IFIT_FIT_WORK_BYTES smaller. */
#define IDLE_LINE(dev) ((void *)(dev)->shell.buf)
typedef struct { char c; float f; } float_align;  /* offsetof(.., f): a float's alignment */
typedef char ifit_dev_check_idle_line[sizeof(((ifit_shell *)0)->buf) >= IFIT_FIT_WORK_BYTES &&
                                              offsetof(ifit_device, shell) % offsetof(float_align, f) == 0
                                          ? 1 : -1];

/* ---- commands --------------------------------------------------------------- */

IFIT_DEV_CMD(ifit_dev_cmd_cal_start) {
  (void)id;
  (void)argc;  /* a: model, target, host */
  if (dev->eng.state == IFIT_ENG_COLLECTING) {
    return IFIT_ERR_BUSY;
  }
  if ((uint8_t)a[2].i == IFIT_ENG_SRC_SENSOR && dev->sensor.status != 0u) {  /* A_HOST: 0 or 1 */
    return IFIT_ERR_SENSOR;
  }
  (void)ifit_engine_start(&dev->eng, (uint8_t)a[0].i, (uint16_t)a[1].i, (uint8_t)a[2].i);
  dev->coll_fs = dev->set.mag_fs;
  dev->flags |= IFIT_DEV_F_PROGRESS_SYNC;
  /* the arguments as little-endian int32s: model at 0, target at 4, source at 8 */
  ifit_dev_print(dev, IFIT_P("ok collecting model=" F_NAME AT0 N_MODEL " target=" F_U16 "\x04"
                             " source=" F_NAME "\x08" N_ENGSRC "\n"),
                 a);
  return 0;
}

/* `ok n=N` after cal sums and feed. */
static const char OK_N[] IFIT_FLASH = "ok n=" F_U16 AT0 "\n";

IFIT_DEV_CMD(ifit_dev_cmd_cal_report) {
  (void)a, (void)argc;
  if (id == IFIT_CMD_CAL_STATUS) {
    ifit_eng_progress p;
    ifit_engine_progress(&dev->eng, &p);
    ifit_dev_print(dev, IFIT_P("ok state=" F_NAME P_STATE N_STATE F_SUB SUB_PROGRESS
                               " model=" F_NAME P_MODEL N_MODEL " gated=" F_U16 P_GATED "\n"),
                   &p);
    return 0;
  }
  if (id == IFIT_CMD_CAL_GET) {
    ifit_dev_cal_fields(dev, ifit_dev_cal_active, &dev->cal, cal_saved(dev));
    ifit_dev_print(dev, IFIT_P("\n" F_SUB SUB_MATRIX "ok\n"), &dev->cal);
    return 0;
  }
  struct {  /* cal sums */
    uint8_t index;
    char    dec[IFIT_I96_DEC_SIZE];
  } s;
  for (s.index = 0; s.index < IFIT_MOM_COUNT; s.index++) {
    ifit_i96 v;
    (void)ifit_mom_get(&dev->eng.mom, s.index, &v);
    (void)ifit_i96_to_dec(&v, s.dec);
    ifit_dev_print(dev, IFIT_P("* S " F_U8 AT0 " " F_STR "\x01" "\n"), &s);
  }
  ifit_dev_print(dev, OK_N, &dev->eng.mom.n);
  return 0;
}

IFIT_DEV_CMD(ifit_dev_cmd_cal_stop) {
  (void)a, (void)argc, (void)id;
  return solve(dev, 0, IDLE_LINE(dev));
}

/* cal save, cal load, cal clear: the EEPROM record. */
IFIT_DEV_CMD(ifit_dev_cmd_cal_store) {
  (void)a, (void)argc;
  const ifit_rec_store *store = dev->io->store;
  ifit_record rec;
  const char *ok = IFIT_P("ok cleared\n");
  if (id == IFIT_CMD_CAL_CLEAR) {
    if (ifit_rec_clear(store) != IFIT_REC_OK || ifit_rec_load(store, &rec) != IFIT_REC_E_NONE) {
      return IFIT_ERR_EEPROM;
    }
    ifit_dev_set_identity(dev);
    if (dev->stream_kind != IFIT_DEV_STREAM_RAW && dev->stream_kind != IFIT_DEV_STREAM_MOTIONCAL) {
      dev->stream_kind = IFIT_DEV_STREAM_NONE;  /* calibrated kinds need a calibration */
    }
  } else {
    if (id == IFIT_CMD_CAL_SAVE) {
      if (!ifit_dev_has_cal(dev) || cal_saved(dev)) {
        return IFIT_ERR_NOTHING_TO_SAVE;
      }
      /* ifit_rec_save only reads the record, and save_verified sets its
       * seq only once it is stored: the calibration in use is saved as it
       * is, no copy. */
      if (ifit_dev_save_verified(dev, &dev->cal) != 0u) {
        return IFIT_ERR_EEPROM;
      }
      ok = IFIT_P("ok saved" F_SUB SUB_SEQ "\n");
    } else {
      if (ifit_rec_load(store, &rec) != IFIT_REC_OK) {
        return IFIT_ERR_NONE_STORED;
      }
      ifit_dev_use_cal(dev, &rec, 1);  /* the stored numbers and sequence number */
      ok = IFIT_P("ok loaded" F_SUB SUB_SEQ "\n");
    }
    ifit_dev_set_saved(dev, 1);
  }
  ifit_dev_print(dev, ok, &dev->cal);  /* saved or loaded: the calibration in use */
  return 0;
}

IFIT_DEV_CMD(ifit_dev_cmd_cal_set) {
  (void)id;
  (void)argc;  /* a: MODEL FS A11 A12 A13 A22 A23 A33 B1 B2 B3 FIELD */
  ifit_record rec;
  memset(&rec, 0, sizeof rec);
  /* Upper triangle to the symmetric matrix, row-major; then b and the field. */
  static const uint8_t FROM[13] IFIT_FLASH = {2, 3, 4, 3, 5, 6, 4, 6, 7, 8, 9, 10, 11};
  for (uint8_t i = 0; i < 13; i++) {  /* a_inv, b, field: 13 floats in a row */
    memcpy((uint8_t *)&rec + offsetof(ifit_record, a_inv) + 4u * i, &a[ifit_flash_u8(&FROM[i])].f,
           sizeof(float));
  }
  rec.model = (uint8_t)a[0].i;
  rec.source = IFIT_REC_SRC_HOST;
  rec.full_scale_gauss = (uint8_t)a[1].i;
  const uint8_t st = ifit_rec_validate(&rec);
  if (st != IFIT_REC_OK) {
    ifit_dev_print(dev, IFIT_P("err " F_SUB SUB_INVALID "\n"),
                   &st);
    return IFIT_DEV_REPLIED;
  }
  ifit_dev_use_cal(dev, &rec, 0);
  ifit_dev_print(dev, IFIT_P("ok set\n"), NULL);
  return 0;
}
typedef char ifit_dev_check_floats[offsetof(ifit_record, field) ==
                                           offsetof(ifit_record, a_inv) + 12u * sizeof(float) ? 1 : -1];

IFIT_DEV_CMD(ifit_dev_cmd_feed) {
  (void)id;
  (void)argc;  /* a: X Y Z */
  if (dev->eng.state != IFIT_ENG_COLLECTING || dev->eng.source != IFIT_ENG_SRC_HOST) {
    return IFIT_ERR_NOT_COLLECTING;
  }
  const ifit_eng_status st =
      ifit_engine_add(&dev->eng, (int16_t)a[0].i, (int16_t)a[1].i, (int16_t)a[2].i, 0);
  ifit_dev_print(dev, OK_N, &dev->eng.mom.n);
  if (st == IFIT_ENG_TARGET) {
    ifit_dev_cal_finish_event(dev, IDLE_LINE(dev));  /* after the reply: the event follows it */
  }
  return 0;
}
