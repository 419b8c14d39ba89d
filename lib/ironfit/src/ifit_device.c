/*
 * The device: boot, the byte -> line -> command path, sample intake, the
 * progress clock and sensor events. The commands themselves are in
 * ifit_dev_cmd.c and ifit_dev_cal.c.
 */
#include "ifit_device.h"

#include <stddef.h>
#include <string.h>

#include "ifit_dev_int.h"
#include "ifit_probe.h"

void ifit_device_init(ifit_device *dev, const ifit_dev_io *io) {
  memset(dev, 0, sizeof *dev);
  dev->io = io;
  ifit_shell_init(&dev->shell);
  ifit_engine_init(&dev->eng);
  /* Power-on settings: docs/PROTOCOL.md, "Settings", column "default". */
  dev->set.mag_fs = 2;
  dev->set.mag_odr = 50;
  dev->set.accel_fs = 2;
  dev->set.progress = 1;  /* (coll_fs is read only after cal start sets it) */
  dev->flags = IFIT_DEV_F_STREAM_SYNC | IFIT_DEV_F_PROGRESS_SYNC;
  io->apply(io->ctx, &dev->set, &dev->sensor);
  ifit_dev_cal_boot(dev);
  ifit_dev_mc_boot(dev);
  /* addr and id where the sensor (or an impostor) answered */
  ifit_dev_print(dev, IFIT_P("! boot fw=ironfit/" IFIT_VERSION_STRING " proto=1 board=" F_BOARD AT0
                             " sensor=" F_NAME D_SENSOR N_SENSOR " cal=" F_IF D_CAL_MODEL "stored"
                             F_FI F_IFZ D_CAL_MODEL "none" F_FI F_IF D_ADDR " addr=0x" F_HEX D_ADDR
                             " id=0x" F_HEX D_ID F_FI "\n"),
                 &dev->set);
}

/* ---- commands ----------------------------------------------------------- */

/* Handlers by command id (ifit_shell.h). */
static const ifit_dev_cmd HANDLERS[IFIT_CMD_COUNT] IFIT_FLASH = {
  ifit_dev_cmd_basic,      ifit_dev_cmd_basic,      ifit_dev_cmd_info,
  ifit_dev_cmd_cal_start,  ifit_dev_cmd_cal_report, ifit_dev_cmd_cal_stop,
  ifit_dev_cmd_cal_store,  ifit_dev_cmd_cal_store,  ifit_dev_cmd_cal_store,
  ifit_dev_cmd_cal_report, ifit_dev_cmd_cal_set,    ifit_dev_cmd_cal_report,
  ifit_dev_cmd_feed,       ifit_dev_cmd_stream,     ifit_dev_cmd_basic,
  ifit_dev_cmd_config,
};
/* The arguments of each command (ifit_dev_args), by id: NUL-separated,
 * empty for the commands that take none. */
static const char SPECS[] IFIT_FLASH =
    "\0\0\0"                                           /* ping, help, info */
    A_OPT A_MODEL A_OPT A_U16 A_OPT A_HOST "\0"          /* cal start [MODEL] [N] [host] */
    "\0\0\0\0\0\0"                                  /* status, stop, save, load, clear, get */
    A_FITMODEL A_FS A_F32 A_F32 A_F32 A_F32 A_F32 A_F32 A_F32 A_F32 A_F32 A_F32 "\0"  /* cal set */
    "\0"                                                 /* cal sums */
    A_I16 A_I16 A_I16 "\0"                               /* feed X Y Z */
    A_KIND A_OPT A_BYTE "\0"                             /* stream KIND [RATE] */
    "\0"                                                 /* stop */
    A_OPT A_KEY A_OPT A_VALUE;                            /* config [KEY VALUE] */

#if defined(__AVR__)
#define handler(id) ((ifit_dev_cmd)pgm_read_word(&HANDLERS[id]))
#else
#define handler(id) (HANDLERS[id])
#endif

static void dispatch(ifit_device *dev) {
  const uint8_t count = ifit_shell_split(&dev->shell);
  if (count == 0u) {
    return;  /* spaces only: an empty line, no reply */
  }
  uint8_t name_words;
  const uint8_t id = ifit_shell_find(&dev->shell, count, &name_words);
  uint8_t err = IFIT_ERR_UNKNOWN_COMMAND;
  if (id != IFIT_CMD_NONE) {
    const char *arg = ifit_shell_first(&dev->shell);
    for (uint8_t i = 0; i < name_words && (uint8_t)(i + 1u) < count; i++) {
      arg = ifit_shell_next(arg);
    }
    const uint8_t argc = (uint8_t)(count - name_words);
    ifit_arg a[IFIT_DEV_MAX_ARGS];
    /* More words than any command takes: refused before they are parsed. */
    err = count > IFIT_SHELL_MAX_WORDS ||
                  !ifit_dev_args(ifit_shell_nth(SPECS, IFIT_CMD_COUNT, id), arg, argc, a)
              ? IFIT_ERR_BAD_ARGS
              : handler(id)(dev, a, argc, id);
  }
  if (err != 0u && err != IFIT_DEV_REPLIED) {
    ifit_dev_err(dev, err);
  }
}

/* The shell's line errors are the protocol's error codes one up. */
typedef char ifit_dev_check_line_errors[IFIT_SHELL_TOO_LONG + 1 == IFIT_ERR_LINE_TOO_LONG &&
                                                IFIT_SHELL_BAD_CHAR + 1 == IFIT_ERR_BAD_CHAR
                                            ? 1 : -1];

static IFIT_NOINLINE void shell_byte(ifit_device *dev, uint8_t byte) {
  const uint8_t got = ifit_shell_byte(&dev->shell, byte);
  if (got == IFIT_SHELL_NONE) {
    return;
  }
  IFIT_MARK_BEGIN(IFIT_MARK_LINE);
  if (got == IFIT_SHELL_LINE) {
    dispatch(dev);
  } else {
    ifit_dev_err(dev, (uint8_t)(got + 1u));
  }
  IFIT_MARK_END(IFIT_MARK_LINE);
}

/* Out of line (the sketch calls it once): the parsed arguments stay off the
 * stack of the samples' solves. In MotionCal mode the bytes of a candidate
 * packet are kept from the shell. */
IFIT_NOINLINE void ifit_device_on_byte(ifit_device *dev, uint8_t byte) {
  uint8_t mc = 0;
  if (dev->stream_kind == IFIT_DEV_STREAM_MOTIONCAL) {
    mc = ifit_dev_mc_byte(dev, byte);
    if (mc & IFIT_DEV_MC_RELEASE) {
      shell_byte(dev, 117u)  /* MotionCal's first magic byte */;
    }
  }
  if (!(mc & IFIT_DEV_MC_TAKEN)) {
    shell_byte(dev, byte);
  }
}

/* ---- samples, clock, sensor ------------------------------------------- */

/* A collection's end between two bytes: a line may be half received, so
 * the solve's scratch is a frame of its own here (out of line: the sketch's
 * loop does not carry it). */
static IFIT_NOINLINE void finish_on_sample(ifit_device *dev) {
  float work[IFIT_FIT_WORK_BYTES / sizeof(float)];
  ifit_dev_cal_finish_event(dev, work);
}

void ifit_device_on_sample(ifit_device *dev, const int16_t mag[3], const int16_t accel[3],
                           uint8_t flags, uint32_t t_ms) {
  IFIT_MARK_BEGIN(IFIT_MARK_SAMPLE);
  /* The `s` line first: the sample's own time, whatever the engine then
   * spends on it (a running estimate every 32 samples, a solve at the end). */
  ifit_dev_stream_sample(dev, mag, accel, flags, t_ms);
  ifit_engine *e = &dev->eng;
  if (e->state == IFIT_ENG_COLLECTING && e->source == IFIT_ENG_SRC_SENSOR &&
      ifit_engine_add(e, mag[0], mag[1], mag[2], flags & IFIT_DEV_MAG_SAT) == IFIT_ENG_TARGET) {
    finish_on_sample(dev);  /* collection over: the solve may take a while */
  }
  IFIT_MARK_END(IFIT_MARK_SAMPLE);
}

void ifit_device_tick(ifit_device *dev, uint32_t t_ms) {
  const uint16_t now = (uint16_t)t_ms;
  if (dev->eng.state != IFIT_ENG_COLLECTING || !dev->set.progress) {
    dev->flags |= IFIT_DEV_F_PROGRESS_SYNC;
    return;
  }
  if (dev->flags & IFIT_DEV_F_PROGRESS_SYNC) {  /* first tick of a collection */
    dev->flags &= (uint8_t)~IFIT_DEV_F_PROGRESS_SYNC;
    dev->progress_due = (uint16_t)(now + IFIT_DEV_PROGRESS_MS);
    return;
  }
  if ((int16_t)(uint16_t)(now - dev->progress_due) < 0) {
    return;
  }
  if (ifit_dev_room(dev)) {
    ifit_eng_progress p;
    ifit_engine_progress(&dev->eng, &p);
    ifit_dev_print(dev, IFIT_P("p" F_SUB SUB_PROGRESS " hint=" F_NAME P_HINT N_HINT
                               " gated=" F_U16 P_GATED "\n"),
                   &p);
  }
  dev->progress_due = (uint16_t)(dev->progress_due + IFIT_DEV_PROGRESS_MS);
  if ((int16_t)(uint16_t)(now - dev->progress_due) >= 0) {  /* fell behind: resync */
    dev->progress_due = (uint16_t)(now + IFIT_DEV_PROGRESS_MS);
  }
}

const char ifit_dev_sensor_event[] IFIT_FLASH =
    "! sensor " F_IFZ SEN_STATUS "ok" F_FI F_IF SEN_STATUS "err=" F_NAME SEN_STATUS N_SENSOR F_FI "\n";

void ifit_device_set_sensor(ifit_device *dev, const ifit_dev_sensor *s) {
  const uint8_t was = dev->sensor.status;
  dev->sensor = *s;
  if (s->status != was) {
    ifit_dev_print(dev, ifit_dev_sensor_event, s);
  }
}

const ifit_dev_settings *ifit_device_settings(const ifit_device *dev) { return &dev->set; }
