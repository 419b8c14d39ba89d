/*
 * The line printer. A reply is a flash format whose fields read the struct
 * that holds the numbers (ifit_dev_int.h lists the field codes): one call
 * per line, no argument lists, and the same number formatting for every
 * line. Output goes to io->write a byte at a time, so the device keeps no
 * output buffer; droppable lines are checked for room before they start.
 */
#include <stddef.h>
#include <string.h>

#include "ifit_dev_int.h"
#include "ifit_shell.h"
#include "ifit_text.h"

/* ---- the offsets the formats use ---------------------------------------- */

#define IFIT_DEV_CHECK(name, cond) typedef char ifit_dev_check_##name[(cond) ? 1 : -1]
IFIT_DEV_CHECK(r_seq, offsetof(ifit_record, seq) == 0x00);
IFIT_DEV_CHECK(r_model, offsetof(ifit_record, model) == 0x02);
IFIT_DEV_CHECK(r_src, offsetof(ifit_record, source) == 0x03);
IFIT_DEV_CHECK(r_fs, offsetof(ifit_record, full_scale_gauss) == 0x04);
IFIT_DEV_CHECK(r_n, offsetof(ifit_record, n) == 0x06);
IFIT_DEV_CHECK(r_ainv, offsetof(ifit_record, a_inv) == 0x08);
IFIT_DEV_CHECK(r_b, offsetof(ifit_record, b) == 0x2C);
IFIT_DEV_CHECK(r_field, offsetof(ifit_record, field) == 0x38);
IFIT_DEV_CHECK(r_res, offsetof(ifit_record, residual_rms) == 0x3C);
IFIT_DEV_CHECK(r_cov, offsetof(ifit_record, coverage) == 0x40);
IFIT_DEV_CHECK(s_status, offsetof(ifit_result, status) == 0x00);
IFIT_DEV_CHECK(s_reason, offsetof(ifit_result, reason) == 0x02);
IFIT_DEV_CHECK(s_branch, offsetof(ifit_result, branch) == 0x03);
IFIT_DEV_CHECK(s_ainv, offsetof(ifit_result, a_inv) == 0x08);  /* .. coverage: as the record */
IFIT_DEV_CHECK(s_cov, offsetof(ifit_result, coverage) == 0x40);
IFIT_DEV_CHECK(s_err, offsetof(ifit_result, error_deg) == 0x44);
IFIT_DEV_CHECK(s_mres, offsetof(ifit_result, model_residual) == 0x48);
IFIT_DEV_CHECK(p_cov, offsetof(ifit_eng_progress, coverage) == 0x00);
IFIT_DEV_CHECK(p_res, offsetof(ifit_eng_progress, residual) == 0x04);
IFIT_DEV_CHECK(p_n, offsetof(ifit_eng_progress, n) == 0x08);
IFIT_DEV_CHECK(p_gated, offsetof(ifit_eng_progress, gated) == 0x0A);
IFIT_DEV_CHECK(p_hint, offsetof(ifit_eng_progress, hint) == 0x0C);
IFIT_DEV_CHECK(p_state, offsetof(ifit_eng_progress, state) == 0x0D);
IFIT_DEV_CHECK(p_model, offsetof(ifit_eng_progress, model) == 0x0E);
IFIT_DEV_CHECK(set_fs, offsetof(ifit_dev_settings, mag_fs) == 0x00);
IFIT_DEV_CHECK(set_odr, offsetof(ifit_dev_settings, mag_odr) == 0x01);
IFIT_DEV_CHECK(set_accel, offsetof(ifit_dev_settings, accel_fs) == 0x02);
IFIT_DEV_CHECK(sen_addr, offsetof(ifit_dev_sensor, addr) == 0x01);
IFIT_DEV_CHECK(sen_id, offsetof(ifit_dev_sensor, id) == 0x02);
IFIT_DEV_CHECK(d_sensor, offsetof(ifit_device, sensor) - offsetof(ifit_device, set) == 0x05);
IFIT_DEV_CHECK(d_cal_model, offsetof(ifit_device, cal) + offsetof(ifit_record, model) -
                                 offsetof(ifit_device, set) == 0x12);

/* ---- names -------------------------------------------------------------- */

/* The device's own names, found by position (N_SOURCE ... in ifit_dev_int.h). */
static const char NAMES[] IFIT_FLASH =
    "board\0host\0motioncal\0"                          /* 0: calibration sources */
    "lg\0frobenius\0"                                   /* 3: branches */
    "requested\0coplanar\0bic\0"                        /* 5: reasons */
    "sensor\0host\0"                                    /* 8: collection sources */
    "-\0raw\0cal\0unit\0heading\0motioncal\0"          /* 10: stream kinds */
    "mag_fs\0mag_odr\0accel_fs\0autosave\0progress\0"   /* 16: settings */
    "3.125\0" "6.25\0" "12.5\0"                        /* 21: data rates 3, 6, 12 */
    "auto\0sphere\0axis\0full\0planar";                /* 24: models (IFIT_MODEL_*) */
#define NAMES_ODR 21u
#define NAMES_COUNT 29u

typedef const char *(*name_fn)(uint8_t);
static const name_fn NAME_FNS[] IFIT_FLASH = {
  NULL,                  ifit_status_name,       ifit_rec_status_name,
  ifit_engine_state_name, ifit_engine_hint_name, ifit_shell_err_name,
  ifit_shell_usage,
#if IFIT_MESSAGES  /* no F_MSG fields otherwise */
  ifit_status_message,   ifit_rec_status_message, ifit_shell_err_message,
#endif
};
#define NAME_SENSOR 10u

#if defined(__AVR__)
#define flash_fn(p) ((name_fn)pgm_read_word(p))
#else
#define flash_fn(p) (*(p))
#endif

uint8_t ifit_dev_word_is(const char *word, const char *flash_s) {
  for (;; word++, flash_s++) {
    const char c = (char)ifit_flash_u8(flash_s);
    if (c != *word) {
      return 0;
    }
    if (c == '\0') {
      return 1;
    }
  }
}

uint8_t ifit_dev_lookup(const char *word, uint8_t first, uint8_t count) {
  uint8_t i = 0;
  for (; i < count && !ifit_dev_word_is(word, ifit_shell_nth(NAMES, NAMES_COUNT, first + i));
       i++) {
  }
  return i;
}

/* ---- output --------------------------------------------------------------- */

/* The byte goes out from the device's own cell, not from a stack frame of
 * this function (the printing functions take the device as const: the
 * cell is the one thing they change). */
void ifit_dev_ch(const ifit_device *dev, char c) {
  char *out = &((ifit_device *)(uintptr_t)dev)->out;
  *out = c;
  dev->io->write(dev->io->ctx, out, 1);
}

/* A NUL-terminated string from flash (in_flash 1) or RAM: one loop for both. */
static void put(const ifit_device *dev, const char *s, uint8_t in_flash) {
  for (char c; (c = in_flash ? (char)ifit_flash_u8(s) : *s) != '\0'; s++) {
    ifit_dev_ch(dev, c);
  }
}

uint8_t ifit_dev_room(const ifit_device *dev) {
  const ifit_dev_io *io = dev->io;
  return io->tx_free == NULL || io->tx_free(io->ctx) >= IFIT_DEV_DROP_LINE;
}

/* After libm (IFIT_AFTER_FP): rcalls to the multiply and the sensitivity. */
IFIT_AFTER_FP IFIT_NOINLINE float ifit_dev_ut_per_count(uint8_t fs) {
  return ifit_rec_mgauss_per_count(fs) * 0.1f;  /* 1 mgauss = 0.1 uT */
}

/* Field `code` of the value at b + off (b: the format's base). */
static void field(const ifit_device *dev, uint8_t code, const uint8_t *b, uint8_t off,
                  uint8_t list) {
  const uint8_t *p = b + off;
  char t[IFIT_TEXT_F32_SIZE];  /* >= IFIT_TEXT_INT_SIZE; every number path fills it */
  if (code == F_NAME[0]) {
    const char *s = list >= 0x80u ? ifit_shell_nth(NAMES, NAMES_COUNT, (uint8_t)(list - 0x80u + *p))
                    : list == NAME_SENSOR ? dev->io->sensor_name(*p)
                                          : flash_fn(&NAME_FNS[list])(*p);
#if IFIT_MESSAGES
    if (list >= N_MESSAGES && list < NAME_SENSOR && ifit_flash_u8(s) != 0u) {
      ifit_dev_ch(dev, ' ');
    }
#endif
    put(dev, s, 1);
    return;
  }
  if (code == F_BOARD[0]) {
    put(dev, dev->io->board, 1);
    return;
  }
  if (code == F_STR[0]) {
    put(dev, (const char *)p, 0);
    return;
  }
  if (code == F_HEX[0]) {  /* two lower-case digits, into t (the formats have the 0x) */
    t[2] = '\0';
    for (uint8_t i = 0; i < 2; i++) {
      const uint8_t n = (uint8_t)((i ? *p : *p >> 4) & 0x0Fu);
      t[i] = (char)(n + (n < 10u ? '0' : 'a' - 10));
    }
  } else if (code == F_ODR[0] && *p <= 12u) {  /* 3, 6, 12 (of the rates only they are below 25) */
    put(dev, ifit_shell_nth(NAMES, NAMES_COUNT, (uint8_t)(NAMES_ODR + (*p > 3u) + (*p > 6u))),
        1);
    return;
  } else if (code <= F_U32[0] || code == F_ODR[0]) {  /* integers, little-endian in memory */
    uint32_t u = 0;
    memcpy(&u, p, code == F_U32[0] ? 4u : (code == F_U8[0] || code == F_ODR[0] ? 1u : 2u));
    if (code == F_I16[0] && (p[1] & 0x80u)) {  /* negative: the sign, then the magnitude */
      ifit_dev_ch(dev, '-');
      u = (uint16_t)(0u - (uint16_t)u);
    }
    (void)ifit_text_u32(t, u);
  } else {  /* floats */
    float f;
    uint8_t decimals = 3;
    if (code == F_SENS[0]) {
      f = ifit_rec_mgauss_per_count(*p);
    } else {
      memcpy(&f, p, sizeof f);
    }
    if (code == F_UT[0]) {  /* 1 mgauss = 0.1 uT */
      f *= ifit_dev_ut_per_count(b[offsetof(ifit_record, full_scale_gauss)]);
    } else if (code >= F_FIX2[0]) {
      decimals = (uint8_t)(code - 0x10u);
    }
    if (code == F_RES[0] && (p[3] & 0x80u)) {  /* the sign bit (little-endian): no residual */
      t[0] = '-', t[1] = '\0';
    } else if (code == F_SCI[0] || code == F_RES[0]) {
      (void)ifit_text_sci(t, f);
    } else {
      (void)ifit_text_fixed(t, f, decimals);
    }
  }
  put(dev, t, 0);
}

/* Sub-formats (F_SUB), by index. */
static const char SUB_NUMBERS_FMT[] IFIT_FLASH =
    " field=" F_SCI R_FIELD " field_uT=" F_UT R_FIELD " res=" F_SCI R_RES " cov=" F_FIX4 R_COV;
static const char SUB_MATRIX_FMT[] IFIT_FLASH =
    "* A_inv" F_REP3 F_SCI "\x08" F_REP3 F_SCI "\x14" F_REP3 F_SCI "\x20" "\n* b" F_REP3 F_SCI R_B "\n";
static const char SUB_PROGRESS_FMT[] IFIT_FLASH =
    " n=" F_U16 P_N " cov=" F_FIX4 P_COV " res=" F_RES P_RES;
static const char SUB_MODEL_FMT[] IFIT_FLASH = " model=" F_NAME R_MODEL N_MODEL;
static const char SUB_INVALID_FMT[] IFIT_FLASH = "invalid_cal " F_NAME AT0 N_RECST F_MSG(AT0 N_RECMSG);
static const char SUB_SEQ_FMT[] IFIT_FLASH = " seq=" F_U16 R_SEQ;
static const char *const SUBS[] IFIT_FLASH = {SUB_NUMBERS_FMT,     SUB_MATRIX_FMT,
                                               ifit_dev_sub_report, ifit_dev_sub_tail,
                                               ifit_dev_sub_saved,  ifit_dev_sub_unsaved,
                                               SUB_PROGRESS_FMT,    SUB_MODEL_FMT,
                                               SUB_INVALID_FMT,     SUB_SEQ_FMT};

void ifit_dev_print(const ifit_device *dev, const char *fmt, const void *base) {
  const uint8_t *b = (const uint8_t *)base;
  uint8_t reps = 1, skip = 0;  /* skip: how many F_IF levels are being skipped */
  for (uint8_t code; (code = ifit_flash_u8(fmt++)) != 0u;) {
    if (code >= 0x20u || code == '\n' || code == '\r') {
      if (!skip) {
        ifit_dev_ch(dev, (char)code);
      }
      continue;
    }
    if (code == F_REP3[0] || code == F_LIST8[0]) {
      reps = code == F_LIST8[0] ? 8u : 3u;
      continue;
    }
    if (code == F_FI[0]) {
      skip = (uint8_t)(skip - (skip != 0u));
      continue;
    }
    uint8_t off = ifit_flash_u8(fmt++);
    if (code == F_IF[0] || code == F_IFZ[0]) {
      skip = (uint8_t)(skip + (skip != 0u || (b[off] == 0u) == (code == F_IF[0])));
      continue;
    }
    const uint8_t list = code == F_NAME[0] ? ifit_flash_u8(fmt++) : 0u;
    for (uint8_t i = 0; i < reps && !skip; i++) {
      if (reps > 1u) {
        ifit_dev_ch(dev, reps == 8u ? ',' : ' ');  /* F_LIST8's, F_REP3's */
      }
      if (code == F_SUB[0]) {
        ifit_dev_print(dev, ifit_flash_str(&SUBS[off]), base);
      } else {
        field(dev, code, b, off, list);
      }
      off = (uint8_t)(off + (code == F_I16[0] ? 2u : 4u));  /* REP3: int16 or float */
    }
    reps = 1;
  }
}

void ifit_dev_err(const ifit_device *dev, uint8_t err) {
  ifit_dev_print(dev, IFIT_P("err " F_NAME AT0 N_ERR F_MSG(AT0 N_ERRMSG) "\n"), &err);
}
