/*
 * LSM303D driver: probe, configure, read. Register facts are in
 * lsm303d_regs.h (with their datasheet sources); the API is in lsm303d.h.
 *
 * Rule kept everywhere: nothing the caller owns changes unless the whole
 * operation succeeded. Bytes from the bus go into local buffers and are
 * copied out only after every transfer of the operation returned OK.
 */
#include "lsm303d.h"
#include "lsm303d_flash.h"
#include "lsm303d_regs.h"

#include <stddef.h>
#include <string.h>

/* Keeps a helper out of line where inlining copies would cost flash. */
#if defined(__GNUC__)
#define NOINLINE __attribute__((noinline))
#else
#define NOINLINE
#endif

/* Its prologue once at the entry on AVR, not copied onto the paths that
 * need it (shrink-wrapping): fewer bytes for a few cycles on early returns. */
#if defined(__AVR__)
#define NO_SHRINK_WRAP __attribute__((optimize("no-shrink-wrap")))
#else
#define NO_SHRINK_WRAP
#endif

/* ---- settings tables (index = setting code) ----------------------------- */
static const uint16_t mag_fs_gauss_tab[LSM303D_MAG_FS_COUNT] LSM303D_FLASH = {2, 4, 8, 12};
static const uint16_t mag_ugauss_tab[LSM303D_MAG_FS_COUNT] LSM303D_FLASH = {80, 160, 320, 479};
static const uint16_t acc_fs_g_tab[LSM303D_ACC_FS_COUNT] LSM303D_FLASH = {2, 4, 6, 8, 16};
static const uint16_t acc_ug_tab[LSM303D_ACC_FS_COUNT] LSM303D_FLASH = {61, 122, 183, 244, 732};
/* Data rates in whole Hz, rounded down (3, 6, 12 name 3.125, 6.25, 12.5):
 * the magnetometer's codes 0..5, the accelerometer's 1..10 (0 is off). Both
 * ladders start at 3.125 Hz and double. */
#define ODR_LADDER 10
static const uint16_t odr_hz_tab[ODR_LADDER] LSM303D_FLASH = {3,   6,   12,  25,  50,
                                                              100, 200, 400, 800, 1600};
#define ODR_BASE_MHZ 3125u
typedef char lsm303d_odr_check[(LSM303D_ACC_ODR_COUNT == ODR_LADDER + 1 &&
                                LSM303D_MAG_ODR_COUNT <= ODR_LADDER) ? 1 : -1];

/* Entry `code` of a table of n flash entries, 0 past its end. */
static uint16_t entry(const uint16_t *tab, uint8_t n, uint8_t code) {
  return code < n ? LSM303D_RD_U16(&tab[code]) : 0;
}

uint16_t lsm303d_mag_fs_gauss(uint8_t fs) {
  return entry(mag_fs_gauss_tab, LSM303D_MAG_FS_COUNT, fs);
}
uint16_t lsm303d_mag_ugauss_per_count(uint8_t fs) {
  return entry(mag_ugauss_tab, LSM303D_MAG_FS_COUNT, fs);
}
float lsm303d_mag_mgauss_per_count(uint8_t fs) {
  return (float)lsm303d_mag_ugauss_per_count(fs) / 1000.0f;
}
uint16_t lsm303d_acc_fs_g(uint8_t fs) { return entry(acc_fs_g_tab, LSM303D_ACC_FS_COUNT, fs); }
uint16_t lsm303d_acc_ug_per_count(uint8_t fs) {
  return entry(acc_ug_tab, LSM303D_ACC_FS_COUNT, fs);
}
uint32_t lsm303d_mag_odr_mhz(uint8_t odr) {
  return odr < LSM303D_MAG_ODR_COUNT ? (uint32_t)ODR_BASE_MHZ << odr : 0;
}
uint32_t lsm303d_acc_odr_mhz(uint8_t odr) {
  return odr != LSM303D_ACC_ODR_OFF && odr < LSM303D_ACC_ODR_COUNT
             ? (uint32_t)ODR_BASE_MHZ << (odr - 1)
             : 0;
}

/* Index of `value` in a table of n flash entries, or LSM303D_CODE_NONE. */
static uint8_t find_u16(const uint16_t *tab, uint8_t n, uint16_t value) {
  uint8_t i;
  for (i = 0; i < n; i++) {
    if (LSM303D_RD_U16(&tab[i]) == value) return i;
  }
  return LSM303D_CODE_NONE;
}

uint8_t lsm303d_mag_fs_code(uint16_t gauss) {
  return find_u16(mag_fs_gauss_tab, LSM303D_MAG_FS_COUNT, gauss);
}
uint8_t lsm303d_acc_fs_code(uint16_t g) {
  return find_u16(acc_fs_g_tab, LSM303D_ACC_FS_COUNT, g);
}
uint8_t lsm303d_mag_odr_code(uint16_t hz) {
  return find_u16(odr_hz_tab, LSM303D_MAG_ODR_COUNT, hz);
}
uint8_t lsm303d_acc_odr_code(uint16_t hz) {
  uint8_t c;
  if (hz == 0) return LSM303D_ACC_ODR_OFF;
  c = find_u16(odr_hz_tab, ODR_LADDER, hz);
  return c == LSM303D_CODE_NONE ? c : (uint8_t)(c + 1);
}

void lsm303d_settings_default(lsm303d_settings *s) {
  if (s == NULL) return;
  s->mag_odr = LSM303D_MAG_ODR_25HZ;
  s->mag_fs = LSM303D_MAG_FS_2GAUSS;
  s->acc_odr = LSM303D_ACC_ODR_25HZ;
  s->acc_fs = LSM303D_ACC_FS_2G;
  s->check_mroi = 0;
}

lsm303d_status lsm303d_settings_check(const lsm303d_settings *s) {
  if (s == NULL) return LSM303D_E_BAD_ARG;
  if (s->mag_odr >= LSM303D_MAG_ODR_COUNT || s->mag_fs >= LSM303D_MAG_FS_COUNT ||
      s->acc_odr >= LSM303D_ACC_ODR_COUNT || s->acc_fs >= LSM303D_ACC_FS_COUNT ||
      s->check_mroi > LSM303D_MROI_CHECK) {
    return LSM303D_E_BAD_SETTINGS;
  }
  /* Datasheet, M_ODR table note: 100 Hz only with the accelerometer in
   * power-down or running faster than 50 Hz. */
  if (s->mag_odr == LSM303D_MAG_ODR_100HZ && s->acc_odr != LSM303D_ACC_ODR_OFF &&
      s->acc_odr <= LSM303D_ACC_ODR_50HZ) {
    return LSM303D_E_BAD_SETTINGS;
  }
  return LSM303D_OK;
}

/* ---- bus helpers -------------------------------------------------------- */

/* A bus callback may only return OK or a bus error; anything else would be
 * mistaken for a driver status, so it becomes a generic bus error. */
static NOINLINE lsm303d_status bus_status(uint8_t s) {
  if (s == LSM303D_OK) return LSM303D_OK;
  if (s >= LSM303D_E_NO_DEVICE && s <= LSM303D_E_TOO_LONG) return s;
  return LSM303D_E_BUS;
}

/* One transfer with the device at dev->addr: a register read (with
 * auto-increment for more than one byte) or a one-byte register write. */
static NOINLINE lsm303d_status xfer(const lsm303d_dev *dev, uint8_t reg, uint8_t *buf,
                                    uint8_t len, uint8_t write) {
  const lsm303d_i2c *b = dev->bus;
  if (write) return bus_status(b->write(b->ctx, dev->addr, reg, buf, 1));
  if (len > 1) reg |= LSM303D_REG_AUTO_INC;
  return bus_status(b->read(b->ctx, dev->addr, reg, buf, len));
}

static lsm303d_status read_regs(const lsm303d_dev *dev, uint8_t reg, uint8_t *buf, uint8_t len) {
  return xfer(dev, reg, buf, len, 0);
}

static lsm303d_status write_reg(const lsm303d_dev *dev, uint8_t reg, uint8_t value) {
  return xfer(dev, reg, &value, 1, 1);
}

static int bus_ok(const lsm303d_i2c *bus) {
  return bus != NULL && bus->read != NULL && bus->write != NULL;
}

/* ---- probe -------------------------------------------------------------- */

lsm303d_status lsm303d_probe(lsm303d_dev *dev, const lsm303d_i2c *bus, uint8_t first_addr) {
  lsm303d_status result = LSM303D_E_NO_DEVICE;
  uint8_t i, id, addr, wrong_addr = 0, wrong_id = 0;

  if (dev == NULL || !bus_ok(bus) ||
      (first_addr != LSM303D_ADDR_SA0_HIGH && first_addr != LSM303D_ADDR_SA0_LOW)) {
    return LSM303D_E_BAD_ARG;
  }
  dev->bus = bus;
  dev->state = LSM303D_STATE_NONE;
  /* first_addr, then the other one (0x1D ^ 0x1E = 0x03). */
  for (i = 0, addr = first_addr; i < 2; i++, addr ^= LSM303D_ADDR_SA0_HIGH ^ LSM303D_ADDR_SA0_LOW) {
    lsm303d_status st;
    dev->addr = addr;
    st = read_regs(dev, LSM303D_REG_WHO_AM_I, &id, 1);
    if (st == LSM303D_OK) {
      if (id == LSM303D_WHO_AM_I_VALUE) {
        dev->who_am_i = id;
        dev->state = LSM303D_STATE_PROBED;
        return LSM303D_OK;
      }
      /* Remember only the first impostor: it is what the user wired. */
      if (result != LSM303D_E_WRONG_ID) {
        wrong_addr = addr;
        wrong_id = id;
        result = LSM303D_E_WRONG_ID;
      }
    } else if (result == LSM303D_E_NO_DEVICE) {
      result = st;  /* a bus fault says more than "nothing there" */
    }
  }
  dev->addr = wrong_addr;
  dev->who_am_i = wrong_id;
  return result;
}

/* ---- configure ---------------------------------------------------------- */

/* Register write order: CTRL0, then the accelerometer scale before its rate
 * (CTRL2, CTRL1), then the magnetometer (CTRL5, CTRL6) and its mode last
 * (CTRL7); FIFO_CTRL after them. CTRL3/CTRL4 (interrupt pin routing) are
 * not written. The first six are read back from the CTRL block. */
#define WRITE_COUNT 7
#define VERIFY_COUNT 6
#define CTRL_COUNT 8  /* CTRL0 (1Fh) .. CTRL7 (26h) */
static const uint8_t write_order[WRITE_COUNT] LSM303D_FLASH = {
    LSM303D_REG_CTRL0, LSM303D_REG_CTRL2, LSM303D_REG_CTRL1, LSM303D_REG_CTRL5,
    LSM303D_REG_CTRL6, LSM303D_REG_CTRL7, LSM303D_REG_FIFO_CTRL};

/* Register values for settings `s`, by register: v[reg - CTRL0] (the write
 * and the check then index both arrays alike; unwritten ones stay 0). */
#define V(reg) v[LSM303D_REG_##reg - LSM303D_REG_CTRL0]
#define VALUE_COUNT (LSM303D_REG_FIFO_CTRL - LSM303D_REG_CTRL0 + 1)
static void ctrl_values(const lsm303d_settings *s, uint8_t v[VALUE_COUNT]) {
  memset(v, 0, VALUE_COUNT);
  /* CTRL0 = 0x00: BOOT = 0 (normal); FIFO_EN = 0, FTH_EN = 0 (FIFO off, so
   * the output registers hold the newest sample); bits 4:3 = 00 (required);
   * HP_CLICK = HPIS1 = HPIS2 = 0 (no high-pass on click/interrupts). */
  V(CTRL0) = 0x00;
  /* CTRL2 = AFS << 3, e.g. 0x00 at +-2 g: ABW = 00 (773 Hz anti-alias
   * filter); AFS = full-scale code (000 +-2 g .. 100 +-16 g); bit 2 = 0;
   * AST = 0 (self-test off); SIM = 0 (SPI 4-wire, unused on I2C). */
  V(CTRL2) = (uint8_t)(s->acc_fs << LSM303D_CTRL2_AFS_SHIFT);
  /* CTRL1 = AODR << 4 | 0x0F, e.g. 0x4F = 0b0100_1111 at 25 Hz:
   * AODR = acc data rate code (0000 power-down .. 1010 1600 Hz);
   * BDU = 1 (block data update: low and high byte always from one sample);
   * AZEN = AYEN = AXEN = 1 (all axes on). */
  V(CTRL1) = (uint8_t)((s->acc_odr << LSM303D_CTRL1_AODR_SHIFT) | LSM303D_CTRL1_BDU |
                   LSM303D_CTRL1_AXYZ_EN);
  /* CTRL5 = 0x60 | M_ODR << 2, e.g. 0x6C = 0b0110_1100 at 25 Hz:
   * TEMP_EN = 0 (temperature sensor off); M_RES = 11 (high resolution);
   * M_ODR = mag data rate code (000 3.125 Hz .. 101 100 Hz);
   * LIR2 = LIR1 = 0 (interrupt requests not latched). */
  V(CTRL5) = (uint8_t)(LSM303D_CTRL5_M_RES_HIGH | (s->mag_odr << LSM303D_CTRL5_M_ODR_SHIFT));
  /* CTRL6 = MFS << 5, e.g. 0x00 at +-2 gauss, 0x20 at +-4 gauss:
   * MFS = full-scale code (00 +-2 .. 11 +-12 gauss); other bits 0. */
  V(CTRL6) = (uint8_t)(s->mag_fs << LSM303D_CTRL6_MFS_SHIFT);
  /* CTRL7 = 0x00: AHPM = 00 (normal high-pass mode); AFDS = 0 (accel filter
   * bypassed); T_ONLY = 0; MLP = 0 (no low-power mode, so M_ODR applies);
   * MD = 00 (continuous conversion). Written last of the CTRL block: the
   * magnetometer starts with its rate and scale already set. */
  V(CTRL7) = LSM303D_CTRL7_MD_CONTINUOUS;
  /* FIFO_CTRL = 0x00: FM = 000 (bypass: no FIFO), FTH = 00000. Its known
   * value also ends every accelerometer burst as a check byte. */
  V(FIFO_CTRL) = LSM303D_FIFO_CTRL_BYPASS;
}
#undef V

static lsm303d_status read_burst(const lsm303d_dev *dev, uint8_t is_mag,
                                 uint8_t raw[LSM303D_MAG_BURST]);

lsm303d_status lsm303d_configure(lsm303d_dev *dev, const lsm303d_settings *s) {
  uint8_t want[VALUE_COUNT], got[CTRL_COUNT];
  lsm303d_status st;
  uint8_t i;

  if (dev == NULL || s == NULL) return LSM303D_E_BAD_ARG;
  st = lsm303d_settings_check(s);
  if (st != LSM303D_OK) return st;
  /* A state past NONE means probe checked the bus and found the sensor. */
  if (dev->state == LSM303D_STATE_NONE) return LSM303D_E_NOT_CONFIGURED;

  dev->state = LSM303D_STATE_PROBED;  /* until every step below succeeds */
  ctrl_values(s, want);
  for (i = 0; i < WRITE_COUNT; i++) {
    const uint8_t reg = LSM303D_RD_U8(&write_order[i]);
    st = write_reg(dev, reg, want[reg - LSM303D_REG_CTRL0]);
    if (st != LSM303D_OK) return st;
  }

  /* A device that ACKs but does not keep what it was told is not usable. */
  st = read_regs(dev, LSM303D_REG_CTRL0, got, CTRL_COUNT);
  if (st != LSM303D_OK) return st;
  for (i = 0; i < VERIFY_COUNT; i++) {
    const uint8_t at = (uint8_t)(LSM303D_RD_U8(&write_order[i]) - LSM303D_REG_CTRL0);
    if (got[at] != want[at]) return LSM303D_E_VERIFY;
  }

  /* Drop any sample converted under the old settings (reading the outputs
   * clears data-ready), so the first sample reported uses the new scale.
   * The same bursts as a read, so their check bytes are tried here too
   * (got is scratch now). */
  for (i = 0; i < 2; i++) {
    st = read_burst(dev, (uint8_t)(i == 0), got);  /* magnetometer first */
    if (st != LSM303D_OK) return st;
  }

  dev->settings = *s;
  dev->state = LSM303D_STATE_CONFIGURED;
  return LSM303D_OK;
}

/* ---- reading ------------------------------------------------------------ */

/* X, Y, Z and the check byte after them (lsm303d_regs.h: LSM303D_MAG_BURST). */
static lsm303d_status read_burst(const lsm303d_dev *dev, uint8_t is_mag,
                                 uint8_t raw[LSM303D_MAG_BURST]) {
  uint8_t reg = LSM303D_REG_OUT_X_L_A, len = LSM303D_ACC_BURST, check = LSM303D_FIFO_CTRL_BYPASS;
  lsm303d_status st;
  if (is_mag) {
    reg = LSM303D_REG_OUT_X_L_M;
    len = LSM303D_MAG_BURST;
    check = LSM303D_WHO_AM_I_VALUE;
  }
  st = read_regs(dev, reg, raw, len);
  if (st != LSM303D_OK) return st;
  return raw[(uint8_t)(len - 1u)] == check ? LSM303D_OK : LSM303D_E_GARBLED;
}

/* Status register, then one burst of X, Y, Z (low byte first).
 *
 * A released SDA reads as 0xFF, which is also a genuine status (every
 * data-ready and overrun bit set). A genuine one reads the same again, since
 * only reading the outputs clears it; so 0xFF is read twice before use. */
static NO_SHRINK_WRAP lsm303d_status read_vec(lsm303d_dev *dev, uint8_t is_mag,
                                               lsm303d_sample *out) {
  const uint8_t status_reg = is_mag ? LSM303D_REG_STATUS_M : LSM303D_REG_STATUS_A;
  uint8_t status, raw[LSM303D_MAG_BURST], src = 0, sat, bit, tries = 2;
  const uint8_t *p = raw;
  int16_t *v;
  lsm303d_status st;

  if (dev == NULL || out == NULL) return LSM303D_E_BAD_ARG;
  /* CONFIGURED: probe checked the bus */
  if (dev->state != LSM303D_STATE_CONFIGURED) return LSM303D_E_NOT_CONFIGURED;

  do {  /* once, and once more after an OK 0xFF */
    st = read_regs(dev, status_reg, &status, 1);
  } while (st == LSM303D_OK && status == 0xFF && --tries);
  if (st != LSM303D_OK) return st;
  if ((status & LSM303D_STATUS_ZYXDA) == 0) return LSM303D_NO_DATA;

  st = read_burst(dev, is_mag, raw);
  if (st != LSM303D_OK) return st;
  if (LSM303D_MROI_CHECK && is_mag && dev->settings.check_mroi) {
    st = read_regs(dev, LSM303D_REG_INT_SRC_M, &src, 1);
    if (st != LSM303D_OK) return st;
  }

  /* Every transfer succeeded: only now is *out written. */
  sat = (src & LSM303D_INT_SRC_M_MROI) ? LSM303D_SAT_MROI : 0;
  for (v = out->v, bit = LSM303D_SAT_X; bit <= LSM303D_SAT_Z; bit <<= 1, p += 2) {
    const uint16_t u = (uint16_t)(p[0] | (uint16_t)p[1] << 8);
    memcpy(v++, &u, 2);  /* two's complement bits: int16_t by definition */
    /* -32768 (0x8000) and +32767 (0x7FFF) are the only values this maps to
     * 0xFFFF and 0xFFFE. */
    if ((uint16_t)(u + 0x7FFFu) >= 0xFFFEu) sat |= bit;
  }
  out->sat = sat;
  return (status & LSM303D_STATUS_ZYXOR) ? LSM303D_OVERRUN : LSM303D_OK;
}

lsm303d_status lsm303d_read_mag(lsm303d_dev *dev, lsm303d_sample *out) {
  return read_vec(dev, 1, out);
}

lsm303d_status lsm303d_read_acc(lsm303d_dev *dev, lsm303d_sample *out) {
  return read_vec(dev, 0, out);
}
