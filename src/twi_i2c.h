// The LSM303D driver's I2C interface (lsm303d_i2c) directly on the TWI
// hardware of the ATmega328P (Uno) and ATmega2560 (Mega): a polling bus
// master without buffers or interrupts, in place of the Wire library
// (src/wire_i2c.h). docs/WIRING.md compares the two.
#ifndef TWI_I2C_H
#define TWI_I2C_H

#include <stdint.h>

#include "lsm303d.h"

// The adapter's callbacks for lsm303d_probe(): a constant, so filling it
// costs no code.
extern const lsm303d_i2c twi_i2c_bus;

// Enables the TWI as bus master at IFIT_I2C_CLOCK_HZ (100000 or 400000)
// with the internal pull-ups on SDA and SCL (as Wire.begin() does). Every
// wait for the hardware is bounded by IFIT_I2C_TIMEOUT_US (board_config.h;
// at least that long, capped near 32 ms; 0 gives the cap): a stuck bus then
// ends the transfer with LSM303D_E_TIMEOUT and a TWI reset. The settings
// are constants here, so they cost no code or RAM on the board.
void twi_i2c_begin();

#endif  // TWI_I2C_H
