/*
 * Names and messages for status codes and models, in flash on AVR
 * (ifit_pgm.h): the firmware prints them straight from program memory.
 * The texts are an interface: host_tools/ironfit/status.py holds the same
 * table and a test compares them.
 *
 * Each table is one string of NUL-separated texts, so a lookup skips n
 * texts instead of reading a table of pointers (smaller on AVR: no pointer
 * per text, one lookup function). The last text of each list is what an
 * unknown code gets.
 *
 * The messages are for a person: the host tools keep their own copy
 * (status.py) and show that, not the board's, for a fit code, so the AVR
 * build leaves them out (480 bytes of flash) and ifit_status_message gives
 * the empty string there; the native library (the host's ctypes engine,
 * the tests) keeps them. -DIFIT_MESSAGES=1 puts them back on AVR.
 */
#include "ifit_pgm.h"
#include "ironfit.h"


/* status names (IFIT_STATUS_COUNT), then "unknown"; the model names apart,
 * so a firmware that prints only status names does not carry them. */
static const char NAMES[] IFIT_FLASH =
    "ok\0too_few\0all_alike\0collinear\0coplanar\0not_ellipsoid\0overflow\0bad_arg\0numeric\0"
    "unknown";
static const char MODEL_NAMES[] IFIT_FLASH = "auto\0sphere\0axis\0full\0planar";

#if IFIT_MESSAGES
static const char MESSAGES[] IFIT_FLASH =
    "calibration found\0"
    "too few samples for this model (need 2 per parameter)\0"
    "every sample is the same: is the sensor stuck?\0"
    "samples lie on a line: turn the board through more directions\0"
    "samples lie in a plane: tilt the board too, or use the planar model\0"
    "best fit is not a plausible ellipsoid (axis ratio above 20 or worse)\0"
    "more than 65,535 samples: the sums refused the rest\0"
    "invalid argument (null pointer or unknown model)\0"
    "the float solve broke down on these data\0"
    "unknown status code";
#endif

/* The one walk of a NUL-separated flash list (ifit_pgm.h): the device's
 * lists use it too. */
IFIT_NOINLINE const char *ifit_flash_nth(const char *list, uint8_t k) {
  while (k--) {
    while (ifit_flash_u8(list++) != 0) {
    }
  }
  return list;
}
#define nth ifit_flash_nth

const char *ifit_status_name(ifit_status s) {
  return nth(NAMES, s < IFIT_STATUS_COUNT ? s : IFIT_STATUS_COUNT);
}

#if IFIT_MESSAGES
const char *ifit_status_message(ifit_status s) {
  return nth(MESSAGES, s < IFIT_STATUS_COUNT ? s : IFIT_STATUS_COUNT);
}
#else
/* The NUL that ends the name list: an empty string in flash. */
const char *ifit_status_message(ifit_status s) {
  (void)s;
  return NAMES + sizeof NAMES - 1;
}
#endif

const char *ifit_model_name(ifit_model m) {
  return m < IFIT_MODEL_COUNT ? nth(MODEL_NAMES, m) : nth(NAMES, IFIT_STATUS_COUNT);
}
