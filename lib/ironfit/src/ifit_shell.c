/*
 * Line assembly, words, the command table and the error table of the
 * serial protocol. Tables are NUL-separated flash strings walked by index:
 * no pointer tables, so nothing of them is copied to RAM on AVR.
 */
#include "ifit_shell.h"

#include <stddef.h>

#include "ifit_pgm.h"

/* ---- line assembly -------------------------------------------------------- */

void ifit_shell_init(ifit_shell *sh) {
  sh->len = 0;
  sh->buf[0] = '\0';
}

uint8_t ifit_shell_byte(ifit_shell *sh, uint8_t byte) {
  const uint8_t len = sh->len;
  if (len == 0u) {
    sh->buf[0] = '\0';  /* a new line: no spoiled mark from the last one */
  }
  if (byte == '\n') {
    sh->len = 0;
    sh->buf[len <= IFIT_SHELL_LINE_MAX ? len : 0] = '\0';
    return len > IFIT_SHELL_LINE_MAX        ? IFIT_SHELL_TOO_LONG
           : sh->buf[0] == IFIT_SHELL_SPOILED ? IFIT_SHELL_BAD_CHAR
                                              : len != 0u;  /* IFIT_SHELL_LINE or _NONE */
  }
  if (byte == '\r') {
    return IFIT_SHELL_NONE;
  }
  if (len > IFIT_SHELL_LINE_MAX) {
    return IFIT_SHELL_NONE;  /* too long already: nothing more counts */
  }
  sh->len = (uint8_t)(len + 1u);
  if (byte == '\t') {
    byte = ' ';
  }
  if (byte < 0x20u || byte > 0x7Eu) {
    sh->buf[0] = IFIT_SHELL_SPOILED;  /* the text no longer matters, only the length */
  } else if (len < IFIT_SHELL_LINE_MAX && sh->buf[0] != IFIT_SHELL_SPOILED) {
    sh->buf[len] = (char)byte;
  }
  return IFIT_SHELL_NONE;
}

uint8_t ifit_shell_split(ifit_shell *sh) {
  uint8_t count = 0;
  uint8_t in_word = 0;
  for (char *p = sh->buf; *p != '\0'; p++) {
    const uint8_t space = *p == ' ';
    if (space) {
      *p = '\0';
    } else if (!in_word && count <= IFIT_SHELL_MAX_WORDS) {
      count++;
    }
    in_word = !space;
  }
  return count;
}

/* The NULs after a word end at the next word. */
static const char *skip_nuls(const char *p) {
  while (*p == '\0') {
    p++;
  }
  return p;
}

const char *ifit_shell_first(const ifit_shell *sh) { return skip_nuls(sh->buf); }

const char *ifit_shell_next(const char *word) {
  while (*word != '\0') {
    word++;
  }
  return skip_nuls(word);
}

/* ---- tables ------------------------------------------------------------- */

IFIT_NOINLINE const char *ifit_shell_nth(const char *list, uint8_t count, uint8_t index) {
  return index < count ? ifit_flash_nth(list, index) : NULL;
}

/* The first column of docs/PROTOCOL.md's command table, in command id order
 * (a test compares them). */
static const char USAGE[] IFIT_FLASH =
    "ping\0"
    "help\0"
    "info\0"
    "cal start [MODEL] [N] [host]\0"
    "cal status\0"
    "cal stop\0"
    "cal save\0"
    "cal load\0"
    "cal clear\0"
    "cal get\0"
    "cal set MODEL FS A11 A12 A13 A22 A23 A33 B1 B2 B3 FIELD\0"
    "cal sums\0"
    "feed X Y Z\0"
    "stream KIND [RATE]\0"
    "stop\0"
    "config\0"
    "config KEY VALUE";

const char *ifit_shell_usage(uint8_t row) {
  return ifit_shell_nth(USAGE, IFIT_SHELL_USAGE_ROWS, row);
}

/* Rows are walked in order, each compared word by word with the line: a
 * row's name words are its lower-case words before the first argument
 * (arguments are upper case or bracketed). */
uint8_t ifit_shell_find(const ifit_shell *sh, uint8_t count, uint8_t *name_words) {
  const char *u = USAGE;
  for (uint8_t row = 0; row < IFIT_CMD_COUNT; row++) {
    const char *w = ifit_shell_first(sh);
    for (uint8_t k = 1;; u++, w++) {  /* k: the name word being compared, from 1 */
      const char c = (char)ifit_flash_u8(u);
      if (c != ' ' && c != '\0') {
        if (c != *w) {
          break;
        }
        continue;
      }
      if (*w != '\0') {
        break;  /* the line's word is longer */
      }
      const char next = c == '\0' ? '\0' : (char)ifit_flash_u8(u + 1);
      if (next < 'a' || next > 'z') {
        *name_words = k;  /* that was the last name word */
        return row;
      }
      if (k == count) {
        break;  /* the line ends before the name does */
      }
      k++;
      w = ifit_shell_next(w) - 1;  /* the loop steps onto it */
    }
    while (ifit_flash_u8(u++) != 0u) {
      /* to the next row */
    }
  }
  *name_words = 0;
  return IFIT_CMD_NONE;
}

/* Messages for a person at a terminal: the AVR build leaves them out
 * (IFIT_MESSAGES, ifit_pgm.h; the host tools print their own text for each
 * code), so the board's error lines are `err CODE`. */

/* Wire name and message of each code, one after the other, from 1 (the
 * names alone without the messages). */
#if IFIT_MESSAGES
#define MSG(text) text "\0"
#define PER_CODE 2u
#else
#define MSG(text)
#define PER_CODE 1u
#endif
static const char ERRORS[] IFIT_FLASH =
    "unknown_command\0" MSG("see help")
    "bad_args\0" MSG("wrong arguments")
    "line_too_long\0" MSG("over 160 characters")
    "bad_char\0" MSG("not printable ASCII")
    "busy\0" MSG("cal stop first")
    "not_collecting\0" MSG("no such collection")
    "nothing_to_save\0" MSG("identity or stored")
    "none_stored\0" MSG("EEPROM empty")
    "no_cal\0" MSG("identity in use")
    "invalid_cal\0" MSG("rejected")
    "sensor\0" MSG("absent or failing")
    "eeprom\0" MSG("write not verified");

static const char UNKNOWN[] IFIT_FLASH = "unknown";

static const char *err_text(uint8_t err, uint8_t message) {
  const uint8_t i = (uint8_t)(err - 1u);  /* 0 wraps past the table too */
  if (i >= IFIT_ERR_COUNT - 1u) {
    return UNKNOWN;
  }
  if (PER_CODE == 1u && message) {
    return UNKNOWN + sizeof UNKNOWN - 1u;  /* its NUL: the empty message */
  }
  return ifit_shell_nth(ERRORS, PER_CODE * (IFIT_ERR_COUNT - 1u), (uint8_t)(PER_CODE * i + message));
}

const char *ifit_shell_err_name(uint8_t err) { return err_text(err, 0); }
const char *ifit_shell_err_message(uint8_t err) { return err_text(err, 1); }
