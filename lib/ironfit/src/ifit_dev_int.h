/*
 * Internal interface between the device's modules (not for the sketch):
 *
 *   ifit_device.c     init, bytes -> commands (the handler table), samples,
 *                     the progress clock, sensor events
 *   ifit_dev_out.c    the line printer: flash formats that name struct fields
 *   ifit_dev_cmd.c    the argument parser; ping, help, info, stream, stop, config
 *   ifit_dev_cal.c    cal ..., feed; solving, reporting and accepting a collection
 *   ifit_dev_stream.c calibrated vectors and the `s` lines
 *
 * Replies are printed from flash formats that read their numbers straight
 * from the structs that hold them (a field is a code byte and its offset),
 * so a line costs one call instead of one per field.
 */
#ifndef IFIT_DEV_INT_H
#define IFIT_DEV_INT_H

#include "ifit_device.h"
#include "ifit_pgm.h"

#ifdef __cplusplus
extern "C" {
#endif

/* A string literal in flash on AVR (read with ifit_flash_u8). */
#if defined(__AVR__)
#define IFIT_P(s) PSTR(s)
#else
#define IFIT_P(s) (s)
#endif

/* ifit_device.flags */
#define IFIT_DEV_F_SAVED         0x01u  /* the calibration in use is the stored one */
#define IFIT_DEV_F_LOST          0x02u  /* a sample was lost since the last `s` line */
#define IFIT_DEV_F_STREAM_SYNC   0x04u  /* stream_due not set yet: the next sample is due */
#define IFIT_DEV_F_PROGRESS_SYNC 0x08u  /* progress_due not set yet */

#define IFIT_DEV_PROGRESS_MS 500u  /* `p` lines twice a second */

/* Identity: no calibration in use (model 0, A_inv = I, b = 0). */
static inline uint8_t ifit_dev_has_cal(const ifit_device *dev) { return dev->cal.model != 0u; }
void ifit_dev_set_identity(ifit_device *dev);

/* ---- the printer (ifit_dev_out.c) --------------------------------------- */
/* A format is a flash string: bytes 0x20..0x7E, '\n' and '\r' (MotionCal's
 * line end) are text; any other byte below 0x20 is a field, followed by the field's offset in `base` (one
 * byte, any value) and, for F_NAME, by a name list. Fields: */
#define F_U8    "\x01"  /* uint8_t, decimal */
#define F_U16   "\x02"  /* uint16_t */
#define F_I16   "\x03"  /* int16_t */
#define F_U32   "\x04"  /* uint32_t */
#define F_HEX   "\x05"  /* uint8_t as two hex digits (the format has the 0x before it) */
#define F_SCI   "\x06"  /* float, 9 significant digits (ifit_text_sci) */
#define F_RES   "\x07"  /* float as F_SCI; "-" when its sign bit is set (no residual yet) */
#define F_UT    "\x08"  /* field_uT of an ifit_record: the float (counts) times the
                           sensitivity of the record's full_scale_gauss, 3 decimals */
#define F_SENS  "\x09"  /* uint8_t full scale -> its mgauss per count, 3 decimals */
#define F_ODR   "\x0B"  /* uint8_t data rate (a listed one): 3, 6, 12 as 3.125, 6.25, 12.5 */
#define F_STR   "\x0C"  /* NUL-terminated RAM text at base + offset */
#define F_BOARD "\x18"  /* io->board (the offset byte is ignored) */
#define F_REP3  "\x0E"  /* the next field three times at consecutive offsets, each
                           after a space (no offset byte of its own) */
#define F_LIST8 "\x19"  /* as F_REP3, 8 times, each after a comma (MotionCal's lists) */
#define F_FIX2  "\x12"  /* float, fixed point, 2..5 decimals (0x10 + decimals) */
#define F_FIX3  "\x13"
#define F_FIX4  "\x14"
#define F_FIX5  "\x15"
#define F_NAME  "\x16"  /* uint8_t as a name: the byte after the offset says which list */
#define F_IF    "\x0F"  /* what follows, up to the matching F_FI, only if the byte at
                           the offset is not zero (they nest) */
#define F_FI    "\x10"  /* the end of an F_IF or F_IFZ (no offset byte) */
#define F_IFZ   "\x17"  /* as F_IF, if the byte is zero */
#define F_SUB   "\x11"  /* another format (the byte: its index in ifit_dev_out.c's
                           table, below), same base */
/* Sub-formats for F_SUB, on an ifit_record. */
#define SUB_NUMBERS "\x00"  /* " field=F field_uT=U res=R cov=C" */
#define SUB_MATRIX  "\x01"  /* the `* A_inv` and `* b` lines */
/* ... and on the end-of-collection report (ifit_dev_cal.c) */
#define SUB_REPORT  "\x02"  /* " model=M n=N [numbers] fs=G" */
#define SUB_TAIL    "\x03"  /* " source=host", " saved=yes seq=S" or " saved=no" */
/* ... and on an ifit_record (or what starts with one) */
#define SUB_SAVED   "\x04"  /* " saved=yes seq=S" */
#define SUB_UNSAVED "\x05"  /* " saved=no" */
/* ... and on an ifit_eng_progress */
#define SUB_PROGRESS "\x06"  /* " n=N cov=C res=R" (`p` lines, cal status) */
/* ... and on an ifit_record (or what starts with one) */
#define SUB_MODEL   "\x07"  /* " model=M" */
/* ... and on an ifit_rec_status byte (cal set, a MotionCal packet) */
#define SUB_INVALID "\x08"  /* "invalid_cal REASON" */
/* ... and on an ifit_record */
#define SUB_SEQ     "\x09"  /* " seq=S" */
extern const char ifit_dev_sub_report[];
extern const char ifit_dev_sub_tail[];
extern const char ifit_dev_sub_saved[];
extern const char ifit_dev_sub_unsaved[];
/* Name lists for F_NAME. */
#define N_MODEL     "\x98"  /* auto sphere axis full planar (IFIT_MODEL_*) */
#define N_STATUS    "\x01"  /* ifit_status_name */
#define N_RECST     "\x02"  /* ifit_rec_status_name */
#define N_STATE     "\x03"  /* ifit_engine_state_name */
#define N_HINT      "\x04"  /* ifit_engine_hint_name */
#define N_ERR       "\x05"  /* ifit_shell_err_name */
#define N_USAGE     "\x06"  /* ifit_shell_usage */
/* Messages (from N_MESSAGES on): printed with a space before them, and not
 * at all when empty (the AVR build leaves them out: IFIT_MESSAGES). */
#define N_STATUSMSG "\x07"  /* ifit_status_message */
#define N_RECMSG    "\x08"  /* ifit_rec_status_message */
#define N_ERRMSG    "\x09"  /* ifit_shell_err_message */
#define N_MESSAGES  0x07u
/* F_MSG(offset N_...MSG): a message field, in the formats only where the
 * messages are built (elsewhere each would print nothing: no bytes for it). */
#if IFIT_MESSAGES
#define F_MSG(at_list) F_NAME at_list
#else
#define F_MSG(at_list) ""
#endif
#define N_SENSOR    "\x0A"  /* io->sensor_name */
/* 0x80 + i: entry i + value of the device's own list (ifit_dev_out.c). */
#define N_SOURCE    "\x80"  /* board host motioncal (IFIT_REC_SRC_*) */
#define N_BRANCH    "\x83"  /* lg frobenius */
#define N_REASON    "\x85"  /* requested coplanar bic */
#define N_ENGSRC    "\x88"  /* sensor host (IFIT_ENG_SRC_*) */
#define N_KIND      "\x8A"  /* - raw cal unit heading motioncal (IFIT_DEV_STREAM_*) */
#define N_KEY       "\x90"  /* mag_fs mag_odr accel_fs autosave progress */
#define NAMES_KIND 10u      /* the same positions as numbers, for lookups */
#define NAMES_MODEL 24u
#define NAMES_KEY  16u
#define NAMES_HOST 9u

/* Offsets (checked against offsetof in ifit_dev_out.c). ifit_record: */
#define R_SEQ   "\x00"
#define R_MODEL "\x02"
#define R_SRC   "\x03"
#define R_FS    "\x04"
#define R_N     "\x06"
#define R_AINV  "\x08"
#define R_B     "\x2C"
#define R_FIELD "\x38"
#define R_RES   "\x3C"
#define R_COV   "\x40"
/* ifit_result (A_inv .. coverage as in ifit_record): */
#define S_STATUS "\x00"
#define S_REASON "\x02"
#define S_BRANCH "\x03"
#define S_MRES   "\x44"
/* ifit_eng_progress: */
#define P_COV   "\x00"
#define P_RES   "\x04"
#define P_N     "\x08"
#define P_GATED "\x0A"
#define P_HINT  "\x0C"
#define P_STATE "\x0D"
#define P_MODEL "\x0E"
/* ifit_device, from `set` (the same on AVR and hosts: the fields from `set` to `eng`): */
#define D_SENSOR    "\x05"  /* ifit_dev_sensor */
#define D_ADDR      "\x06"
#define D_ID        "\x07"
#define D_CAL_MODEL "\x12"  /* cal.model: 0 for the identity */
/* ifit_dev_settings and ifit_dev_sensor: */
#define SET_MAG_FS   "\x00"
#define SET_MAG_ODR  "\x01"
#define SET_ACCEL_FS "\x02"
#define SEN_STATUS   "\x00"
#define SEN_ADDR     "\x01"
#define SEN_ID       "\x02"
/* Offset 0 of anything (a lone byte, the first field). */
#define AT0 "\x00"

void ifit_dev_print(const ifit_device *dev, const char *fmt, const void *base);
/* uT per count at full scale fs gauss (F_UT, MotionCal's units): one copy. */
float ifit_dev_ut_per_count(uint8_t fs);
void ifit_dev_ch(const ifit_device *dev, char c);
/* Can a droppable line (`s`, `p`: at most IFIT_DEV_DROP_LINE bytes) go out
 * now? When not, the line is skipped whole: never cut, never blocking. */
#define IFIT_DEV_DROP_LINE 64u
uint8_t ifit_dev_room(const ifit_device *dev);
/* On an ifit_dev_sensor: `! sensor ok` or `! sensor err=CODE`, a change of its status. */
extern const char ifit_dev_sensor_event[];
/* `err NAME MESSAGE` for a shell error code. */
void ifit_dev_err(const ifit_device *dev, uint8_t err);
/* RAM word equals flash string? */
uint8_t ifit_dev_word_is(const char *word, const char *flash_s);
/* Index (0..count-1) of `word` among the device's own names first..first +
 * count - 1, or count. */
uint8_t ifit_dev_lookup(const char *word, uint8_t first, uint8_t count);

/* ---- commands ------------------------------------------------------------ */
/* Parsed arguments: integers, names (their index) and floats. */
typedef union {
  int32_t i;
  float   f;
  uint8_t low;  /* i's low byte (little-endian): where a name's index is stored */
} ifit_arg;
#define IFIT_DEV_MAX_ARGS 12  /* cal set */

/* A handler gets the arguments after the command's name, parsed by the
 * dispatcher with the command's spec (ifit_device.c: a line whose words do
 * not fit it is refused with bad_args before any handler runs), their
 * count, and the command's id (one handler serves several commands). A
 * handler returns 0 when it sent its final `ok` line, an IFIT_ERR_* code
 * for the dispatcher to send, or IFIT_DEV_REPLIED when it sent its own
 * `err` line. A refused command changes nothing. */
#define IFIT_DEV_REPLIED 0xFFu
typedef uint8_t (*ifit_dev_cmd)(ifit_device *dev, const ifit_arg *a, uint8_t argc, uint8_t id);

/* Argument kinds of a spec (a flash string of kinds; A_OPT before one
 * makes it optional: it is skipped when the word does not parse as it). */
#define A_OPT      "\x80"
#define A_MODEL    "\x01"  /* auto sphere axis full planar */
#define A_FITMODEL "\x02"  /* sphere axis full planar */
#define A_HOST     "\x03"  /* the word `host`: 1 */
#define A_KIND     "\x04"  /* raw cal unit heading motioncal: IFIT_DEV_STREAM_* */
#define A_KEY      "\x05"  /* a setting: its index */
#define A_F32      "\x06"  /* float */
#define A_U16      "\x07"  /* 0..65535 */
#define A_I16      "\x08"  /* -32768..32767 */
#define A_FS       "\x09"  /* full scale: 2, 4, 8, 12 */
#define A_BYTE     "\x0A"  /* 1..255 (a rate) */
#define A_VALUE    "\x0B"  /* 0..255 (a setting's value) */
/* Fills out[i] for spec item i (0 for an absent optional one); 1 if every
 * word parsed, in order, and none is left over. */
uint8_t ifit_dev_args(const char *spec, const char *arg, uint8_t argc, ifit_arg *out);

#define IFIT_DEV_CMD(name) uint8_t name(ifit_device *dev, const ifit_arg *a, uint8_t argc, uint8_t id)
IFIT_DEV_CMD(ifit_dev_cmd_basic);      /* ping, help, stop */
IFIT_DEV_CMD(ifit_dev_cmd_info);
IFIT_DEV_CMD(ifit_dev_cmd_stream);
IFIT_DEV_CMD(ifit_dev_cmd_config);
IFIT_DEV_CMD(ifit_dev_cmd_cal_start);
IFIT_DEV_CMD(ifit_dev_cmd_cal_report); /* cal status, cal get, cal sums */
IFIT_DEV_CMD(ifit_dev_cmd_cal_stop);
IFIT_DEV_CMD(ifit_dev_cmd_cal_store);  /* cal save, cal load, cal clear */
IFIT_DEV_CMD(ifit_dev_cmd_cal_set);
IFIT_DEV_CMD(ifit_dev_cmd_feed);

/* ---- calibration (ifit_dev_cal.c) --------------------------------------- */
/* A flash text (the line's start: "* cal active" etc.), then the
 * calibration fields of r (docs/PROTOCOL.md), or " none" for r NULL. */
void ifit_dev_cal_fields(const ifit_device *dev, const char *prefix, const ifit_record *r,
                         uint8_t saved);
extern const char ifit_dev_cal_active[];  /* "* cal active": info's and cal get's */
/* Loads the stored calibration into the one in use (identity if none). */
void ifit_dev_cal_boot(ifit_device *dev);
/* The engine reached its target: solve (on `work`, see ifit_engine_stop)
 * and send `! cal done` / `! cal failed`. */
void ifit_dev_cal_finish_event(ifit_device *dev, void *work);

/* Stores *r (r->seq becomes its sequence number); 0, or IFIT_ERR_EEPROM
 * unless the save kept it and it loads back as the newest record. */
uint8_t ifit_dev_save_verified(const ifit_device *dev, ifit_record *r);
/* Marks the calibration in use as the stored one (1) or not (0). */
void ifit_dev_set_saved(ifit_device *dev, uint8_t saved);
/* *r becomes the calibration in use, stored (saved 1) or not (0). */
void ifit_dev_use_cal(ifit_device *dev, const ifit_record *r, uint8_t saved);

/* ---- MotionCal mode (ifit_dev_motioncal.c) -------------------------------- */
#define IFIT_DEV_MC_PACKET 68u  /* bytes of MotionCal's calibration packet */
#define IFIT_DEV_MC_RELEASE 0x01u  /* ifit_dev_mc_byte: a held 117 is text: the shell gets it first */
#define IFIT_DEV_MC_TAKEN   0x02u  /* ... this byte is part of a candidate packet: not for the shell */
/* One received byte, in MotionCal mode: IFIT_DEV_MC_* bits. A complete
 * packet with a good CRC is converted, validated, used, stored and echoed. */
#if IFIT_MOTIONCAL
uint8_t ifit_dev_mc_byte(ifit_device *dev, uint8_t c);
/* The `Raw:` line of one sample. */
void ifit_dev_mc_line(const ifit_device *dev, const int16_t mag[3], const int16_t accel[3]);
/* CR LF (the end of the line before), then the `Cal1:` and `Cal2:` lines
 * of the calibration in use. */
void ifit_dev_mc_echo(const ifit_device *dev);
/* Stores in EEPROM whether the stream is MotionCal's (to resume it at boot). */
void ifit_dev_mc_remember(const ifit_device *dev);
/* At boot: resumes a remembered MotionCal stream. */
void ifit_dev_mc_boot(ifit_device *dev);
#else
/* Without MotionCal mode its stream is never started (`stream motioncal` is
 * bad_args), so these are never reached with work to do. */
#define ifit_dev_mc_byte(dev, c) ((void)(dev), (void)(c), (uint8_t)0)
#define ifit_dev_mc_line(dev, mag, accel) ((void)0)
#define ifit_dev_mc_remember(dev) ((void)(dev))
#define ifit_dev_mc_boot(dev) ((void)(dev))
#endif

/* ---- stream (ifit_dev_stream.c) ----------------------------------------- */
/* The `s` line of the current kind for one sample, if it is due. */
void ifit_dev_stream_sample(ifit_device *dev, const int16_t mag[3], const int16_t accel[3],
                            uint8_t flags, uint32_t t_ms);

#ifdef __cplusplus
}
#endif

#endif /* IFIT_DEV_INT_H */
