# Offline AVR build: Debian's avr-gcc and Arduino AVR core 1.8.7, no PlatformIO.
#
# $(eval $(call avr_app,NAME,BOARD,SOURCES,EXTRA_CFLAGS)) defines the target
# build/avr/BOARD/NAME.elf (and .hex) from SOURCES (.c/.cpp/.S) plus the
# Arduino core, Wire and EEPROM.  BOARD is uno or mega.  The Arduino core is
# compiled once per board into build/avr/BOARD/core/libcore.a.

ARDUINO_DIR   ?= /usr/share/arduino/hardware/arduino/avr
AVR_CC        ?= avr-gcc
AVR_CXX       ?= avr-g++
AVR_OBJCOPY   ?= avr-objcopy
AVR_SIZE      ?= avr-size
AVRDUDE       ?= avrdude
AVR_BUILD     := build/avr

# Per-board settings (from the core's boards.txt).
AVR_MCU_uno            := atmega328p
AVR_VARIANT_uno        := standard
AVR_BOARD_DEF_uno      := ARDUINO_AVR_UNO
AVR_DUDE_PART_uno      := m328p
AVR_DUDE_PROG_uno      := arduino
AVR_DUDE_FLAGS_uno     :=
AVR_MCU_mega           := atmega2560
AVR_VARIANT_mega       := mega
AVR_BOARD_DEF_mega     := ARDUINO_AVR_MEGA2560
AVR_DUDE_PART_mega     := m2560
AVR_DUDE_PROG_mega     := wiring
AVR_DUDE_FLAGS_mega    := -D
AVR_DUDE_BAUD          := 115200

AVR_CORE_DIR  := $(ARDUINO_DIR)/cores/arduino
AVR_WIRE_DIR  := $(ARDUINO_DIR)/libraries/Wire/src
AVR_EEPROM_DIR:= $(ARDUINO_DIR)/libraries/EEPROM/src

# -DDECIMAL_DIG: WString.cpp does not build with Debian's gcc 5.4 without it.
# Size flags for our code and the core alike (flash is the Uno's scarcest
# resource): shared prologues/epilogues, call -> rcall relaxation, and four
# that stop -Os from trading bytes for speed (inlining small functions,
# loop transformations, hoisting invariants, free use of the X pointer):
# together 254 bytes off the Uno image. Then four more measured on the LTO
# image: no complete peeling of small loops (copies of their bodies), no
# points-to analysis, no scalar replacement of aggregate arguments, no RTL
# forward propagation: 56 bytes. None changes float semantics (every float
# operation is a library call, made in the source's order).
# bench/size/size_report.py reads this line.
AVR_OPT ?= -mcall-prologues -mrelax -fno-inline-small-functions -mstrict-X \
  -fno-tree-loop-optimize -fno-move-loop-invariants --param max-completely-peeled-insns=0 \
  -fno-tree-pta -fno-ipa-sra -fno-forward-propagate
avr_common_flags = -mmcu=$(AVR_MCU_$(1)) -DF_CPU=16000000L -DARDUINO=10807 \
  -D$(AVR_BOARD_DEF_$(1)) -DARDUINO_ARCH_AVR -Os $(AVR_OPT) -g -ffunction-sections \
  -fdata-sections -flto -I$(AVR_CORE_DIR) -I$(ARDUINO_DIR)/variants/$(AVR_VARIANT_$(1)) \
  -I$(AVR_WIRE_DIR) -I$(AVR_WIRE_DIR)/utility -I$(AVR_EEPROM_DIR)
avr_cflags   = $(call avr_common_flags,$(1)) -std=gnu11
avr_cxxflags = $(call avr_common_flags,$(1)) -std=gnu++11 -fno-exceptions \
  -fno-threadsafe-statics -fpermissive -fno-rtti -DDECIMAL_DIG=__DECIMAL_DIG__
avr_ldflags  = -mmcu=$(AVR_MCU_$(1)) -Os $(AVR_OPT) -flto -fuse-linker-plugin -Wl,--gc-sections

AVR_CORE_SRCS := $(wildcard $(AVR_CORE_DIR)/*.c $(AVR_CORE_DIR)/*.cpp $(AVR_CORE_DIR)/*.S) \
  $(AVR_WIRE_DIR)/Wire.cpp $(AVR_WIRE_DIR)/utility/twi.c

# The Arduino core is third-party code: its own warnings are not ours to fix.
define avr_core_rules
$(AVR_BUILD)/$(1)/core/%.c.o: $(AVR_CORE_DIR)/%.c mk/avr.mk
	@mkdir -p $$(@D)
	$(AVR_CC) $$(call avr_cflags,$(1)) -w -c $$< -o $$@
$(AVR_BUILD)/$(1)/core/%.cpp.o: $(AVR_CORE_DIR)/%.cpp mk/avr.mk
	@mkdir -p $$(@D)
	$(AVR_CXX) $$(call avr_cxxflags,$(1)) -w -c $$< -o $$@
$(AVR_BUILD)/$(1)/core/%.S.o: $(AVR_CORE_DIR)/%.S mk/avr.mk
	@mkdir -p $$(@D)
	$(AVR_CC) $$(call avr_cflags,$(1)) -x assembler-with-cpp -c $$< -o $$@
$(AVR_BUILD)/$(1)/core/Wire.cpp.o: $(AVR_WIRE_DIR)/Wire.cpp mk/avr.mk
	@mkdir -p $$(@D)
	$(AVR_CXX) $$(call avr_cxxflags,$(1)) -w -c $$< -o $$@
$(AVR_BUILD)/$(1)/core/twi.c.o: $(AVR_WIRE_DIR)/utility/twi.c mk/avr.mk
	@mkdir -p $$(@D)
	$(AVR_CC) $$(call avr_cflags,$(1)) -w -c $$< -o $$@
$(AVR_BUILD)/$(1)/core/libcore.a: $(patsubst %,$(AVR_BUILD)/$(1)/core/%.o,$(notdir $(AVR_CORE_SRCS)))
	@rm -f $$@
	avr-gcc-ar rcs $$@ $$^
endef
$(foreach b,uno mega,$(eval $(call avr_core_rules,$(b))))

# Every object depends on this file, so a change of the flags rebuilds it.
# Our own code: warnings on, and errors.
AVR_WARN := -Wall -Wextra -Werror

# avr_app NAME BOARD SOURCES EXTRA_FLAGS
define avr_app
$(AVR_BUILD)/$(2)/$(1)/%.c.o: %.c mk/avr.mk
	@mkdir -p $$(@D)
	$(AVR_CC) $$(call avr_cflags,$(2)) $(AVR_WARN) $(4) -MMD -c $$< -o $$@
$(AVR_BUILD)/$(2)/$(1)/%.cpp.o: %.cpp mk/avr.mk
	@mkdir -p $$(@D)
	$(AVR_CXX) $$(call avr_cxxflags,$(2)) $(AVR_WARN) $(4) -MMD -c $$< -o $$@
$(AVR_BUILD)/$(2)/$(1)/%.S.o: %.S mk/avr.mk
	@mkdir -p $$(@D)
	$(AVR_CC) $$(call avr_cflags,$(2)) $(4) -x assembler-with-cpp -MMD -c $$< -o $$@
$(AVR_BUILD)/$(2)/$(1).elf: $(patsubst %,$(AVR_BUILD)/$(2)/$(1)/%.o,$(3)) $(AVR_BUILD)/$(2)/core/libcore.a
	$(AVR_CC) $$(call avr_ldflags,$(2)) -o $$@ $$(filter %.o,$$^) $(AVR_BUILD)/$(2)/core/libcore.a -lm
	$(AVR_SIZE) $$@
$(AVR_BUILD)/$(2)/$(1).hex: $(AVR_BUILD)/$(2)/$(1).elf
	$(AVR_OBJCOPY) -O ihex -R .eeprom $$< $$@
-include $(patsubst %,$(AVR_BUILD)/$(2)/$(1)/%.d,$(3))
endef

# avrdude command line for a board: $(call avr_flash_cmd,BOARD,HEX,PORT)
avr_flash_cmd = $(strip $(AVRDUDE) -p $(AVR_DUDE_PART_$(1)) -c $(AVR_DUDE_PROG_$(1)) \
  -P $(3) -b $(AVR_DUDE_BAUD) $(AVR_DUDE_FLAGS_$(1))) -U flash:w:$(2):i
