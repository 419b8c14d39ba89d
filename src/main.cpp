// ironfit firmware: the thin sketch. It moves bytes between the UART (src/uart.h) and the
// device logic (lib/ironfit/src/ifit_device.h: shell, calibration engine,
// calibration in use, streams), samples from the LSM303D driver to it, and
// EEPROM bytes to the record module. No math here.
//
// Sensor health: a sensor is in trouble after IFIT_SENSOR_FAIL_STREAK failed
// polls in a row or IFIT_SENSOR_STALE_MS without a magnetometer sample; it is
// then probed and configured again every IFIT_SENSOR_RETRY_MS and counts as
// back with its next sample. The device prints `! sensor err=CODE` and
// `! sensor ok` (docs/PROTOCOL.md).
#include <Arduino.h>
#include "board_config.h"
#include "IronfitEeprom.h"
#include "ifit_device.h"
#include "ifit_probe.h"
#include "lsm303d.h"
#include "clock.h"
#include "uart.h"
#if IFIT_I2C_BACKEND == IFIT_I2C_TWI
#include "twi_i2c.h"
#else
#include "wire_i2c.h"
#endif

namespace {

#if IFIT_I2C_BACKEND == IFIT_I2C_TWI
const lsm303d_i2c &bus = twi_i2c_bus;  // constant: no set-up code
#else
lsm303d_i2c bus;
#endif
lsm303d_dev sensor;
lsm303d_sample mag, acc;  // latest samples (raw counts)
// ACC_HAVE once an accelerometer sample came (magnetometer samples go to the
// device from then on), IFIT_DEV_OVERRUN if one was lost since the last
// magnetometer sample.
uint8_t acc_state;
const uint8_t ACC_HAVE = 0x80;
static_assert((ACC_HAVE & IFIT_DEV_OVERRUN) == 0, "acc_state bits overlap");
uint8_t fail_streak;      // failed polls in a row, up to IFIT_SENSOR_FAIL_STREAK
// Times are the low 16 bits of clock_ms() (ms), refreshed far more often than
// their 65.5 s wrap.
uint16_t trouble_since_ms;  // the last configure (retries are timed from it)
uint16_t last_mag_ms;       // when the last magnetometer sample came
ifit_dev_sensor health;     // handed to the device on a poll's outcome

ifit_device dev;

static_assert(IFIT_MAG_CHECK_MROI <= LSM303D_MROI_CHECK,
              "check_mroi needs LSM303D_MROI_CHECK (include/lsm303d_config.h)");

void io_write(void *, const char *text, uint8_t len) {
  uart_write(reinterpret_cast<const uint8_t *>(text), len);
}

uint16_t io_tx_free(void *) { return uart_tx_free(); }

// Protocol settings (gauss, Hz, g) to the driver's register codes (the
// accelerometer runs at the magnetometer's rate, ifit_device.h), then probe
// and configure.
lsm303d_status configure(const ifit_dev_settings *s) {
  lsm303d_settings ls;
  ls.mag_fs = lsm303d_mag_fs_code(s->mag_fs);
  ls.mag_odr = lsm303d_mag_odr_code(s->mag_odr);
  ls.acc_fs = lsm303d_acc_fs_code(s->accel_fs);
  ls.acc_odr = LSM303D_ACC_ODR_OF_MAG(ls.mag_odr);
  ls.check_mroi = IFIT_MAG_CHECK_MROI;
  lsm303d_status st = lsm303d_probe(&sensor, &bus, IFIT_LSM_ADDR);
  if (st == LSM303D_OK) st = lsm303d_configure(&sensor, &ls);
  return st;
}

void note_sensor(ifit_dev_sensor *h, lsm303d_status st) {
  h->status = (uint8_t)st;
  h->addr = sensor.addr;
  h->id = sensor.who_am_i;
}

void io_apply(void *, const ifit_dev_settings *s, ifit_dev_sensor *out) {
  note_sensor(out, configure(s));
  last_mag_ms = trouble_since_ms = clock_ms16();
  acc_state = 0;
}

// The record's storage: the library's EEPROM store (lib/ironfit/src/IronfitEeprom.h),
// the same one user sketches load the calibration with.
const ifit_rec_store store = ironfit::eeprom_store(IFIT_EEPROM_BASE);
const char board_name[] PROGMEM = IFIT_BOARD_NAME;  // ifit_device.h: a flash string
const ifit_dev_io io = {nullptr, io_write, io_tx_free, io_apply, lsm303d_status_name, &store,
                        board_name};

// The device keeps the sensor's state and prints a change of its status.
__attribute__((noinline)) void set_health(lsm303d_status st) {
  note_sensor(&health, st);
  ifit_device_set_sensor(&dev, &health);
}

// One poll of both sensors: OK after a new magnetometer sample (given to the
// device), NO_DATA while waiting for one, or the first bus error.
lsm303d_status poll_sensor(uint32_t now) {
  lsm303d_status st = lsm303d_read_acc(&sensor, &acc);
  if (lsm303d_has_sample(st)) {
    acc_state |= st == LSM303D_OVERRUN ? ACC_HAVE | IFIT_DEV_OVERRUN : ACC_HAVE;
  } else if (st != LSM303D_NO_DATA) {
    return st;
  }
  st = lsm303d_read_mag(&sensor, &mag);
  if (!lsm303d_has_sample(st)) return st;
  last_mag_ms = (uint16_t)now;
  uint8_t flags = acc_state;  // ACC_HAVE, and the accelerometer's overrun
  if (flags & ACC_HAVE) {
    if (mag.sat) flags |= IFIT_DEV_MAG_SAT;
    if (acc.sat) flags |= IFIT_DEV_ACC_SAT;
    if (st == LSM303D_OVERRUN) flags |= IFIT_DEV_OVERRUN;
    acc_state = ACC_HAVE;
    ifit_device_on_sample(&dev, mag.v, acc.v, flags & (uint8_t)~ACC_HAVE, now);
  }
  return LSM303D_OK;
}

void service_sensor(uint32_t now) {
  const uint16_t now_ms = (uint16_t)now;
  if (sensor.state == LSM303D_STATE_CONFIGURED) {
    IFIT_MARK_BEGIN(IFIT_MARK_POLL);
    lsm303d_status st = poll_sensor(now);
    IFIT_MARK_END(IFIT_MARK_POLL);
    if (st <= LSM303D_NO_DATA) {  // OK or NO_DATA (poll_sensor never gives OVERRUN)
      fail_streak = 0;             // the bus works
      if (st == LSM303D_OK) {
        // Healthy: should trouble start, the first retry is due at once.
        trouble_since_ms = (uint16_t)(now_ms - IFIT_SENSOR_RETRY_MS);
        set_health(st);
        return;
      }
      if ((uint16_t)(now_ms - last_mag_ms) <= IFIT_SENSOR_STALE_MS) return;  // sample due
    } else if (fail_streak < IFIT_SENSOR_FAIL_STREAK && ++fail_streak < IFIT_SENSOR_FAIL_STREAK) {
      return;  // one bad transfer: poll again
    }
    set_health(st);  // failing, or no sample for too long
  }
  // Missing, failing or silent: find and configure it again now and then.
  if ((uint16_t)(now_ms - trouble_since_ms) >= IFIT_SENSOR_RETRY_MS) {
    // last_mag_ms counts only once a configure succeeds (it is read only
    // while the sensor is configured), so it is set either way.
    trouble_since_ms = last_mag_ms = now_ms;
    configure(ifit_device_settings(&dev));
  }
}

}  // namespace

// The sketch's own main() in place of the Arduino core's (which would add
// serialEventRun() to every pass of the loop, for a serialEvent() this
// sketch does not have).
// In plain .text, not .text.startup: out of the window next to libm that
// the float code uses (IFIT_NEAR_FP, lib/ironfit/src/ifit_pgm.h).
__attribute__((section(".text"))) int main() {
  clock_begin();  // the ms count; interrupts on
  uart_begin(IFIT_SERIAL_BAUD);
#if IFIT_I2C_BACKEND == IFIT_I2C_TWI
  twi_i2c_begin();  // IFIT_I2C_CLOCK_HZ, IFIT_I2C_TIMEOUT_US
#else
  wire_i2c_begin(&bus, IFIT_I2C_CLOCK_HZ, IFIT_I2C_TIMEOUT_US);
#endif
  ifit_device_init(&dev, &io);
  uint16_t last_poll_ms = 0;  // when the status was last polled
  for (;;) {
    for (int16_t c; (c = uart_read()) >= 0;) ifit_device_on_byte(&dev, (uint8_t)c);
    uint32_t now = clock_ms();
    if ((uint16_t)((uint16_t)now - last_poll_ms) >= IFIT_SENSOR_POLL_MS) {
      last_poll_ms = (uint16_t)now;
      service_sensor(now);
    }
    ifit_device_tick(&dev, now);
  }
}
