/*
 * Stream lines (docs/PROTOCOL.md, "Stream lines"), one per due sample.
 *
 * Pacing: a line is due every 1000 / rate ms. Samples arrive at the
 * magnetometer's data rate with a millisecond or two of jitter, so a sample
 * up to period / 8 + 1 ms early counts as due (at rate = data rate no line
 * is lost to jitter); the schedule then advances by one period, and
 * restarts from the sample's time when it fell more than a period behind.
 * Lines are made from the sample in hand, so a slow port gives fewer lines,
 * never stale ones. Times are the low 16 bits of the ms clock: differences
 * stay right across its wrap.
 */
#include <stddef.h>
#include <string.h>

#include "ifit_dev_calc.h"
#include "ifit_dev_int.h"
#include "ifit_heading.h"

static uint8_t stream_due(ifit_device *dev, uint16_t now) {
  const uint16_t period = (uint16_t)(1000u / dev->stream_rate);
  if (dev->flags & IFIT_DEV_F_STREAM_SYNC) {  /* first sample of a new stream */
    dev->flags &= (uint8_t)~IFIT_DEV_F_STREAM_SYNC;
    dev->stream_due = (uint16_t)(now + period);
    return 1;
  }
  if ((int16_t)(uint16_t)(now - dev->stream_due + period / 8u + 1u) < 0) {
    return 0;
  }
  dev->stream_due = (uint16_t)(dev->stream_due + period);
  if ((int16_t)(uint16_t)(now - dev->stream_due) >= 0) {
    dev->stream_due = (uint16_t)(now + period);
  }
  return 1;
}

/* Registers of the calibrated vector: A_inv and b as in ifit_record, then
 * the numbers of one sample. v takes the sample's place once k m - b is
 * formed, so from there on they are the heading's registers
 * (ifit_heading_regs: v and the accelerometer's sample its inputs). */
#define V_AINV  0   /* 9 */
#define V_B     9   /* 3 */
#define V_SCALE 12  /* the field in uT for `s cal` lines, else 1 */
#define V_K     13  /* counts at the calibration's full scale per count now */
#define V_T     13  /* ... then, after the formula, the sample's time (ms, a uint32_t) */
#define V_MAG   14  /* the sample, 3 */
#define V_V     14  /* ... then v = scale A_inv (k m - b), 3 */
#define V_ACC   17  /* the accelerometer's sample, 3 */
#define V_D     20  /* k m - b, 3 */
#define V_NORM  23  /* |v| */
#define V_COUNT (V_V + IFIT_HEADING_REGS)
typedef char ifit_dev_check_heading_regs[IFIT_HEADING_R_MAG == 0 && V_ACC == V_V + IFIT_HEADING_R_ACC &&
                                                 V_ACC == V_MAG + 3 && V_NORM < 32 ? 1 : -1];

/* v = s A_inv (k m - b) and v[3] = |v|: m in raw counts at the current full
 * scale, k the ratio of sensitivities that turns them into counts at the
 * calibration's full scale (1 when they are the same), s the field in uT
 * for `s cal` lines (1 mgauss = 0.1 uT), else 1. */
static const uint8_t CALIBRATE[] IFIT_FLASH = {
  C_LD(V_K), C_LD(V_MAG), C_MUL, C_LD(V_B), C_SUB, C_ST(V_D),
  C_LD(V_K), C_LD(V_MAG + 1), C_MUL, C_LD(V_B + 1), C_SUB, C_ST(V_D + 1),
  C_LD(V_K), C_LD(V_MAG + 2), C_MUL, C_LD(V_B + 2), C_SUB, C_ST(V_D + 2),
  C_DOT(V_AINV, V_D), C_LD(V_SCALE), C_MUL, C_ST(V_V),
  C_DOT(V_AINV + 3, V_D), C_LD(V_SCALE), C_MUL, C_ST(V_V + 1),
  C_DOT(V_AINV + 6, V_D), C_LD(V_SCALE), C_MUL, C_ST(V_V + 2),
  C_DOT(V_V, V_V), C_SQRT, C_ST(V_NORM),
  C_END,
};

/* The lines of the calibrated kinds, on the registers: the time (ms), then
 * 3 or 4 floats. */
#define AT_T    "\x34"  /* V_T * 4 */
#define AT_V    "\x38"  /* V_V * 4 */
#define AT_NORM "\x5C"  /* V_NORM * 4 */
#define AT_HEAD "\x70"  /* (V_V + IFIT_HEADING_R_OUT) * 4 */
static const char LINE_CAL[] IFIT_FLASH = "s cal " F_U32 AT_T F_REP3 F_FIX3 AT_V " " F_FIX3 AT_NORM "\n";
static const char LINE_UNIT[] IFIT_FLASH = "s unit " F_U32 AT_T F_REP3 F_FIX5 AT_V "\n";
static const char LINE_HEADING[] IFIT_FLASH = "s heading " F_U32 AT_T F_REP3 F_FIX2 AT_HEAD "\n";
static const char *const LINES[] IFIT_FLASH = {LINE_CAL, LINE_UNIT, LINE_HEADING};
typedef char ifit_dev_check_kinds[IFIT_DEV_STREAM_UNIT == IFIT_DEV_STREAM_CAL + 1 &&
                                          IFIT_DEV_STREAM_HEADING == IFIT_DEV_STREAM_CAL + 2 ? 1 : -1];
typedef char ifit_dev_check_line_regs[V_T * 4 == 0x34 && V_V * 4 == 0x38 && V_NORM * 4 == 0x5C &&
                                              (V_V + IFIT_HEADING_R_OUT) * 4 == 0x70 ? 1 : -1];

/* The `s` line of a calibrated kind for one sample; 0 if this sample gives
 * none (heading undefined). */
static uint8_t calibrated_line(const ifit_device *dev, const int16_t mag[3],
                               const int16_t accel[3], uint32_t t_ms) {
  const ifit_record *c = &dev->cal;
  const uint8_t kind = dev->stream_kind;
  float r[V_COUNT];
  memcpy(r + V_AINV, c->a_inv, 12 * sizeof(float));  /* a_inv and b */
  const float sens = ifit_rec_mgauss_per_count(c->full_scale_gauss);
  r[V_SCALE] = kind == IFIT_DEV_STREAM_CAL ? c->field * sens * 0.1f : 1.0f;
  r[V_K] = ifit_rec_mgauss_per_count(dev->set.mag_fs) / sens;
  for (uint8_t i = 0; i < 6; i++) {  /* V_MAG, V_ACC */
    r[V_MAG + i] = (float)(i < 3 ? mag[i] : accel[i - 3]);
  }
  (void)ifit_dev_calc(CALIBRATE, r);
  memcpy(r + V_T, &t_ms, sizeof t_ms);
  if (kind == IFIT_DEV_STREAM_HEADING && ifit_heading_regs(r + V_V) != IFIT_HEADING_OK) {
    return 0;
  }
  ifit_dev_print(dev, ifit_flash_str(&LINES[kind - IFIT_DEV_STREAM_CAL]), r);
  return 1;
}
typedef char ifit_dev_check_stream_regs[offsetof(ifit_record, b) ==
                                                offsetof(ifit_record, a_inv) + 9u * sizeof(float) ? 1 : -1];

/* `s raw T MX MY MZ AX AY AZ FLAGS`, from one struct in one call. */
static void raw_line(const ifit_device *dev, const int16_t mag[3], const int16_t accel[3],
                     uint8_t flags, uint32_t t_ms) {
  struct {
    uint32_t t;
    int16_t  v[6];  /* mag, accel */
    uint8_t  sat, lost, any;
  } l;
  l.t = t_ms;
  memcpy(l.v, mag, 3 * sizeof(int16_t));
  memcpy(l.v + 3, accel, 3 * sizeof(int16_t));
  /* FLAGS: "-", or S (saturated) and/or O (a sample was lost) */
  l.sat = flags & (IFIT_DEV_MAG_SAT | IFIT_DEV_ACC_SAT);
  l.lost = dev->flags & IFIT_DEV_F_LOST;
  l.any = l.sat | l.lost;
  ifit_dev_print(dev, IFIT_P("s raw " F_U32 AT0 F_REP3 F_I16 "\x04" F_REP3 F_I16 "\x0A" " " F_IF "\x10"
                             "S" F_FI F_IF "\x11" "O" F_FI F_IFZ "\x12" "-" F_FI "\n"),
                 &l);
}

/* Out of line: its registers stay off the stack of the solves that follow. */
IFIT_AFTER_FP IFIT_NOINLINE IFIT_NO_SHRINK_WRAP void ifit_dev_stream_sample(
    ifit_device *dev, const int16_t mag[3], const int16_t accel[3], uint8_t flags, uint32_t t_ms) {
  if (dev->stream_kind == IFIT_DEV_STREAM_NONE) {
    return;
  }
  if (flags & IFIT_DEV_OVERRUN) {
    dev->flags |= IFIT_DEV_F_LOST;  /* reported on the next line sent */
  }
  if (!stream_due(dev, (uint16_t)t_ms) || !ifit_dev_room(dev)) {
    return;  /* a line dropped for lack of room leaves the loss flagged */
  }
  if (dev->stream_kind == IFIT_DEV_STREAM_RAW) {
    raw_line(dev, mag, accel, flags, t_ms);
  } else if (dev->stream_kind == IFIT_DEV_STREAM_MOTIONCAL) {
    ifit_dev_mc_line(dev, mag, accel);
  } else if (!calibrated_line(dev, mag, accel, t_ms)) {
    return;
  }
  dev->flags &= (uint8_t)~IFIT_DEV_F_LOST;
}
