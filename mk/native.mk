# Native build of the portable core and every GoogleTest suite, and the
# core's AVR checks.
#   make native          configure (once) and build everything in build/native
#   make core-lib        build/native/libironfit.so (the Uno's core) and
#                        libironfit_als.so (the Mega's: IFIT_ALS and the
#                        ellipsoid gate) only, for the Python tools
#   make test-native     every native suite under test/ (ctest)
#   make test-avr-core   lib/ironfit/src/*.c with avr-gcc -Werror -Os for the
#                        ATmega328P, linked into a probe calling the whole API
#   make bench-core      cycles and stack of the core on a simulated ATmega328P
#                        (and of the core built with IFIT_ALS)
#   make core-size       flash of the core as the firmware uses it, per module
#                        (CORE_SIZE_ARGS=--functions: per function too)
#
# Several engineers build at once: cmake runs under a lock on build/native.

NATIVE_DIR   := $(BUILD)/native
NATIVE_LOCK  := flock $(BUILD)/.native.lock
NATIVE_CMAKE := $(NATIVE_DIR)/CMakeCache.txt

.PHONY: native core-lib test-native test-avr-core bench-core

$(NATIVE_CMAKE):
	@mkdir -p $(BUILD)
	$(NATIVE_LOCK) cmake -S . -B $(NATIVE_DIR) -DCMAKE_BUILD_TYPE=RelWithDebInfo

native: $(NATIVE_CMAKE)
	$(NATIVE_LOCK) cmake --build $(NATIVE_DIR) -j2

core-lib: $(NATIVE_CMAKE)
	$(NATIVE_LOCK) cmake --build $(NATIVE_DIR) --target ironfit ironfit_als -j2

test-native: native
	ctest --test-dir $(NATIVE_DIR) --output-on-failure

# ---- the core on AVR -------------------------------------------------------
CORE_AVR_DIR   := $(BUILD)/core-avr
CORE_AVR_MCU   := atmega328p
BENCH_CORE_SIM := $(CORE_AVR_DIR)/bench_sim  # the simulated 328P of bench-core and the AVR checks
# Strict C99 here (the core is portable C99); the benchmark and core-size
# below build the core as the firmware does (CORE_FW_FLAGS: gnu11 and the
# size flags AVR_OPT of mk/avr.mk), so their cycles, stack and bytes are the
# firmware's.
CORE_AVR_FLAGS := -mmcu=$(CORE_AVR_MCU) -DF_CPU=16000000L -std=c99 -Os \
  -Wall -Wextra -Werror -ffunction-sections -fdata-sections -Ilib/ironfit/src
CORE_AVR_LINK  := -mmcu=$(CORE_AVR_MCU) -Wl,--gc-sections
CORE_FW_DIR    := $(CORE_AVR_DIR)/fw
CORE_FW_FLAGS  := $(subst -std=c99,-std=gnu11,$(CORE_AVR_FLAGS)) $(AVR_OPT)
CORE_FW_LINK   := $(CORE_AVR_LINK) $(AVR_OPT)
CORE_SRCS      := $(sort $(wildcard lib/ironfit/src/*.c))
CORE_AVR_OBJS  := $(patsubst lib/ironfit/src/%.c,$(CORE_AVR_DIR)/%.o,$(CORE_SRCS))
# The calibration core itself (ironfit.h); the other modules in the folder
# (record, text, shell, engine, ...) are compiled by test-avr-core but not
# linked into the probes.
CORE_MODULES   := ifit_cov ifit_fit ifit_i96 ifit_linalg ifit_moments ifit_quadric ifit_solve ifit_status
# ifit_moments_avr.S: the per-sample update on AVR (ifit_moments_int.h).
CORE_OWN_OBJS  := $(patsubst %,$(CORE_AVR_DIR)/%.o,$(CORE_MODULES)) $(CORE_AVR_DIR)/ifit_moments_avr.S.o
CORE_FW_OBJS   := $(patsubst %,$(CORE_FW_DIR)/%.o,$(CORE_MODULES)) $(CORE_AVR_DIR)/ifit_moments_avr.S.o

$(CORE_AVR_DIR)/%.o: lib/ironfit/src/%.c
	@mkdir -p $(@D)
	$(AVR_CC) $(CORE_AVR_FLAGS) -MMD -c $< -o $@

$(CORE_AVR_DIR)/%.S.o: lib/ironfit/src/%.S
	@mkdir -p $(@D)
	$(AVR_CC) -mmcu=$(CORE_AVR_MCU) -x assembler-with-cpp -c $< -o $@

$(CORE_AVR_DIR)/probe/%.o: bench/core/%.c
	@mkdir -p $(@D)
	$(AVR_CC) $(CORE_AVR_FLAGS) -MMD -c $< -o $@

$(CORE_FW_DIR)/%.o: lib/ironfit/src/%.c
	@mkdir -p $(@D)
	$(AVR_CC) $(CORE_FW_FLAGS) -MMD -c $< -o $@

$(CORE_FW_DIR)/probe/%.o: bench/core/%.c
	@mkdir -p $(@D)
	$(AVR_CC) $(CORE_FW_FLAGS) -MMD -c $< -o $@

$(CORE_AVR_DIR)/api_probe.elf: $(CORE_AVR_DIR)/probe/api_probe.o $(CORE_OWN_OBJS)
	$(AVR_CC) $(CORE_AVR_LINK) -o $@ $^ -lm

# ifit_fit_work against ifit_fit on the simulated 328P, built as the
# firmware builds the core: the same bytes, and no scratch-sized buffer on
# its stack (test/test_fit/avr/work_check.c).
WORK_CHECK_ELF := $(CORE_AVR_DIR)/work_check.elf

$(CORE_FW_DIR)/check/%.o: test/test_fit/avr/%.c
	@mkdir -p $(@D)
	$(AVR_CC) $(CORE_FW_FLAGS) -MMD -c $< -o $@

$(WORK_CHECK_ELF): $(CORE_FW_DIR)/check/work_check.o $(CORE_FW_OBJS)
	$(AVR_CC) $(CORE_FW_LINK) -o $@ $^ -lm

test-avr-core: $(CORE_AVR_DIR)/api_probe.elf $(CORE_AVR_OBJS) $(WORK_CHECK_ELF) $(BENCH_CORE_SIM)
	@echo "every lib/ironfit/src/*.c compiled for the $(CORE_AVR_MCU) (avr-size per object):"
	@$(AVR_SIZE) $(CORE_AVR_OBJS)
	@echo "probe calling every public function of ironfit.h (core + libm + libgcc):"
	@$(AVR_SIZE) $<
	@echo "ifit_fit_work against ifit_fit (simulated $(CORE_AVR_MCU), stack in bytes):"
	@$(BENCH_CORE_SIM) $(WORK_CHECK_ELF) | tee $(CORE_AVR_DIR)/work_check.txt
	@grep -q '^work check: ok$$' $(CORE_AVR_DIR)/work_check.txt

-include $(CORE_AVR_OBJS:.o=.d) $(CORE_AVR_DIR)/probe/api_probe.d $(CORE_FW_DIR)/check/work_check.d

TEST_TARGETS += test-native test-avr-core

# ---- benchmark: cycles and stack on a simulated ATmega328P -----------------
BENCH_CORE_FW  := $(CORE_AVR_DIR)/bench_fw.elf

$(BENCH_CORE_FW): $(CORE_FW_DIR)/probe/bench_fw.o $(CORE_FW_OBJS)
	$(AVR_CC) $(CORE_FW_LINK) -o $@ $^ -lm

$(BENCH_CORE_SIM): bench/core/bench_sim.c
	@mkdir -p $(@D)
	$(CC) -O2 -Wall -Wextra -Werror -o $@ $< -lsimavr

# The same benchmark with the core built with IFIT_ALS (the noise-bias
# correction, not in the firmware yet): what it adds to each solve.
CORE_ALS_DIR  := $(CORE_AVR_DIR)/fw-als
CORE_ALS_OBJS := $(patsubst %,$(CORE_ALS_DIR)/%.o,$(CORE_MODULES)) $(CORE_AVR_DIR)/ifit_moments_avr.S.o
BENCH_ALS_FW  := $(CORE_AVR_DIR)/bench_fw_als.elf

$(CORE_ALS_DIR)/%.o: lib/ironfit/src/%.c
	@mkdir -p $(@D)
	$(AVR_CC) $(CORE_FW_FLAGS) -DIFIT_ALS=1 -MMD -c $< -o $@

$(CORE_ALS_DIR)/probe/%.o: bench/core/%.c
	@mkdir -p $(@D)
	$(AVR_CC) $(CORE_FW_FLAGS) -DIFIT_ALS=1 -MMD -c $< -o $@

$(BENCH_ALS_FW): $(CORE_ALS_DIR)/probe/bench_fw.o $(CORE_ALS_OBJS)
	$(AVR_CC) $(CORE_FW_LINK) -o $@ $^ -lm

bench-core: $(BENCH_CORE_FW) $(BENCH_ALS_FW) $(BENCH_CORE_SIM)
	@$(BENCH_CORE_SIM) $(BENCH_CORE_FW)
	@echo
	@echo "=== the same with the core built with IFIT_ALS (noise-bias correction)"
	@$(BENCH_CORE_SIM) $(BENCH_ALS_FW)

-include $(CORE_FW_DIR)/probe/bench_fw.d $(CORE_FW_OBJS:.o=.d)
-include $(CORE_ALS_DIR)/probe/bench_fw.d $(CORE_ALS_OBJS:.o=.d)

BENCH_TARGETS += bench-core

# ---- flash of the core as the firmware uses it -------------------------------
CORE_SIZE_ELF := $(CORE_FW_DIR)/fw_probe.elf
CORE_SIZE_MAP := $(CORE_FW_DIR)/fw_probe.map

$(CORE_SIZE_ELF): $(CORE_FW_DIR)/probe/fw_probe.o $(CORE_FW_OBJS)
	$(AVR_CC) $(CORE_FW_LINK) -Wl,-Map=$(CORE_SIZE_MAP) -o $@ $^ -lm

.PHONY: core-size
core-size: $(CORE_SIZE_ELF)
	@python3 bench/core/core_size.py $(CORE_SIZE_MAP) $(CORE_SIZE_ARGS)

-include $(CORE_FW_DIR)/probe/fw_probe.d

BENCH_TARGETS += core-size
