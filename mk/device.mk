# The board's logic (ifit_engine, ifit_shell, ifit_device, ifit_text,
# ifit_heading): the native host board, its tests, and AVR figures.
#   make hostboard       build/native/ironfit-hostboard (the device on stdin/stdout or a pty)
#   make test-hostboard  the host board driven through pipes and a pty (pytest)
#   make device-size     flash per module and the device's static RAM on the ATmega328P
#   make bench-device    cycles and stack of every step on a simulated AVR, and device-size
# The GoogleTest suites test_engine, test_shell, test_device, test_heading and
# test_text are built and run by test-native (CMake picks up test/test_*/).

DEVICE_DIR     := $(BUILD)/device
HOSTBOARD      := $(BUILD)/native/ironfit-hostboard
HOSTBOARD_SRCS := $(sort $(wildcard sim/hostboard/*.c lib/ironfit/src/*.c)) lib/lsm303d/src/lsm303d_status.c
HOSTBOARD_OBJS := $(patsubst %.c,$(DEVICE_DIR)/host/%.o,$(HOSTBOARD_SRCS))
HOSTBOARD_CFLAGS := -std=c99 -O2 -g -Wall -Wextra -Werror -ffp-contract=off \
  -Ilib/ironfit/src -Ilib/lsm303d/src

.PHONY: hostboard test-hostboard device-size bench-device

$(DEVICE_DIR)/host/%.o: %.c
	@mkdir -p $(@D)
	$(CC) $(HOSTBOARD_CFLAGS) -MMD -c $< -o $@

$(HOSTBOARD): $(HOSTBOARD_OBJS)
	@mkdir -p $(@D)
	$(CC) -o $@ $^ -lm

hostboard: $(HOSTBOARD)

# test-python's host-board tests (host_tools/tests/test_cmd_hostboard.py) drive it: built
# first, so they run (not skip) on a fresh clone and never meet a stale build.
test-python: $(HOSTBOARD)

test-hostboard: $(HOSTBOARD) setup-venv
	$(PYTEST) -q sim/hostboard

-include $(HOSTBOARD_OBJS:.o=.d)

TEST_TARGETS += test-hostboard

# ---- AVR: flash per module, static RAM, cycles -----------------------------
DEVICE_MODULES := ifit_engine ifit_shell ifit_device ifit_dev_out ifit_dev_cmd ifit_dev_cal ifit_dev_calc \
  ifit_dev_stream ifit_dev_motioncal ifit_heading ifit_text
DEVICE_AVR_FLAGS = -mmcu=$(1) -DF_CPU=16000000L -std=c99 -Os -Wall -Wextra -Werror \
  -ffunction-sections -fdata-sections -Ilib/ironfit/src
DEVICE_AVR_OBJS := $(patsubst %,$(DEVICE_DIR)/avr328/%.o,$(DEVICE_MODULES))
DEVICE_BENCH_SRCS := test/test_device/avr/device_bench.c $(sort $(wildcard lib/ironfit/src/*.c)) \
  lib/ironfit/src/ifit_moments_avr.S
DEVICE_BENCH_ELF  := $(DEVICE_DIR)/avr2560/device_bench.elf
DEVICE_BENCH_SIM  := $(DEVICE_DIR)/device_bench_sim

$(DEVICE_DIR)/avr328/%.o: lib/ironfit/src/%.c
	@mkdir -p $(@D)
	$(AVR_CC) $(call DEVICE_AVR_FLAGS,atmega328p) -c $< -o $@

# The whole device with the core, linked as the firmware links (LTO,
# --gc-sections). For the 2560: it does not fit the 328P's 32 KB.
$(DEVICE_BENCH_ELF): $(DEVICE_BENCH_SRCS)
	@mkdir -p $(@D)
	$(AVR_CC) $(call DEVICE_AVR_FLAGS,atmega2560) -flto $^ -Wl,--gc-sections -o $@ -lm

$(DEVICE_BENCH_SIM): test/test_device/avr/device_bench_sim.c
	@mkdir -p $(@D)
	$(CC) -O2 -Wall -Wextra -Werror -o $@ $< -lsimavr

device-size: $(DEVICE_AVR_OBJS) $(DEVICE_BENCH_ELF)
	@echo "flash (text) per device module, avr-gcc -Os for the ATmega328P, before LTO:"
	@$(AVR_SIZE) $(DEVICE_AVR_OBJS) | awk '{ print } NR > 1 { t += $$1 } END { print "total text:", t, "bytes" }'
	@echo "device + core + libm linked with LTO (ATmega2560 build of the bench):"
	@$(AVR_SIZE) $(DEVICE_BENCH_ELF)

bench-device: $(DEVICE_BENCH_ELF) $(DEVICE_BENCH_SIM) device-size
	@echo "cycles and deepest stack per step (simulated ATmega2560, 16 MHz):"
	@$(DEVICE_BENCH_SIM) atmega2560 $(DEVICE_BENCH_ELF)

BENCH_TARGETS += bench-device
