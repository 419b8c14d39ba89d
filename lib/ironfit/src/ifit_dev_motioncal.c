/*
 * MotionCal mode (docs/MOTIONCAL.md): `Raw:` lines out, MotionCal's 68-byte
 * calibration packet in, and the `Cal1:`/`Cal2:` echo that proves the round
 * trip. The shell keeps running: bytes that belong to a candidate packet
 * (from the magic 117 84 on) are kept from it, everything else is a line.
 *
 * Conventions (MOTIONCAL.md, "The two conventions"), with u the uT per
 * count at a full scale:  A_inv = W / (B / u),  b = V / u,  field = B / u;
 * and back for the echo:  V = u b,  B = u field,  W = field A_inv.
 */
#include <stddef.h>
#include <string.h>

#include "ifit_dev_int.h"
#include "ifit_text.h"

#if IFIT_MOTIONCAL

#define MAGIC0 117u  /* 'u' */
#define MAGIC1 84u   /* 'T' */

/* Float indices in the packet (after the two magic bytes). */
#define PK_V     6   /* magnetometer offsets x, y, z, uT */
#define PK_B     9   /* field, uT */
typedef char ifit_dev_check_mc_buf[sizeof(((ifit_device *)0)->mc_buf) == IFIT_DEV_MC_PACKET ? 1 : -1];


/* CRC-16/MODBUS (reflected 0xA001, from 0xFFFF): 0 over a whole good packet. */
static uint16_t crc16(const uint8_t *p, uint8_t n) {
  uint16_t crc = 0xFFFFu;
  while (n-- > 0u) {
    crc ^= *p++;
    for (uint8_t k = 0; k < 8u; k++) {
      crc = (crc & 1u) ? (uint16_t)((crc >> 1) ^ 0xA001u) : (uint16_t)(crc >> 1);
    }
  }
  return crc;
}

/* MotionCal ends a line at CR: its lines end in CR LF, in their formats. */
#define CRLF "\r\n"

/* round(count * num / den), ties away from zero, within int16. */
IFIT_AFTER_FP static IFIT_NOINLINE int16_t scaled(int16_t count, uint16_t num, uint16_t den) {
  const uint8_t neg = count < 0;
  uint32_t q = ((uint32_t)(uint16_t)(neg ? -count : count) * num + den / 2u) / den;
  q = q > 32767u + neg ? 32767u + neg : q;
  return (int16_t)(neg ? -(int32_t)q : (int32_t)q);
}

void ifit_dev_mc_line(const ifit_device *dev, const int16_t mag[3], const int16_t accel[3]) {
  /* Accelerometer at 8192 per g: the LSM303D's 32768 / fs counts per g up
   * to 8 g give fs / 4 per count, its 0.732 mg per count at 16 g 24 / 4.
   * Magnetometer in mgauss: ugauss per count / 1000 (80, 160, 320, 479). */
  const uint8_t afs = dev->set.accel_fs, mfs = dev->set.mag_fs;
  const uint16_t anum = afs == 16u ? 24u : afs, mnum = mfs == 12u ? 479u : mfs * 40u;
  int16_t v[9];
  for (uint8_t i = 0; i < 9; i++) {
    const uint8_t acc = i < 3u;
    const int16_t count = acc ? accel[i] : i >= 6u ? mag[i - 6u] : 0;  /* no gyroscope */
    v[i] = scaled(count, acc ? anum : mnum, acc ? 4u : 1000u);
  }
  ifit_dev_print(dev, IFIT_P("Raw:" F_I16 AT0 F_LIST8 F_I16 "\x02" CRLF), v);
}

void ifit_dev_mc_echo(const ifit_device *dev) {
  const ifit_record *c = &dev->cal;
  const float u = ifit_dev_ut_per_count(c->full_scale_gauss);
  /* V = u b and B = u field (b and field are adjacent), W = field A_inv. */
  const float *bf = (const float *)(const void *)((const uint8_t *)c + offsetof(ifit_record, b));
  float v[13];
  for (uint8_t i = 0; i < 13; i++) {
    v[i] = i < 4u ? bf[i] * u : c->a_inv[i - 4u] * c->field;
  }
  /* Cal1: six zeros (no accelerometer and gyroscope offsets: any text with
   * a point reads as 0 to MotionCal), V, B */
  ifit_dev_print(dev, IFIT_P(CRLF "Cal1:0.0,0.0,0.0,0.0,0.0,0.0," F_FIX4 "\x00," F_FIX4 "\x04,"
                             F_FIX4 "\x08," F_FIX4 "\x0C" CRLF
                             "Cal2:" F_FIX4 "\x10" F_LIST8 F_FIX4 "\x14" CRLF), v);
}
typedef char ifit_dev_check_mc_field[offsetof(ifit_record, field) ==
                                             offsetof(ifit_record, b) + 3u * sizeof(float) &&
                                         offsetof(ifit_record, b) ==
                                             offsetof(ifit_record, a_inv) + 9u * sizeof(float) ? 1 : -1];

/* A packet whose CRC is good: converted at the current full scale,
 * validated like `cal set`, then used, stored and echoed. */
static void accept(ifit_device *dev) {
  /* The packet's floats are read where they lie (little-endian float32, as
   * the MCU's): no copy of them on the stack. */
  const uint8_t *f = dev->mc_buf + 2;
  /* field = B / u first, then A_inv = W / field (W row-major from its
   * diagonal f[10..12] and upper half xy, xz, yz f[13..15]) and b = V / u:
   * the field after A_inv and b in the record, 13 floats in a row. */
  static const uint8_t FROM[13] IFIT_FLASH = {PK_B, 10, 13, 14, 13, 11, 15, 14, 15, 12, 6, 7, 8};
  ifit_record rec;
  memset(&rec, 0, sizeof rec);  /* n, residual and coverage: MotionCal sends none */
  const uint8_t fs = dev->set.mag_fs;
  const float u = ifit_dev_ut_per_count(fs);
  float *out = (float *)(void *)((uint8_t *)&rec + offsetof(ifit_record, a_inv));
  for (uint8_t i = 0; i < 13; i++) {
    float x;
    memcpy(&x, f + 4u * ifit_flash_u8(&FROM[i]), sizeof x);
    out[i != 0u ? i - 1u : 12u] = x / (i != 0u && i < 10u ? rec.field : u);
  }
  rec.model = IFIT_MODEL_FULL;
  rec.source = IFIT_REC_SRC_MOTIONCAL;
  rec.full_scale_gauss = fs;
  const uint8_t st = ifit_rec_validate(&rec);
  if (st != IFIT_REC_OK) {
    /* CR LF as MotionCal's lines: a reader that splits at CR sees it apart */
    ifit_dev_print(dev, IFIT_P("! motioncal " F_SUB SUB_INVALID CRLF),
                   &st);
    return;  /* the calibration in use stays */
  }
  const uint8_t saved = ifit_dev_save_verified(dev, &rec) == 0u;
  ifit_dev_use_cal(dev, &rec, saved);
  ifit_dev_cal_fields(dev, IFIT_P("! motioncal"), &dev->cal, saved);
  ifit_dev_mc_echo(dev);  /* the CR LF of that line first */
}

/* Not after libm (IFIT_AFTER_FP): with the noise-bias correction built in,
 * that window is full, and this leaves it to the stream's float calls. */
uint8_t ifit_dev_mc_byte(ifit_device *dev, uint8_t c) {
  uint8_t n = dev->mc_len, out = IFIT_DEV_MC_TAKEN;
  if (n == 1u && c != MAGIC1) {
    n = 0;  /* a lone 117 was text after all */
    out |= IFIT_DEV_MC_RELEASE;
  }
  if (n == 0u && c != MAGIC0) {
    dev->mc_len = 0;
    return (uint8_t)(out & IFIT_DEV_MC_RELEASE);
  }
  dev->mc_buf[n++] = c;
  dev->mc_len = n;
  if (n == IFIT_DEV_MC_PACKET) {
    dev->mc_len = 0;
    if (crc16(dev->mc_buf, IFIT_DEV_MC_PACKET) == 0u) {
      accept(dev);
    } else {
      /* Not a packet: search the rest of it again from the start, as if
       * its bytes came anew (each is read before a write can reach it; 67
       * bytes never complete a candidate). It was no text either. */
      for (uint8_t i = 1; i < IFIT_DEV_MC_PACKET; i++) {
        (void)ifit_dev_mc_byte(dev, dev->mc_buf[i]);
      }
    }
  }
  return out;
}

/* The EEPROM byte after the record's two slots (the device's store has at
 * least 145 bytes, ifit_device.h): the rate of a MotionCal stream to resume
 * at boot (1..100), anything else (0xFF erased): none. */
#define BOOT_ADDR(st) ((uint16_t)((st)->base + IFIT_REC_SLOTS * IFIT_REC_SIZE))

/* The boot byte as it was, after storing `want` there (write 1) unless it
 * holds it already: one copy of the store's calls for boot and remember. */
static IFIT_NOINLINE uint8_t boot_byte(const ifit_device *dev, uint8_t write, uint8_t want) {
  const ifit_rec_store *st = dev->io->store;
  const uint8_t got = st->read(st->ctx, BOOT_ADDR(st));
  if (write && got != want) {
    st->write(st->ctx, BOOT_ADDR(st), want);
  }
  return got;
}

void ifit_dev_mc_remember(const ifit_device *dev) {
  (void)boot_byte(dev, 1,
                  dev->stream_kind == IFIT_DEV_STREAM_MOTIONCAL ? dev->stream_rate : 0xFFu);
}

void ifit_dev_mc_boot(ifit_device *dev) {
  const uint8_t rate = boot_byte(dev, 0, 0);
  if (rate >= 1u && rate <= 100u) {
    dev->stream_kind = IFIT_DEV_STREAM_MOTIONCAL;
    dev->stream_rate = rate < dev->set.mag_odr ? rate : dev->set.mag_odr;
  }
}

#endif /* IFIT_MOTIONCAL */
