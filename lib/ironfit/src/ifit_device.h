/*
 * ifit_device: everything the board does, behind an I/O struct, so the
 * Arduino sketch, the native host board (sim/hostboard) and the tests run
 * the same code. The sketch only moves bytes and samples:
 *
 *   at start: ifit_device_init(&dev, &io);     configures the sensor, prints the boot line
 *   forever:  each received byte: ifit_device_on_byte(&dev, c);
 *             on a new magnetometer sample:
 *               ifit_device_on_sample(&dev, mag, accel, flags, now_ms);
 *             on a change of sensor health:  ifit_device_set_sensor(&dev, &s);
 *             ifit_device_tick(&dev, now_ms);
 * (src/main.cpp does this with its own UART rings and millisecond clock.)
 *
 * The device holds the calibration in use (loaded from EEPROM at init
 * through ifit_record; the identity when none is stored), the settings of
 * docs/PROTOCOL.md, the calibration engine, the serial shell and the stream
 * state. Commands are answered inside ifit_device_on_byte, at the `\n`.
 *
 * Output goes through io->write in pieces of at most IFIT_DEV_CHUNK bytes
 * (today one byte a call: the device keeps no output buffer), always whole
 * lines between two calls of the device. Stream (`s`) and progress (`p`)
 * lines are dropped whole, never blocked on, when io->tx_free says the port
 * cannot take 64 bytes now (the protocol's "fewer lines, never stale
 * ones"); replies and events are always written.
 *
 * Units: magnetometer samples in raw counts at the current full scale
 * (settings.mag_fs); the calibration is kept in counts at the full scale it
 * was made at and raw counts are rescaled by the ratio of the sensitivities
 * (0.080 / 0.160 / 0.320 / 0.479 mgauss per count at 2 / 4 / 8 / 12 gauss)
 * before it is applied. `s cal` lines are in uT (1 mgauss = 0.1 uT).
 *
 * Portable C99: no Arduino headers, no heap, no static state; every byte of
 * state is in the caller's ifit_device (see sizeof, reported by the tests).
 */
#ifndef IFIT_DEVICE_H
#define IFIT_DEVICE_H

#include <stdint.h>

#include "ifit_engine.h"
#include "ifit_record.h"
#include "ifit_shell.h"
#include "ironfit.h"

#ifdef __cplusplus
extern "C" {
#endif

#define IFIT_DEV_PROTO_VERSION 1
#define IFIT_DEV_CHUNK 16  /* bytes per io->write call at most */
/* A sensor collection whose fit covers less of the sphere (the engine's
 * estimate, 0..1) is refused: `invalid_cal coverage` with a turn hint
 * (docs/PROTOCOL.md, "Result of a solve"; docs/MODELS.md, "Coverage"). */
#define IFIT_DEV_COV_MIN 0.5f
/* ... unless, with the noise-bias correction (IFIT_ALS), its predicted
 * error (ifit_result.error_deg) is below this: the data fix the fit even
 * where they do not go all round. Any fit predicted at IFIT_DEV_ERR_MAX_DEG
 * or worse is refused, `invalid_cal uncertain` (docs/MODELS.md, "When the
 * board refuses"). */
#define IFIT_DEV_ERR_PARTIAL_DEG 0.3125f
#define IFIT_DEV_ERR_MAX_DEG 3.0f
/* ... and only from a collection whose outlier gate kept at most this many
 * samples out: on partial coverage the few spikes that still land inside
 * the band fall where the data fix the fit least, and moved it degrees
 * while its prediction said a fifth of one (docs/MODELS.md, "When the
 * board refuses"). */
#define IFIT_DEV_PARTIAL_GATED_MAX 4u
/* The top 16 of the three's IEEE-754 bits (the low 16 are zero) */
#define IFIT_DEV_COV_MIN_HIGH 0x3F00u
#define IFIT_DEV_ERR_PARTIAL_HIGH 0x3EA0u
#define IFIT_DEV_ERR_MAX_HIGH 0x4040u

/* Settings (docs/PROTOCOL.md, "Settings"), in the protocol's own units. */
typedef struct {
  uint8_t mag_fs;    /* gauss: 2, 4, 8, 12 */
  uint8_t mag_odr;   /* Hz: 3, 6, 12, 25, 50, 100 (3, 6, 12: 3.125, 6.25, 12.5) */
  uint8_t accel_fs;  /* g: 2, 4, 6, 8, 16 */
  uint8_t autosave;  /* 1: save a good fit to EEPROM as soon as it is solved */
  uint8_t progress;  /* 1: `p` lines while collecting */
} ifit_dev_settings;
/* The accelerometer runs at the magnetometer's data rate (the LSM303D has
 * the same rates for both, and 100 Hz for the magnetometer needs the
 * accelerometer above 50 Hz). */

/* Sensor health as the sketch sees it. */
typedef struct {
  uint8_t status;  /* 0: configured and answering; else the driver's status code */
  uint8_t addr;    /* 7-bit I2C address that answered (0: none) */
  uint8_t id;      /* WHO_AM_I read there */
} ifit_dev_sensor;

/* Sample flags for ifit_device_on_sample. */
#define IFIT_DEV_MAG_SAT   0x01u  /* magnetometer clipped: kept out of the sums */
#define IFIT_DEV_ACC_SAT   0x02u  /* accelerometer clipped */
#define IFIT_DEV_OVERRUN   0x04u  /* a sample was lost before this one */

typedef struct {
  void *ctx;  /* passed to every callback */
  /* Bytes to the serial port (not NUL-terminated). */
  void (*write)(void *ctx, const char *text, uint8_t len);
  /* Bytes the port takes now without blocking; NULL: always enough. */
  uint16_t (*tx_free)(void *ctx);
  /* Configure the sensor for *s (accelerometer at the magnetometer's rate)
   * and say how it went (every field of *out). Called at init and by
   * `config` for the sensor keys. */
  void (*apply)(void *ctx, const ifit_dev_settings *s, ifit_dev_sensor *out);
  /* Wire name of a sensor status code ("ok", "no_device", ...); on AVR a
   * flash string (lsm303d_status_name fits). */
  const char *(*sensor_name)(uint8_t status);
  const ifit_rec_store *store;  /* EEPROM (docs/RECORD.md): at least 145 bytes, the
                                   record's 144 and the MotionCal mode's byte */
  const char *board;            /* "uno" or "mega"; on AVR a flash string (no RAM for it) */
} ifit_dev_io;

/* Build option: IFIT_MOTIONCAL 0 leaves MotionCal mode out (about 1 KB of
 * AVR flash: on the Uno, the room the noise-bias correction IFIT_ALS needs;
 * build/avr/uno/ironfit-als.elf). `stream motioncal` is then bad_args. */
#ifndef IFIT_MOTIONCAL
#define IFIT_MOTIONCAL 1
#endif

/* Stream kinds (IFIT_DEV_STREAM_NONE: not streaming). */
#define IFIT_DEV_STREAM_NONE    0
#define IFIT_DEV_STREAM_RAW     1
#define IFIT_DEV_STREAM_CAL     2
#define IFIT_DEV_STREAM_UNIT    3
#define IFIT_DEV_STREAM_HEADING 4
#define IFIT_DEV_STREAM_MOTIONCAL 5  /* `Raw:` lines, MotionCal's packets accepted */

/* Fields are private to the device's modules. The I/O pointer and the
 * small ones come first: on AVR a field within 63 bytes of the struct's
 * address is one instruction away. */
typedef struct {
  const ifit_dev_io *io;
  ifit_dev_settings set;
  ifit_dev_sensor   sensor;
  uint8_t           coll_fs;      /* mag_fs the running (or last) collection was made at */
  uint8_t           flags;        /* IFIT_DEV_F_* (ifit_dev_int.h) */
  uint8_t           stream_kind;  /* IFIT_DEV_STREAM_* */
  uint8_t           stream_rate;  /* lines per second */
  uint16_t          stream_due;   /* ms (low 16 bits of the clock) of the next line */
  uint16_t          progress_due; /* ms (low 16 bits) of the next `p` line */
  ifit_record       cal;          /* calibration in use; model 0 (auto): the identity */
  ifit_engine       eng;
  ifit_shell        shell;
#if IFIT_MOTIONCAL
  uint8_t           mc_len;       /* bytes of a candidate MotionCal packet in mc_buf */
  uint8_t           mc_buf[68];   /* a candidate MotionCal packet (IFIT_DEV_MC_PACKET) */
#endif
  char              out;          /* the byte being written (io->write takes its address) */
} ifit_device;

/* Applies the default settings (io->apply), loads the stored calibration
 * and prints the boot line. */
void ifit_device_init(ifit_device *dev, const ifit_dev_io *io);

/* One byte from the serial port; a complete line is answered at once. */
void ifit_device_on_byte(ifit_device *dev, uint8_t byte);

/* A new magnetometer sample (raw counts) with the latest accelerometer
 * sample (raw counts), IFIT_DEV_* flags, and the time in ms. Feeds a
 * sensor collection (solving it when its target is reached) and the stream. */
void ifit_device_on_sample(ifit_device *dev, const int16_t mag[3], const int16_t accel[3],
                           uint8_t flags, uint32_t t_ms);

/* Call often: sends the `p` lines while collecting. */
void ifit_device_tick(ifit_device *dev, uint32_t t_ms);

/* The sketch's view of the sensor changed (lost, or back after a new
 * configure with ifit_device_settings()): prints `! sensor err=CODE` or
 * `! sensor ok` when the status changes. */
void ifit_device_set_sensor(ifit_device *dev, const ifit_dev_sensor *s);

/* The settings in effect (for the sketch's re-configure after a loss). */
const ifit_dev_settings *ifit_device_settings(const ifit_device *dev);

/* The position of `value` among the allowed values of setting `key`
 * (docs/PROTOCOL.md, "Settings"), IFIT_DEV_SETTING_NONE if it is none. The
 * sensor keys' lists ascend as the LSM303D's codes do, so the position is
 * the driver's code (the sketch's io->apply needs no table of its own). */
#define IFIT_DEV_KEY_MAG_FS   0
#define IFIT_DEV_KEY_MAG_ODR  1
#define IFIT_DEV_KEY_ACCEL_FS 2
#define IFIT_DEV_SETTING_NONE 6
uint8_t ifit_device_setting_index(uint8_t key, uint8_t value);

#ifdef __cplusplus
}
#endif

#endif /* IFIT_DEVICE_H */
