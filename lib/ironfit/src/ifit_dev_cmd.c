/*
 * The argument parser, and the commands that are not about calibration:
 * ping, help, info, stream, stop, config (docs/PROTOCOL.md). Each command
 * checks all of its arguments before it changes anything, so a refused
 * command changes nothing.
 */
#include <stddef.h>

#include "ifit_dev_int.h"
#include "ifit_shell.h"
#include "ifit_text.h"
#include "ifit_record.h"

/* ---- arguments ----------------------------------------------------------- */

/* docs/PROTOCOL.md, "Settings": the allowed values of each key, in the
 * order of ifit_dev_settings (0 ends a shorter list; 0 itself is allowed
 * where it comes first). */
#define KEY_LIST 6
static const uint8_t KEY_VALUES[][KEY_LIST] IFIT_FLASH = {
  {2, 4, 8, 12}, {3, 6, 12, 25, 50, 100}, {2, 4, 6, 8, 16}, {0, 1}, {0, 1},
};
#define KEY_ACCEL_FS 2  /* keys up to this one configure the sensor */
#define KEY_COUNT 5

typedef char ifit_dev_check_keys[IFIT_DEV_KEY_MAG_FS == 0 && IFIT_DEV_KEY_MAG_ODR == 1 &&
                                         IFIT_DEV_KEY_ACCEL_FS == KEY_ACCEL_FS &&
                                         IFIT_DEV_SETTING_NONE == KEY_LIST ? 1 : -1];

/* The first entry equal to `value`; a 0 counts only where it comes first. */
uint8_t ifit_device_setting_index(uint8_t key, uint8_t value) {
  uint8_t i = 0;
  while (i < KEY_LIST && ifit_flash_u8(&KEY_VALUES[key][i]) != value) {
    i++;
  }
  return value != 0u || i == 0u ? i : KEY_LIST;
}

/* Is `value` one of `key`'s values? */
static uint8_t listed(uint8_t key, uint8_t value) {
  return ifit_device_setting_index(key, value) < KEY_LIST;
}

/* Name kinds A_MODEL .. A_KEY: the first of the device's names, how many,
 * and the value of the first; integer kinds A_U16 .. A_VALUE: the lowest
 * and the highest value, the lowest little-endian int16, the highest uint16. */
static const uint8_t NAME_KINDS[][3] IFIT_FLASH = {
  {NAMES_MODEL, 5, 0}, {NAMES_MODEL + 1u, 4, 1}, {NAMES_HOST, 1, 1},
  {NAMES_KIND + 1u, 5, IFIT_DEV_STREAM_RAW}, {NAMES_KEY, 5, 0},
};
static const uint8_t RANGES[][4] IFIT_FLASH = {
  {0, 0, 0xFF, 0xFF}, {0x00, 0x80, 0xFF, 0x7F}, {2, 0, 12, 0}, {1, 0, 255, 0}, {0, 0, 255, 0},
};

static uint16_t flash_u16(const uint8_t *p) {
  return (uint16_t)(ifit_flash_u8(p) | (uint16_t)ifit_flash_u8(p + 1) << 8);
}

/* One word as `kind`; 0 if it is not one. */
static uint8_t parse_one(uint8_t kind, const char *w, ifit_arg *out) {
  if (kind == (uint8_t)A_F32[0]) {
    return ifit_text_parse_f32(w, &out->f);
  }
  if (kind < (uint8_t)A_F32[0]) {
    const uint8_t *l = NAME_KINDS[kind - 1u];
    const uint8_t count = ifit_flash_u8(&l[1]);
    const uint8_t i = ifit_dev_lookup(w, ifit_flash_u8(&l[0]), count);
    if (i >= count) {
      return 0;  /* *out untouched, as the number parsers leave it */
    }
    out->low = (uint8_t)(i + ifit_flash_u8(&l[2]));  /* the rest is 0 (ifit_dev_args) */
    return 1;
  }
  const uint8_t *r = RANGES[kind - (uint8_t)A_U16[0]];
  return ifit_text_parse_int(w, (int16_t)flash_u16(r), flash_u16(r + 2), &out->i) &&
         (kind != (uint8_t)A_FS[0] || listed(0, (uint8_t)out->i));  /* as mag_fs */
}

uint8_t ifit_dev_args(const char *spec, const char *arg, uint8_t argc, ifit_arg *out) {
  uint8_t used = 0;
  for (uint8_t s; (s = ifit_flash_u8(spec++)) != 0u; out++) {
    const uint8_t optional = s == (uint8_t)A_OPT[0];
    if (optional) {
      s = ifit_flash_u8(spec++);
    }
    out->i = 0;  /* what an absent one is; a refused word leaves it */
    if (used < argc && parse_one(s, arg, out)) {
      if (++used < argc) {
        arg = ifit_shell_next(arg);
      }
    } else if (!optional) {
      return 0;  /* a required one is missing or wrong */
    }
  }
  return used == argc;
}

/* "ok\n", and info's "\nok\n" around it */
static const char NL_OK[] IFIT_FLASH = "\nok\n";
#define OK (NL_OK + 1)

/* A final line of flash text (`ok ...`); returns 0 for the dispatcher. */
static uint8_t ok_line(const ifit_device *dev, const char *fmt, const void *base) {
  ifit_dev_print(dev, fmt, base);
  return 0;
}

/* ---- ping, help, stop, info ------------------------------------------------ */

IFIT_DEV_CMD(ifit_dev_cmd_basic) {
  (void)a, (void)argc;
  const char *ok = IFIT_P("ok pong\n");
  if (id == IFIT_CMD_STOP) {
    dev->stream_kind = IFIT_DEV_STREAM_NONE;
    ifit_dev_mc_remember(dev);
    ok = IFIT_P("ok stopped\n");
  } else if (id == IFIT_CMD_HELP) {
    for (uint8_t row = 0; row < IFIT_SHELL_USAGE_ROWS; row++) {
      ifit_dev_print(dev, IFIT_P("* " F_NAME AT0 N_USAGE "\n"), &row);
    }
    ok = OK;
  }
  return ok_line(dev, ok, NULL);
}

/* Whether this build's fits remove the noise bias (ironfit.h, IFIT_ALS). */
#if IFIT_ALS
#define IFIT_ALS_WORD "on"
#else
#define IFIT_ALS_WORD "off"
#endif

IFIT_DEV_CMD(ifit_dev_cmd_info) {
  (void)a, (void)argc, (void)id;
  /* one line set from `set` on (the sensor is in it: D_SENSOR ...) */
  ifit_dev_print(dev, IFIT_P("* fw " IFIT_VERSION_STRING "\n* proto 1\n* board " F_BOARD AT0
                             "\n* fit als=" IFIT_ALS_WORD "\n* sensor " F_NAME D_SENSOR N_SENSOR " addr=0x" F_HEX D_ADDR
                             " id=0x" F_HEX D_ID "\n"
                             "* mag fs=" F_U8 SET_MAG_FS " odr=" F_ODR SET_MAG_ODR
                             " sens=" F_SENS SET_MAG_FS "\n* accel fs=" F_U8 SET_ACCEL_FS
                             " odr=" F_ODR SET_MAG_ODR "\n"),
                 &dev->set);
  ifit_dev_cal_fields(dev, ifit_dev_cal_active, &dev->cal, (dev->flags & IFIT_DEV_F_SAVED) != 0u);
  ifit_record stored;
  const ifit_rec_status st = ifit_rec_load(dev->io->store, &stored);
  ifit_dev_cal_fields(dev, IFIT_P("\n* cal stored"), st == IFIT_REC_OK ? &stored : NULL, 1);
  return ok_line(dev, NL_OK, NULL);
}

/* ---- stream --------------------------------------------------------------- */

#define STREAM_DEFAULT_HZ 10

IFIT_DEV_CMD(ifit_dev_cmd_stream) {
  (void)id;
  (void)argc;  /* a: kind, rate */
  /* At most the magnetometer's data rate: 3, 6, 12 for 3.125, 6.25, 12.5 Hz. */
  const uint8_t max_hz = dev->set.mag_odr;
  const uint8_t rate = (uint8_t)a[1].i;  /* A_BYTE: 1..255, or 0 when absent */
  if (rate > max_hz) {
    return IFIT_ERR_BAD_ARGS;
  }
  const uint8_t kind = (uint8_t)a[0].i;
#if !IFIT_MOTIONCAL
  if (kind == IFIT_DEV_STREAM_MOTIONCAL) {
    return IFIT_ERR_BAD_ARGS;  /* built without MotionCal mode */
  }
#endif
  if (kind != IFIT_DEV_STREAM_RAW && kind != IFIT_DEV_STREAM_MOTIONCAL && !ifit_dev_has_cal(dev)) {
    return IFIT_ERR_NO_CAL;
  }
  if (dev->sensor.status != 0u) {
    return IFIT_ERR_SENSOR;
  }
  dev->stream_kind = kind;
  dev->stream_rate = rate != 0u ? rate : (STREAM_DEFAULT_HZ < max_hz ? STREAM_DEFAULT_HZ : max_hz);
  dev->flags = (uint8_t)((dev->flags | IFIT_DEV_F_STREAM_SYNC) & ~IFIT_DEV_F_LOST);
#if IFIT_MOTIONCAL
  dev->mc_len = 0;
#endif
  ifit_dev_mc_remember(dev);  /* a MotionCal stream resumes after a reset */
  return ok_line(dev, IFIT_P("ok streaming kind=" F_NAME AT0 N_KIND " rate=" F_U8 "\x01" "\n"),
                 &dev->stream_kind);
}
/* the reply reads kind and rate as two adjacent bytes */
typedef char ifit_dev_check_stream[offsetof(ifit_device, stream_rate) ==
                                           offsetof(ifit_device, stream_kind) + 1u ? 1 : -1];

/* ---- config --------------------------------------------------------------- */


IFIT_DEV_CMD(ifit_dev_cmd_config) {
  (void)id;
  uint8_t kv[2];  /* key and value, for the replies */
  uint8_t *set = (uint8_t *)&dev->set;  /* the settings are the keys' bytes, in order */
  if (argc == 0u) {
    for (kv[0] = 0; kv[0] < KEY_COUNT; kv[0]++) {
      kv[1] = set[kv[0]];
      ifit_dev_print(dev, IFIT_P("* " F_NAME AT0 N_KEY " " F_U8 "\x01" "\n"), kv);
    }
    return ok_line(dev, OK, NULL);
  }
  if (argc != 2u) {
    return IFIT_ERR_BAD_ARGS;  /* a key without a value (the spec makes both optional) */
  }
  const uint8_t key = (uint8_t)a[0].i, value = (uint8_t)a[1].i, old = set[key];
  if (!listed(key, value)) {
    return IFIT_ERR_BAD_ARGS;
  }
  const ifit_engine *e = &dev->eng;
  if (key == 0u && value != old && e->state == IFIT_ENG_COLLECTING &&
      e->source == IFIT_ENG_SRC_SENSOR) {
    return IFIT_ERR_BUSY;  /* the sums of one collection must share one scale */
  }
  set[key] = value;
  /* The sensor keys go to the sensor at once. If it is healthy and refuses
   * them, the old settings are restored and applied again (the command
   * changes nothing); if it is already failing, they are kept for its next
   * configure. */
  if (key <= KEY_ACCEL_FS && dev->sensor.status == 0u) {
    const ifit_dev_io *io = dev->io;
    for (uint8_t again = 0;; again = 1) {  /* one call of apply for both tries */
      io->apply(io->ctx, &dev->set, &dev->sensor);  /* fills it whole */
      if (again) {
        if (dev->sensor.status != 0u) {  /* even the old ones failed: it was healthy */
          ifit_dev_print(dev, ifit_dev_sensor_event, &dev->sensor);
        }
        return IFIT_ERR_SENSOR;
      }
      if (dev->sensor.status == 0u) {
        break;
      }
      set[key] = old;
    }
  }
  /* key and value as little-endian int32s at 0 and 4 */
  return ok_line(dev, IFIT_P("ok " F_NAME AT0 N_KEY "=" F_U8 "\x04" "\n"), a);
}
typedef char ifit_dev_check_settings[sizeof(ifit_dev_settings) == KEY_COUNT ? 1 : -1];
