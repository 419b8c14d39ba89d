/*
 * Portability macros: constant tables and strings in flash on AVR (plain
 * const data elsewhere), and an out-of-line hint for the AVR's multiplies.
 *
 * The Uno has 2 KB of RAM and avr-gcc copies every ordinary `const` object
 * into it at start-up, so tables and strings carry IFIT_FLASH and are read
 * through these macros. On other targets the macros are plain reads.
 */
#ifndef IFIT_PGM_H
#define IFIT_PGM_H

#include <stdint.h>

#if defined(__AVR__)
#include <avr/pgmspace.h>
#define IFIT_FLASH PROGMEM
#define ifit_flash_u8(p)  ((uint8_t)pgm_read_byte(p))
#define ifit_flash_i8(p)  ((int8_t)pgm_read_byte(p))
#define ifit_flash_str(p) ((const char *)pgm_read_word(p))
#else
#define IFIT_FLASH
#define ifit_flash_u8(p)  (*(const uint8_t *)(p))
#define ifit_flash_i8(p)  (*(const int8_t *)(p))
#define ifit_flash_str(p) (*(const char *const *)(p))
#endif

#ifdef __cplusplus
extern "C" {
#endif
/* Text number k (from 0) of a flash list of NUL-separated strings
 * (ifit_status.c). */
const char *ifit_flash_nth(const char *list, uint8_t k);
#ifdef __cplusplus
}
#endif

/* Keeps a helper out of line: inlined into a loop, avr-gcc widens a
 * 16 x 16 -> 32 bit multiply to a 32 x 32 library call (3x the cycles). */
#if defined(__GNUC__)
#define IFIT_NOINLINE __attribute__((noinline))
#else
#define IFIT_NOINLINE
#endif

/* Inlines a part of a function that a second caller also wants alone. */
#if defined(__GNUC__)
#define IFIT_ALWAYS_INLINE inline __attribute__((always_inline))
#else
#define IFIT_ALWAYS_INLINE inline
#endif

/* Placement on AVR: a call reaches 4 KB with a 2-byte rcall (-mrelax),
 * beyond that it is a 4-byte call. The linker puts named .text.* sections
 * after the rest of the code and just before libgcc and libm, so the
 * functions that call the float routines most (per byte of their own)
 * carry IFIT_NEAR_FP and sit next to them; the sketch's main and the
 * moment assembly, which call none, are kept in plain .text, out of that
 * window. Flash only: no change of what the code does. */
#if defined(__AVR__)
#define IFIT_NEAR_FP __attribute__((section(".text.ifit_near_fp")))
#else
#define IFIT_NEAR_FP
#endif

/* The window on libm's other side: the default AVR linker script puts
 * .fini9 right after every .text.* section (libm and libgcc included), and
 * in it our objects' code comes before libgcc's _exit (our objects are
 * linked first), so IFIT_AFTER_FP functions sit after the float routines
 * and reach them with rcall from above. Nothing falls into them: _exit
 * runs on from its own label (and main never returns). .fini9 is kept by
 * the linker script even when unused, so only a build that drops unused
 * functions itself (-flto: the firmware) turns it on, with
 * -DIFIT_AFTER_FP_SECTION=1 (mk/firmware.mk). Flash only, as above. */
#if defined(__AVR__) && defined(IFIT_AFTER_FP_SECTION) && IFIT_AFTER_FP_SECTION
#define IFIT_AFTER_FP __attribute__((section(".fini9")))
#else
#define IFIT_AFTER_FP
#endif

/* No shrink-wrapping for one function on AVR: its prologue once at the
 * entry, not copies of it on the paths that need it (fewer bytes, a few
 * cycles more on its early returns). Per function: for the whole image it
 * costs stack elsewhere. */
#if defined(__AVR__)
#define IFIT_NO_SHRINK_WRAP __attribute__((optimize("no-shrink-wrap")))
#else
#define IFIT_NO_SHRINK_WRAP
#endif

/* avr-gcc's -mcall-prologues replaces a function's pushes and pops by the
 * shared __prologue_saves__ / __epilogue_restores__ only when the
 * registers it saves run unbroken up to r29. IFIT_SAVES("r17") in a
 * function that leaves out r17 (an empty asm clobbering it) closes the gap:
 * one more register saved, 2 bytes of flash per register saved less. */
#ifndef IFIT_SAVES
#if defined(__AVR__)
#define IFIT_SAVES(...) __asm__ volatile("" ::: __VA_ARGS__)
#else
#define IFIT_SAVES(...) ((void)0)
#endif
#endif

/* Messages for a person (status, record and error texts): the AVR build
 * leaves them out to save flash (each message function then gives the empty
 * string; the wire names stay), the native build keeps them.
 * -DIFIT_MESSAGES=1 puts them back on AVR. */
#ifndef IFIT_MESSAGES
#if defined(__AVR__)
#define IFIT_MESSAGES 0
#else
#define IFIT_MESSAGES 1
#endif
#endif

#endif /* IFIT_PGM_H */
