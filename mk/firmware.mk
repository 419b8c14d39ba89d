# The ironfit firmware for the Uno and the Mega, flashing, and its checks.
#   make firmware                               build/avr/{uno,mega}/ironfit.{elf,hex}
#   make firmware-wire                          the same on the Wire adapter (check build):
#                                               build/avr/{uno,mega}/ironfit-wire.{elf,hex}
#   make flash PORT=/dev/ttyACM0 [BOARD=uno|mega]   flash with Debian's avrdude
#   make flash PORT=/dev/ttyACM0 ALS=1          the Uno's ironfit-als image: the
#                                               noise-bias correction, no MotionCal mode
#   make test-firmware                          warnings, HEX, flash command, size budgets,
#                                               platformio.ini, both adapters in the simulator,
#                                               static RAM + deepest stack of a calibration
#   make stack-report                           that RAM figure for every firmware built
#
# The firmware is src/*.cpp plus every portable library under lib/*/src, so
# each module links in as soon as it exists (-flto and --gc-sections drop
# what the sketch does not call). The I2C adapter is chosen in
# include/board_config.h (IFIT_I2C_BACKEND); the other one is built too, so
# both stay working.

FW_NAME    := ironfit
FW_WIRE    := ironfit-wire
FW_BOARDS  := uno mega
FW_SRCS    := $(sort $(wildcard src/*.c src/*.cpp lib/*/src/*.c lib/*/src/*.cpp lib/*/src/*.S))
# IFIT_AFTER_FP_SECTION: the placement after libm (lib/ironfit/src/ifit_pgm.h),
# for LTO builds such as these.
FW_FLAGS   := -Iinclude $(addprefix -I,$(sort $(wildcard lib/*/src))) -DIFIT_AFTER_FP_SECTION=1
FW_HEX      = $(AVR_BUILD)/$(1)/$(FW_NAME).hex

$(foreach b,$(FW_BOARDS),$(eval $(call avr_app,$(FW_NAME),$(b),$(FW_SRCS),$(FW_FLAGS))))
$(foreach b,$(FW_BOARDS),$(eval $(call avr_app,$(FW_WIRE),$(b),$(FW_SRCS),\
  $(FW_FLAGS) -DIFIT_I2C_BACKEND=IFIT_I2C_WIRE)))
# The Uno firmware with the noise-bias correction (ironfit.h: IFIT_ALS, on by
# default for the Mega only) in place of MotionCal mode (ifit_device.h:
# IFIT_MOTIONCAL), which makes room for it: within the Uno's budgets.
$(eval $(call avr_app,$(FW_NAME)-als,uno,$(FW_SRCS),$(FW_FLAGS) -DIFIT_ALS=1 -DIFIT_MOTIONCAL=0))

.PHONY: firmware firmware-wire flash test-firmware stack-report
firmware: $(foreach b,$(FW_BOARDS),$(call FW_HEX,$(b)))
firmware-wire: $(foreach b,$(FW_BOARDS),$(AVR_BUILD)/$(b)/$(FW_WIRE).hex)

# Checked when the goal is `flash` only, so other targets never trip on it.
BOARD ?= uno
ALS ?=
FLASH_HEX = $(if $(filter 1,$(ALS)),$(AVR_BUILD)/uno/$(FW_NAME)-als.hex,$(call FW_HEX,$(BOARD)))
ifneq ($(filter flash,$(MAKECMDGOALS)),)
ifeq ($(strip $(PORT)),)
$(error flash: no serial port given. Usage: make flash PORT=/dev/ttyACM0 [BOARD=uno|mega])
endif
ifeq ($(filter $(BOARD),$(FW_BOARDS)),)
$(error flash: unknown BOARD '$(BOARD)'. Use BOARD=uno or BOARD=mega)
endif
ifeq ($(ALS)$(BOARD),1mega)
$(error flash: ALS=1 is the Uno's image; the Mega firmware has the correction already)
endif
endif

# The bootloaders' settings: Uno (optiboot) -c arduino -p m328p; Mega
# (stk500v2) -c wiring -p m2560 -D (no chip erase first: that bootloader
# erases each page as it writes it; the Arduino IDE passes -D too).
flash: $(FLASH_HEX)
	$(strip $(call avr_flash_cmd,$(BOARD),$<,$(PORT)))

# Checks, with the Uno's budgets (flash <= 28,672 bytes, static RAM <= 1,300
# bytes, static RAM + deepest stack <= 1,900 bytes) read from the ELF and
# measured in the simulator: test/firmware/fwcheck.py and fwstack.py hold
# them. Every image that links is built and checked, even when another does
# not link (an over-budget Uno image fails the link; its checks then fail,
# the rest still run). The runs on the simulated board need the simulator
# (mk/sim.mk); they are skipped when it cannot be built.
test-firmware: setup-venv
	$(if $(SIM_BIN),-$(MAKE) --no-print-directory $(SIM_BIN))
	-$(MAKE) --no-print-directory -k firmware firmware-wire $(AVR_BUILD)/uno/$(FW_NAME)-als.elf
	@status=0; \
	$(PY) test/firmware/fwcheck.py || status=1; \
	$(PYTEST) -q test/firmware || status=1; \
	exit $$status

stack-report: setup-venv
	$(if $(SIM_BIN),-$(MAKE) --no-print-directory $(SIM_BIN))
	-$(MAKE) --no-print-directory -k firmware firmware-wire $(AVR_BUILD)/uno/$(FW_NAME)-als.elf
	$(PY) test/firmware/fwstack.py

TEST_TARGETS += test-firmware
BENCH_TARGETS += stack-report
