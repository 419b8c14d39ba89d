// Build options of the LSM303D driver for this firmware (lib/lsm303d/src/lsm303d.h
// reads this file when it is on the include path).
#ifndef LSM303D_CONFIG_H
#define LSM303D_CONFIG_H

// The firmware never sets check_mroi (IFIT_MAG_CHECK_MROI in board_config.h is
// 0), so the driver's INT_SRC_M code is left out.
#define LSM303D_MROI_CHECK 0

#endif  // LSM303D_CONFIG_H
