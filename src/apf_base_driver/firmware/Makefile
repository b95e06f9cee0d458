# Firmware for the four-stepper base: `make` builds both boards, prints flash/RAM use and fails
# when a build does not fit its chip. `make sim` builds the simavr runner (host program).
#   make                      uno + mega2560 into build/<board>/apf_firmware.{elf,hex}
#   make uno EXTRA_CFLAGS='-DMAX_STEP_ACCEL=40000'
#   make mega2560 PINMAP=RAMPS_14
SHELL := /bin/bash
.SHELLFLAGS := -eo pipefail -c

BUILD ?= build
PINMAP ?= CNC_SHIELD_V3
EXTRA_CFLAGS ?=
CC_AVR ?= avr-gcc
OBJCOPY ?= avr-objcopy
SIZE ?= avr-size
HOSTCC ?= cc

SRCS := main.c protocol.c controller.c stepper.c uart.c
HDRS := $(wildcard *.h)
CFLAGS := -std=gnu11 -Os -Wall -Wextra -Werror -Wno-unused-parameter -ffunction-sections \
  -fdata-sections -DF_CPU=16000000UL -DPINMAP_$(PINMAP)=1 $(EXTRA_CFLAGS)
LDFLAGS := -Wl,--gc-sections

# flash available to the application [bytes] (chip flash minus the Arduino bootloader),
# RAM [bytes] and the part of it kept free for the stack.
uno_MCU := atmega328p
uno_FLASH := 32256
uno_RAM := 2048
mega2560_MCU := atmega2560
mega2560_FLASH := 253952
mega2560_RAM := 8192
STACK_RESERVE := 384

BOARDS := uno mega2560
.PHONY: all $(BOARDS) sim clean
all: $(BOARDS)

define board_rules
$(1): $(BUILD)/$(1)/apf_firmware.hex
$(BUILD)/$(1)/apf_firmware.elf: $(SRCS) $(HDRS) Makefile
	@mkdir -p $$(@D)
	$(CC_AVR) -mmcu=$($(1)_MCU) $(CFLAGS) $(LDFLAGS) -o $$@ $(SRCS)
$(BUILD)/$(1)/apf_firmware.hex: $(BUILD)/$(1)/apf_firmware.elf
	$(OBJCOPY) -O ihex -R .eeprom $$< $$@
	@read -r text data bss <<< "$$$$($(SIZE) -B $$< | awk 'NR==2 {print $$$$1, $$$$2, $$$$3}')"; \
	flash=$$$$((text + data)); ram=$$$$((data + bss)); \
	printf '%-9s %-11s flash %6d / %6d bytes (%4.1f %%)   RAM %5d / %5d bytes (%4.1f %%)\n' \
	  $(1) $($(1)_MCU) $$$$flash $($(1)_FLASH) $$$$(awk "BEGIN {print 100*$$$$flash/$($(1)_FLASH)}") \
	  $$$$ram $($(1)_RAM) $$$$(awk "BEGIN {print 100*$$$$ram/$($(1)_RAM)}"); \
	if [ $$$$flash -gt $($(1)_FLASH) ]; then echo "error: $(1): flash over the limit" >&2; rm -f $$@; exit 1; fi; \
	if [ $$$$((ram + $(STACK_RESERVE))) -gt $($(1)_RAM) ]; then \
	  echo "error: $(1): RAM use leaves less than $(STACK_RESERVE) bytes of stack" >&2; rm -f $$@; exit 1; fi
endef
$(foreach b,$(BOARDS),$(eval $(call board_rules,$(b))))

# simavr runner: the firmware's UART on a pseudo-terminal, pin and interrupt statistics.
sim: $(BUILD)/sim/apf_simavr
$(BUILD)/sim/apf_simavr: sim/apf_simavr.c config.h Makefile
	@mkdir -p $(@D)
	$(HOSTCC) -std=gnu11 -O2 -Wall -Wextra -Wno-unused-parameter -o $@ $< \
	  $$(pkg-config --cflags simavr 2>/dev/null || echo -I/usr/include/simavr) \
	  $$(pkg-config --libs simavr 2>/dev/null || echo -lsimavr) -lutil -lm

clean:
	rm -rf $(BUILD)
