/*
 * AVR benchmark of the device logic: cycles and stack of each step the
 * sketch runs, on a simulated AVR at 16 MHz (device_bench_sim.c counts the
 * cycles; see its header for the probe registers). Not part of any test
 * suite's build (this folder is below the suite); `make bench-device`
 * builds and runs it and prints the table.
 *
 * The device's output is counted, not sent: the figures are the logic's
 * own cost, without waiting for a UART.
 */
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/pgmspace.h>
#include <avr/sleep.h>
#include <math.h>
#include <string.h>

#include "ifit_device.h"
#include "ifit_text.h"

/* ---- probe registers --------------------------------------------------- */

/* The bench's stopwatch is marker section 0x7F (device_bench_sim.c); the
 * firmware's own markers (ifit_probe.h, 0x01..0x06) nest inside it. The
 * memory clobbers keep the compiler from moving work across the marks;
 * sp0 is where the measured step's stack starts. */
#define BENCH_SECTION 0x7Fu
static uint16_t sp0;
static void start(void) {
  __asm__ __volatile__("" ::: "memory");
  sp0 = SP;
  GPIOR0 = BENCH_SECTION;
  __asm__ __volatile__("" ::: "memory");
}
static uint32_t stop(void) {
  __asm__ __volatile__("" ::: "memory");
  GPIOR0 = BENCH_SECTION | 0x80u;
  uint32_t v = 0;
  for (uint8_t i = 0; i < 4; i++) v |= (uint32_t)GPIOR2 << (8 * i);
  return v;
}
static void say(const char *s) {
  while (*s) GPIOR1 = (uint8_t)*s++;
}
static void say_u32(uint32_t v) {
  char t[IFIT_TEXT_INT_SIZE];
  ifit_text_u32(t, v);
  say(t);
}

/* ---- stack high-water: paint the free RAM, see how deep a step wrote --- */

extern uint8_t __heap_start;
#define PAINT 0xA5u

static void paint(void) {
  uint8_t *p = &__heap_start;
  uint8_t *sp = (uint8_t *)SP;
  while (p < sp - 16) *p++ = PAINT;
}
/* Bytes below the step's starting stack pointer that it wrote. */
static uint16_t stack_used(void) {
  const uint8_t *p = &__heap_start;
  while (*p == PAINT) p++;
  return (uint16_t)(sp0 - (uint16_t)p);
}

/* ---- the board ------------------------------------------------------------ */

static uint32_t bytes_out;
static void count_write(void *ctx, const char *text, uint8_t len) {
  (void)ctx;
  (void)text;
  bytes_out += len;
}
static void apply(void *ctx, const ifit_dev_settings *s, ifit_dev_sensor *out) {
  (void)ctx;
  (void)s;
  out->status = 0;
  out->addr = 0x1d;
  out->id = 0x49;
}
static const char OK_NAME[] PROGMEM = "ok";
static const char *sensor_name(uint8_t st) {  /* a flash string, as on the board */
  (void)st;
  return OK_NAME;
}
static uint8_t eeprom[1024];
static uint8_t ee_read(void *ctx, uint16_t a) {
  (void)ctx;
  return eeprom[a];
}
static void ee_write(void *ctx, uint16_t a, uint8_t v) {
  (void)ctx;
  eeprom[a] = v;
}
static const ifit_rec_store store = {ee_read, ee_write, 0, 0, 1024};
static const char BOARD[] PROGMEM = "uno";  /* ifit_device.h: a flash string on AVR */
static const ifit_dev_io io = {0, count_write, 0, apply, sensor_name, &store, BOARD};
static ifit_device dev;

static __attribute__((noinline)) void line(const char *s) {
  while (*s) ifit_device_on_byte(&dev, (uint8_t)*s++);
}

/* One table row: what, cycles, ms at 16 MHz, deepest stack (bytes). */
static __attribute__((noinline)) void row(const char *what, uint32_t cycles, uint16_t stack) {
  say("| ");
  say(what);
  say(" | ");
  say_u32(cycles);
  say(" | ");
  char t[IFIT_TEXT_F32_SIZE];
  ifit_text_fixed(t, (float)cycles / 16000.0f, 2);
  say(t);
  say(" | ");
  say_u32(stack);
  say(" |\n");
}

/* Measures the last byte of a command line (the `\n` runs the command). */
/* Ends a measurement and prints its row: stop() strictly before the stack
 * scan (which is slow), so not as two arguments of one call. */
static void done(const char *what) {
  const uint32_t c = stop();
  row(what, c, stack_used());
}

static void row_line(const char *what, const char *text_without_newline) {
  line(text_without_newline);
  paint();
  start();
  ifit_device_on_byte(&dev, '\n');
  done(what);
}

/* A point of a tilted ellipsoid around (300, -200, 150), about 2000 counts. */
static void ellipsoid(uint16_t i, int16_t m[3]) {
  const float z = 1.0f - 2.0f * (float)((i * 37u) % 1000u) / 1000.0f;
  const float r = sqrtf(1.0f - z * z), a = (float)i * 2.39996f;  /* golden angle */
  m[0] = (int16_t)(300.0f + 2100.0f * r * cosf(a) + 60.0f * z);
  m[1] = (int16_t)(-200.0f + 1900.0f * r * sinf(a) + 100.0f * z);
  m[2] = (int16_t)(150.0f + 2000.0f * z + 40.0f * r * cosf(a));
}

static uint32_t t_ms;
static const int16_t flat[3] = {120, -80, 16300};

/* Feeds n ellipsoid samples as sensor samples; the worst and best cycles of
 * plain samples and of estimate samples. */
static void collect(uint16_t n, uint32_t *plain_max, uint32_t *estimate_max, uint16_t *stack) {
  *plain_max = *estimate_max = 0;
  *stack = 0;
  for (uint16_t i = 1; i <= n; i++) {
    int16_t m[3];
    ellipsoid(i, m);
    t_ms += 20;
    paint();
    start();
    ifit_device_on_sample(&dev, m, flat, 0, t_ms);
    const uint32_t c = stop();
    const uint16_t s = stack_used();
    if (s > *stack) *stack = s;
    uint32_t *worst = (i % IFIT_ENG_ESTIMATE_EVERY) == 0 ? estimate_max : plain_max;
    if (c > *worst) *worst = c;
  }
}

static void stream_row(const char *what, const char *cmd) {
  line(cmd);
  int16_t m[3];
  ellipsoid(7, m);
  t_ms += 1000;
  paint();
  start();
  ifit_device_on_sample(&dev, m, flat, 0, t_ms);
  done(what);
}

int main(void) {
  say("| step | cycles | ms at 16 MHz | stack bytes |\n| --- | --- | --- | --- |\n");
  memset(eeprom, 0xFF, sizeof eeprom);
  paint();
  start();
  done("(nothing: the probe's own cost)");
  paint();
  start();
  ifit_device_init(&dev, &io);
  done("boot (init, EEPROM load, boot line)");

  int16_t m[3] = {100, 200, 300};
  paint();
  start();
  ifit_device_on_sample(&dev, m, flat, 0, ++t_ms);
  done("sample, idle");

  line("config progress 0\n");
  line("cal start full\n");
  uint32_t plain, estimate;
  uint16_t stack;
  collect(1024, &plain, &estimate, &stack);
  row("sample while collecting, worst plain", plain, stack);
  row("sample that runs the estimate (sphere fit), worst", estimate, stack);

  line("config progress 1\n");
  ifit_device_tick(&dev, t_ms);
  t_ms += 600;
  paint();
  start();
  ifit_device_tick(&dev, t_ms);
  done("progress line (tick)");

  static ifit_result res;  /* static: only the fit's own stack counts */
  paint();
  start();
  ifit_fit(&dev.eng.mom, IFIT_MODEL_SPHERE, &res);
  done("ifit_fit sphere alone (the core, same build)");
  paint();
  start();
  ifit_fit(&dev.eng.mom, IFIT_MODEL_AUTO, &res);
  done("ifit_fit auto alone (the core, same build)");
  row_line("cal status", "cal status");
  row_line("cal stop, full, 1024 samples", "cal stop");
  line("cal start\n");
  collect(1024, &plain, &estimate, &stack);
  row_line("cal stop, auto, 1024 samples", "cal stop");
  row_line("cal get", "cal get");
  row_line("cal save", "cal save");
  row_line("cal sums", "cal sums");
  row_line("info", "info");
  row_line("cal set (12 numbers parsed)",
           "cal set full 2 4.9e-4 1.2e-6 -3e-6 5.1e-4 2.2e-6 5e-4 300 -200 150 2000");
  line("cal start host\n");
  row_line("feed X Y Z", "feed 1234 -2345 3456");
  row_line("help", "help");

  stream_row("sample, stream raw", "stream raw 50\n");
  stream_row("sample, stream cal", "stream cal 50\n");
  stream_row("sample, stream heading", "stream heading 50\n");

  char t[IFIT_TEXT_F32_SIZE];
  float v = 0;
  paint();
  start();
  ifit_text_sci(t, 1.23456789e-4f);
  done("ifit_text_sci, 9 digits");
  paint();
  start();
  ifit_text_parse_f32("-1.23456789e-04", &v);
  done("ifit_text_parse_f32");

  say("sizeof(ifit_device): ");
  say_u32(sizeof(ifit_device));
  say(" bytes (of which the core's moment sums ");
  say_u32(sizeof(ifit_moments));
  say(")\n");
  say("bytes the device wrote: ");
  say_u32(bytes_out);
  say("\n");
  cli();  /* sleeping with interrupts off ends the simulation */
  sleep_enable();
  sleep_cpu();
  return 0;
}
