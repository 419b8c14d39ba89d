// Synchronous TWI master for the LSM303D driver (see twi_i2c.h).
//
// Each step writes TWCR and waits for its end; TWSR & 0xF8 then says what happened
// (ATmega328P datasheet, 2-wire serial interface: status codes for master
// transmitter and receiver modes; the ATmega2560 has the same TWI):
//   0x08 START sent, 0x10 repeated START sent, 0x38 arbitration lost,
//   0x18 / 0x20 SLA+W sent, ACK / NACK;  0x28 / 0x30 data sent, ACK / NACK;
//   0x40 / 0x48 SLA+R sent, ACK / NACK;  0x50 / 0x58 data received, ACK / NACK sent;
//   0x00 bus error (illegal START or STOP).
// Outcomes map to driver statuses as the Wire adapter maps Wire's codes:
// no acknowledge of the address, or of the register byte before a read, is
// no_device (an LSM303D acknowledges every register byte); a NACK on a
// written data byte or on the register byte of a write is nack_data; a wait
// longer than the timeout is timeout (and resets the TWI); anything else is
// bus_error. There is no buffer, so no transfer is too long, and a read
// always gets every byte it asks for (the master clocks them in): a read of
// 0 bytes, which I2C cannot do, is refused as too_long, as with Wire.
#include "board_config.h"

#if IFIT_I2C_BACKEND == IFIT_I2C_TWI

#include "twi_i2c.h"

#include <avr/interrupt.h>
#include <avr/io.h>

namespace {

const uint8_t kTimedOut = 0x01;  // not a TWI status (those are multiples of 8)
const uint8_t kGo = _BV(TWINT) | _BV(TWEN);

// Polls before a timeout, about 0.5 us each: a poll of the end of a step
// takes about 8 cycles, so 2 polls a microsecond at 16 MHz.
const uint32_t kPolls = IFIT_I2C_TIMEOUT_US * (F_CPU / 8000000UL);
const uint16_t wait_polls = kPolls == 0 || kPolls > 0xFFFF ? 0xFFFF : (uint16_t)kPolls;
// SCL = F_CPU / (16 + 2 TWBR) with prescaler 1.
const uint8_t kTwbr = (uint8_t)((F_CPU / IFIT_I2C_CLOCK_HZ - 16) / 2);
volatile uint8_t step_done;  // set by the TWI interrupt at the end of a step

// Starts a step (TWCR = twcr) and waits for its end: the TWI status, or
// kTimedOut. The end is signalled by the TWI interrupt rather than polled in
// TWINT: simavr (1.6) never clears TWINT once set, so only its interrupt
// tells a step's end there; on the chip both work.
__attribute__((noinline)) uint8_t step(uint8_t twcr) {
  step_done = 0;
  TWCR = twcr | _BV(TWIE);
  uint16_t n = wait_polls;
  do {
    if (step_done) return TWSR & 0xF8;
  } while (--n);
  return kTimedOut;
}

// One step that must end with status `want`: LSM303D_OK, else `nack` if the
// other side did not acknowledge, else timeout or bus error.
__attribute__((noinline)) uint8_t expect(uint8_t twcr, uint8_t want, uint8_t nack) {
  uint8_t twi = step(twcr);
  // simavr (1.6) reports SLA+W with the data codes, 0x28 / 0x30 for ACK /
  // NACK; the chip never sends 0x28 there.
  if (twi == want || (want == 0x18 && twi == 0x28)) return LSM303D_OK;
  if (twi == kTimedOut) return LSM303D_E_TIMEOUT;
  if (twi == 0x20 || twi == 0x30 || twi == 0x48) return nack;
  return LSM303D_E_BUS;
}

__attribute__((noinline)) uint8_t send(uint8_t byte, uint8_t want, uint8_t nack) {
  TWDR = byte;
  return expect(kGo, want, nack);
}

// Ends a transfer with `result`: a STOP, or after a timeout a reset of the
// TWI (as Wire's reset-on-timeout does), so the next transfer starts clean.
__attribute__((noinline)) uint8_t finish(uint8_t result) {
  if (result != LSM303D_E_TIMEOUT) {
    TWCR = kGo | _BV(TWSTO);
    uint16_t n = wait_polls;
    do {
      if (!(TWCR & _BV(TWSTO))) return result;  // the STOP is out
    } while (--n);
    result = LSM303D_E_TIMEOUT;
  }
  TWCR = 0;
  TWCR = _BV(TWEN);
  return result;
}

// START, SLA+W, the register; for a read, repeated START, SLA+R and the
// bytes (each acknowledged but the last: its NACK ends the read); for a
// write, the bytes. No acknowledge of the address means nobody is there;
// of the register byte, the same before a read (an LSM303D acknowledges
// every register byte) and a refused byte before a write.
// The callbacks' argument list with `read` in the place of ctx (unused), so
// that they jump here with their arguments in place (18 bytes less); no
// clone may drop or move an argument.
__attribute__((noinline, noclone)) uint8_t transfer(uint8_t read, uint8_t addr, uint8_t sub,
                                                    uint8_t *data, uint8_t len) {
  uint8_t st = expect(kGo | _BV(TWSTA), 0x08, LSM303D_E_BUS);
  if (st == LSM303D_OK) st = send((uint8_t)(addr << 1), 0x18, LSM303D_E_NO_DEVICE);
  if (st == LSM303D_OK) st = send(sub, 0x28, read ? LSM303D_E_NO_DEVICE : LSM303D_E_NACK_DATA);
  if (read) {
    if (st == LSM303D_OK) st = expect(kGo | _BV(TWSTA), 0x10, LSM303D_E_BUS);
    if (st == LSM303D_OK) st = send((uint8_t)(addr << 1 | 1), 0x40, LSM303D_E_NO_DEVICE);
  }
  for (; st == LSM303D_OK && len; len--, data++) {
    if (!read) {
      st = send(*data, 0x28, LSM303D_E_NACK_DATA);
    } else {
      const bool more = len > 1;
      st = expect(more ? kGo | _BV(TWEA) : kGo, more ? 0x50 : 0x58, LSM303D_E_BUS);
      *data = TWDR;  // reading TWDR also frees it for the next byte
    }
  }
  return finish(st);
}

uint8_t twi_write(void *, uint8_t addr, uint8_t sub, const uint8_t *data, uint8_t len) {
  return transfer(0, addr, sub, const_cast<uint8_t *>(data), len);  // only read when writing
}

uint8_t twi_read(void *, uint8_t addr, uint8_t sub, uint8_t *data, uint8_t len) {
  return len == 0 ? (uint8_t)LSM303D_E_TOO_LONG : transfer(1, addr, sub, data, len);
}

}  // namespace

const lsm303d_i2c twi_i2c_bus = {nullptr, twi_write, twi_read};

// The end of a step: mask the interrupt (TWINT stays set until the next step
// writes it; writing it as 0 here changes nothing) and tell step().
// In assembly: r24 only, and no flags touched, so no SREG save (18 bytes
// less than the C handler); step_done gets TWEN's bit, nonzero.
ISR(TWI_vect, ISR_NAKED) {
  asm volatile(
      "push r24\n\t"
      "ldi r24, %0\n\t"
      "sts %1, r24\n\t"
      "sts %2, r24\n\t"
      "pop r24\n\t"
      "reti" ::"M"(_BV(TWEN)), "n"(_SFR_MEM_ADDR(TWCR)), "i"(&step_done));
}

void twi_i2c_begin() {
#if defined(__AVR_ATmega2560__)
  PORTD |= _BV(PD0) | _BV(PD1);  // SCL, SDA (pins 21, 20) pull-ups
#else
  PORTC |= _BV(PC4) | _BV(PC5);  // SDA, SCL (A4, A5) pull-ups
#endif
  TWSR = 0;  // prescaler 1
  TWBR = kTwbr;
  TWCR = _BV(TWEN);
}

#endif  // IFIT_I2C_BACKEND == IFIT_I2C_TWI
