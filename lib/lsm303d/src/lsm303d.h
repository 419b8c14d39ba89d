/*
 * lsm303d: driver for the ST LSM303D accelerometer + magnetometer over a
 * tiny I2C interface (two function pointers and a context), so the same code
 * runs on the Arduino (src/twi_i2c.cpp or src/wire_i2c.cpp) and against the
 * register-level fake bus of the native tests.
 *
 * Portable C99: no Arduino headers, no heap, caller-owned objects, input
 * checks at every entry point. Every call returns a status; a call that
 * fails changes nothing the caller owns (no fake sample after a NACK).
 *
 * Typical use:
 *   lsm303d_dev dev;
 *   lsm303d_settings s;
 *   lsm303d_settings_default(&s);
 *   st = lsm303d_probe(&dev, &bus, LSM303D_ADDR_SA0_HIGH);  // tries 0x1D, then 0x1E
 *   if (st == LSM303D_OK) st = lsm303d_configure(&dev, &s);
 *   ... st = lsm303d_read_mag(&dev, &m);
 *   if (lsm303d_has_sample(st) && m.sat == 0) use m.v[0..2] (raw counts)
 */
#ifndef LSM303D_H
#define LSM303D_H

#include <stdint.h>

/* Build option, from an optional lsm303d_config.h on the include path (a
 * project's own; the ironfit firmware's is include/lsm303d_config.h):
 * LSM303D_MROI_CHECK 0 leaves out the code of check_mroi (about 46 bytes of
 * AVR flash), and settings with check_mroi = 1 are then refused as
 * LSM303D_E_BAD_SETTINGS. Default 1: check_mroi works. */
#if defined(__has_include)
#if __has_include("lsm303d_config.h")
#include "lsm303d_config.h"
#endif
#endif
#ifndef LSM303D_MROI_CHECK
#define LSM303D_MROI_CHECK 1
#endif

#ifdef __cplusplus
extern "C" {
#endif

/* ---- status codes (frozen: the firmware prints them) -------------------- */
#define LSM303D_OK               0  /* done; for a read: a new sample was stored */
#define LSM303D_OVERRUN          1  /* a new sample was stored, but an older one was overwritten unread */
#define LSM303D_NO_DATA          2  /* data-ready bit clear: nothing stored */
#define LSM303D_E_NO_DEVICE      3  /* NACK on the address: no device answers */
#define LSM303D_E_NACK_DATA      4  /* the device NACKed a register or data byte */
#define LSM303D_E_SHORT_READ     5  /* fewer bytes arrived than requested */
#define LSM303D_E_TIMEOUT        6  /* bus timeout (SDA/SCL stuck) */
#define LSM303D_E_BUS            7  /* other bus error (arbitration lost, bus error) */
#define LSM303D_E_TOO_LONG       8  /* transfer longer than the bus buffer */
#define LSM303D_E_WRONG_ID       9  /* a device answered, WHO_AM_I != 0x49 */
#define LSM303D_E_VERIFY        10  /* control registers read back differently */
#define LSM303D_E_NOT_CONFIGURED 11 /* read before a successful probe + configure */
#define LSM303D_E_BAD_SETTINGS  12  /* a setting code out of range or an illegal combination */
#define LSM303D_E_BAD_ARG       13  /* null pointer, address not 0x1D/0x1E */
#define LSM303D_E_GARBLED       14  /* a read's check byte was wrong: the device let go of SDA? */
#define LSM303D_STATUS_COUNT    15
typedef uint8_t lsm303d_status;

/* A read that stored a sample (LSM303D_OK or LSM303D_OVERRUN). */
static inline int lsm303d_has_sample(lsm303d_status s) {
  return s == LSM303D_OK || s == LSM303D_OVERRUN;
}

/* Short wire name ("ok", "no_device", ...) and a one-line message. On AVR the
 * strings live in flash (PROGMEM): print them as __FlashStringHelper or read
 * them with pgm_read_byte. Unknown codes give "unknown". */
const char *lsm303d_status_name(lsm303d_status s);
const char *lsm303d_status_message(lsm303d_status s);

/* ---- the I2C interface the driver needs ----------------------------------
 * Both calls address a 7-bit device `addr` and a register sub-address `sub`
 * sent as the first byte (the driver sets bit 7 itself to auto-increment).
 * They return LSM303D_OK or one of LSM303D_E_NO_DEVICE .. LSM303D_E_TOO_LONG
 * (any other value is treated as LSM303D_E_BUS). LSM303D_OK from read means
 * exactly `len` bytes are in `data`; on failure `data` may hold anything,
 * and the driver ignores it. */
typedef struct {
  void *ctx;
  uint8_t (*write)(void *ctx, uint8_t addr, uint8_t sub, const uint8_t *data, uint8_t len);
  uint8_t (*read)(void *ctx, uint8_t addr, uint8_t sub, uint8_t *data, uint8_t len);
} lsm303d_i2c;

/* 7-bit addresses: SA0 high (Pololu MinIMU-9 v3 default) and SA0 low. */
#define LSM303D_ADDR_SA0_HIGH 0x1Du
#define LSM303D_ADDR_SA0_LOW  0x1Eu

/* ---- settings (codes are the datasheet's register field values) --------- */
/* Magnetometer data rate, CTRL5 M_ODR. 100 Hz needs the accelerometer off or
 * faster than 50 Hz (datasheet, M_ODR table note). */
#define LSM303D_MAG_ODR_3_125HZ 0
#define LSM303D_MAG_ODR_6_25HZ  1
#define LSM303D_MAG_ODR_12_5HZ  2
#define LSM303D_MAG_ODR_25HZ    3
#define LSM303D_MAG_ODR_50HZ    4
#define LSM303D_MAG_ODR_100HZ   5
#define LSM303D_MAG_ODR_COUNT   6

/* Magnetometer full scale, CTRL6 MFS. Sensitivity 0.080 / 0.160 / 0.320 /
 * 0.479 mgauss per count (datasheet, mechanical characteristics: M_GN). */
#define LSM303D_MAG_FS_2GAUSS  0
#define LSM303D_MAG_FS_4GAUSS  1
#define LSM303D_MAG_FS_8GAUSS  2
#define LSM303D_MAG_FS_12GAUSS 3
#define LSM303D_MAG_FS_COUNT   4

/* Accelerometer data rate, CTRL1 AODR (OFF = power-down). */
#define LSM303D_ACC_ODR_OFF     0
#define LSM303D_ACC_ODR_3_125HZ 1
#define LSM303D_ACC_ODR_6_25HZ  2
#define LSM303D_ACC_ODR_12_5HZ  3
#define LSM303D_ACC_ODR_25HZ    4
#define LSM303D_ACC_ODR_50HZ    5
#define LSM303D_ACC_ODR_100HZ   6
#define LSM303D_ACC_ODR_200HZ   7
#define LSM303D_ACC_ODR_400HZ   8
#define LSM303D_ACC_ODR_800HZ   9
#define LSM303D_ACC_ODR_1600HZ 10
#define LSM303D_ACC_ODR_COUNT  11

/* The accelerometer's code for the magnetometer's data rate `mag_odr`
 * (both ladders start at 3.125 Hz and double); an invalid mag_odr stays
 * invalid (0xFF becomes 0, off, and the mag_odr itself is refused). */
#define LSM303D_ACC_ODR_OF_MAG(mag_odr) ((uint8_t)((mag_odr) + 1u))

/* Accelerometer full scale, CTRL2 AFS. Sensitivity 0.061 / 0.122 / 0.183 /
 * 0.244 / 0.732 mg per count (datasheet, mechanical characteristics: LA_So). */
#define LSM303D_ACC_FS_2G  0
#define LSM303D_ACC_FS_4G  1
#define LSM303D_ACC_FS_6G  2
#define LSM303D_ACC_FS_8G  3
#define LSM303D_ACC_FS_16G 4
#define LSM303D_ACC_FS_COUNT 5

typedef struct {
  uint8_t mag_odr;     /* LSM303D_MAG_ODR_* */
  uint8_t mag_fs;      /* LSM303D_MAG_FS_* */
  uint8_t acc_odr;     /* LSM303D_ACC_ODR_* */
  uint8_t acc_fs;      /* LSM303D_ACC_FS_* */
  uint8_t check_mroi;  /* 1: read INT_SRC_M after each mag sample and flag
                          MROI (costs one more transaction a sample; needs
                          LSM303D_MROI_CHECK); 0: off */
} lsm303d_settings;

/* Magnetometer 25 Hz at +-2 gauss (0.080 mgauss/count, the project's CSV
 * unit), accelerometer 25 Hz at +-2 g, MROI check off. */
void lsm303d_settings_default(lsm303d_settings *s);

/* Physical scale of a setting code; 0 for an unknown code. */
uint16_t lsm303d_mag_fs_gauss(uint8_t mag_fs);              /* 2, 4, 8, 12 gauss */
uint16_t lsm303d_mag_ugauss_per_count(uint8_t mag_fs);      /* 80, 160, 320, 479 ugauss/count */
float    lsm303d_mag_mgauss_per_count(uint8_t mag_fs);      /* 0.080 ... 0.479 mgauss/count */
uint16_t lsm303d_acc_fs_g(uint8_t acc_fs);                  /* 2, 4, 6, 8, 16 g */
uint16_t lsm303d_acc_ug_per_count(uint8_t acc_fs);          /* 61 ... 732 ug/count */
uint32_t lsm303d_mag_odr_mhz(uint8_t mag_odr);              /* 3125 ... 100000 mHz */
uint32_t lsm303d_acc_odr_mhz(uint8_t acc_odr);              /* 0 (off), 3125 ... 1600000 mHz */

/* Setting code from a physical value, LSM303D_CODE_NONE if there is none:
 * full scale in gauss / g; data rate in whole Hz, rounded down (3, 6 and 12
 * name 3.125, 6.25 and 12.5 Hz, as docs/PROTOCOL.md does; 0 is the
 * accelerometer's power-down). */
#define LSM303D_CODE_NONE 0xFFu
uint8_t lsm303d_mag_fs_code(uint16_t gauss);
uint8_t lsm303d_mag_odr_code(uint16_t hz);
uint8_t lsm303d_acc_fs_code(uint16_t g);
uint8_t lsm303d_acc_odr_code(uint16_t hz);

/* LSM303D_OK if every code is in range and the combination is legal, else
 * LSM303D_E_BAD_SETTINGS (LSM303D_E_BAD_ARG for a null pointer). */
lsm303d_status lsm303d_settings_check(const lsm303d_settings *s);

/* ---- device ------------------------------------------------------------- */
#define LSM303D_STATE_NONE       0  /* nothing found yet */
#define LSM303D_STATE_PROBED     1  /* WHO_AM_I matched at `addr` */
#define LSM303D_STATE_CONFIGURED 2  /* `settings` are in effect: reads allowed */

typedef struct {
  const lsm303d_i2c *bus;
  uint8_t addr;       /* 7-bit address that answered the probe (0: none) */
  uint8_t who_am_i;   /* WHO_AM_I read there (reported with LSM303D_E_WRONG_ID) */
  uint8_t state;      /* LSM303D_STATE_* */
  lsm303d_settings settings;  /* valid once state == CONFIGURED */
} lsm303d_dev;

/* Reads WHO_AM_I at `first_addr` (0x1D or 0x1E), then at the other address.
 * OK: state PROBED, addr set. LSM303D_E_WRONG_ID: some device answered with
 * the wrong id (addr and who_am_i say where and what). Otherwise the first
 * bus error seen, or LSM303D_E_NO_DEVICE if nothing answered at either
 * address. With bad arguments (LSM303D_E_BAD_ARG) *dev is left untouched. */
lsm303d_status lsm303d_probe(lsm303d_dev *dev, const lsm303d_i2c *bus, uint8_t first_addr);

/* Writes the control registers for `s` (continuous conversion, high
 * resolution, block data update, FIFO bypassed) and reads them back. OK: state
 * CONFIGURED with these settings. Bad settings: nothing is written and the
 * device keeps its state. A bus error or a read-back mismatch leaves it
 * PROBED (reads refused until a configure succeeds). */
lsm303d_status lsm303d_configure(lsm303d_dev *dev, const lsm303d_settings *s);

/* ---- samples ------------------------------------------------------------ */
#define LSM303D_SAT_X    0x01u  /* x at -32768 or +32767 counts */
#define LSM303D_SAT_Y    0x02u
#define LSM303D_SAT_Z    0x04u
#define LSM303D_SAT_MROI 0x08u  /* magnetometer's own range overflow flag (check_mroi) */

typedef struct {
  int16_t v[3];   /* x, y, z raw counts (scale: lsm303d_*_per_count of the settings) */
  uint8_t sat;    /* LSM303D_SAT_* bits; nonzero: keep the sample out of a fit */
} lsm303d_sample;

/* Checks STATUS_M (STATUS_A), then reads X, Y, Z in one auto-increment
 * burst that ends on a register of known value (LSM303D_E_GARBLED when it
 * reads wrong: on I2C a device that stops answering mid-read is read as
 * 0xFF bytes, not as an error). OK / OVERRUN: *out holds the new sample.
 * Any other status: *out is untouched. */
lsm303d_status lsm303d_read_mag(lsm303d_dev *dev, lsm303d_sample *out);
lsm303d_status lsm303d_read_acc(lsm303d_dev *dev, lsm303d_sample *out);

#ifdef __cplusplus
}
#endif

#endif /* LSM303D_H */
