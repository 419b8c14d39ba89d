# The simulated board: the simavr harness build/sim/ironfit-sim, its test
# firmware (build/avr/{uno,mega}/simtest.elf), its tests and speed bench.
#   make sim          the harness
#   make sim-testfw   the test sketches for the Uno and the Mega
#   make test-sim     pytest host_tools/tests/test_simulator*.py (builds both)
#   make bench-sim    simulated seconds per wall second, Uno and Mega
#   make test-e2e     the ironfit firmware on the simulated board through the host
#                     tools (host_tools/tests/test_e2e_*.py) on both boards; E2E_BOARDS=uno

SIM_BUILD   := $(BUILD)/sim
SIM_BIN     := $(SIM_BUILD)/ironfit-sim
SIM_SRCS    := $(wildcard sim/*.c)
SIM_OBJS    := $(patsubst sim/%.c,$(SIM_BUILD)/obj/%.o,$(SIM_SRCS))
SIM_CC      ?= gcc
SIM_CFLAGS  := -std=gnu11 -O2 -g -Wall -Wextra -Werror -MMD -MP
SIM_LDLIBS  := -lsimavr -lutil
SIM_TESTFW  := $(AVR_BUILD)/uno/simtest.elf $(AVR_BUILD)/mega/simtest.elf

.PHONY: sim sim-testfw test-sim bench-sim
sim: $(SIM_BIN)

$(SIM_BUILD)/obj/%.o: sim/%.c
	@mkdir -p $(@D)
	$(SIM_CC) $(SIM_CFLAGS) -c $< -o $@

$(SIM_BIN): $(SIM_OBJS)
	$(SIM_CC) -o $@ $^ $(SIM_LDLIBS)

-include $(SIM_OBJS:.o=.d)

$(eval $(call avr_app,simtest,uno,sim/testfw/simtest.cpp,))
$(eval $(call avr_app,simtest,mega,sim/testfw/simtest.cpp,))
sim-testfw: $(SIM_TESTFW)

test-sim: $(SETUP_STAMP) $(SIM_BIN) $(SIM_TESTFW)
	$(PYTEST) -q host_tools/tests/test_simulator*.py

bench-sim: $(SETUP_STAMP) $(SIM_BIN) $(SIM_TESTFW)
	$(PY) sim/bench/speed.py

TEST_TARGETS  += test-sim
BENCH_TARGETS += bench-sim

# End to end on both boards: the Uno (the tightest flash and RAM) and the
# Mega (its image has the noise-bias correction); E2E_BOARDS=uno runs one
# (about 2 of the 4 minutes).
E2E_BOARDS   ?= uno mega
E2E_FW_DIR   ?= $(AVR_BUILD)
# test_e2e_als.py runs both firmwares (the Mega's has the noise-bias correction)
# and the Uno's ironfit-als image.
E2E_FIRMWARE := $(sort $(foreach b,$(E2E_BOARDS) uno mega,$(E2E_FW_DIR)/$(b)/ironfit.elf)) \
  $(E2E_FW_DIR)/uno/ironfit-als.elf
E2E_COMMA    := ,
E2E_EMPTY    :=
E2E_SPACE    := $(E2E_EMPTY) $(E2E_EMPTY)

.PHONY: test-e2e
test-e2e: $(SETUP_STAMP) $(SIM_BIN) $(E2E_FIRMWARE)
	IRONFIT_E2E_REQUIRE=1 IRONFIT_E2E_FIRMWARE_DIR=$(E2E_FW_DIR) \
	  IRONFIT_E2E_BOARDS=$(subst $(E2E_SPACE),$(E2E_COMMA),$(strip $(E2E_BOARDS))) \
	  $(PYTEST) -q host_tools/tests/test_e2e_*.py

TEST_TARGETS += test-e2e

# The firmware's cycles, RAM and sustained rate on the simulated board, one
# table beside the previous figures (bench/avr/results.json; BENCH_AVR_ARGS=--save
# keeps this run's).
.PHONY: bench-avr
bench-avr: $(SETUP_STAMP) $(SIM_BIN) firmware
	$(PY) bench/avr/firmware_bench.py $(BENCH_AVR_ARGS)
BENCH_TARGETS += bench-avr
