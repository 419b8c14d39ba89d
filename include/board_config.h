// Board settings of the ironfit firmware: serial link, I2C bus, sensor
// address and the sensor's power-on defaults. One place to change them; the
// sketch (src/main.cpp) only reads these names.
#ifndef BOARD_CONFIG_H
#define BOARD_CONFIG_H

#include "lsm303d.h"

#define IFIT_FW_NAME "ironfit"
#define IFIT_PROTO_VERSION 1  // docs/PROTOCOL.md

#if defined(ARDUINO_AVR_MEGA2560)
#define IFIT_BOARD_NAME "mega"  // SDA pin 20, SCL pin 21
#elif defined(ARDUINO_AVR_UNO)
#define IFIT_BOARD_NAME "uno"   // SDA A4, SCL A5
#else
#error "ironfit firmware: unsupported board (build for the Uno or the Mega 2560)"
#endif

// Serial link: 115200 baud, 8N1 (docs/PROTOCOL.md).
#define IFIT_SERIAL_BAUD 115200UL

// I2C: the LSM303D supports fast mode (400 kHz); 25 ms is the SMBus limit
// for clock stretching, so a longer stall is a stuck bus.
#define IFIT_I2C_CLOCK_HZ   400000UL
#define IFIT_I2C_TIMEOUT_US 25000UL

// Which I2C adapter the sketch uses (docs/WIRING.md, "I2C adapter"):
//   IFIT_I2C_TWI   src/twi_i2c.cpp, a polling master on the ATmega's TWI
//                  registers: about 2 KB less flash and 200 bytes less static
//                  RAM than Wire (the default on the Uno and the Mega);
//   IFIT_I2C_WIRE  src/wire_i2c.cpp on the Arduino Wire library (for other
//                  boards or to share the bus with Wire-based code).
// Override with -DIFIT_I2C_BACKEND=IFIT_I2C_WIRE (e.g. in platformio.ini's
// build_flags).
#define IFIT_I2C_TWI  1
#define IFIT_I2C_WIRE 2
#ifndef IFIT_I2C_BACKEND
#define IFIT_I2C_BACKEND IFIT_I2C_TWI
#endif
#if IFIT_I2C_BACKEND != IFIT_I2C_TWI && IFIT_I2C_BACKEND != IFIT_I2C_WIRE
#error "IFIT_I2C_BACKEND must be IFIT_I2C_TWI or IFIT_I2C_WIRE"
#endif

// Sensor address tried first: 0x1D (SA0 high, the Pololu MinIMU-9 v3
// default); the driver falls back to 0x1E (SA0 low).
#define IFIT_LSM_ADDR LSM303D_ADDR_SA0_HIGH

// Power-on sensor settings (docs/PROTOCOL.md, config defaults).
#define IFIT_MAG_ODR LSM303D_MAG_ODR_50HZ   // 50 Hz
#define IFIT_MAG_FS  LSM303D_MAG_FS_2GAUSS  // +-2 gauss: 0.080 mgauss/count
#define IFIT_ACC_ODR LSM303D_ACC_ODR_50HZ   // 50 Hz
#define IFIT_ACC_FS  LSM303D_ACC_FS_2G      // +-2 g: 0.061 mg/count
#define IFIT_MAG_CHECK_MROI 0               // INT_SRC_M MROI check off (1 needs
                                            // LSM303D_MROI_CHECK 1, include/lsm303d_config.h)

// Poll the sensor's status at most once per millisecond tick: a new sample
// is seen within about 1 ms, and the bus (and the simulator) is not kept busy
// with status reads in between.
#define IFIT_SENSOR_POLL_MS 1u

// No new magnetometer sample for this long (ms) while the sensor answers:
// report it (e.g. data-ready stuck). Longer than the slowest sample period
// (320 ms at 3.125 Hz).
#define IFIT_SENSOR_STALE_MS 1000UL

// Failed polls in a row before the sensor counts as in trouble: a single
// garbled or NACKed transfer is retried quietly.
#define IFIT_SENSOR_FAIL_STREAK 3

// While the sensor is missing or failing, try to find and configure it
// again this often (ms).
#define IFIT_SENSOR_RETRY_MS 1000UL

// EEPROM address of the calibration record (docs/RECORD.md: two slots,
// 144 bytes); the simulated and the host board use the same base.
#define IFIT_EEPROM_BASE 0

#endif  // BOARD_CONFIG_H
