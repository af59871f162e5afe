# The proleg robot firmware (docs/hardware.md, "Firmware"). Needs gcc-avr and avr-libc;
# `make host-test` needs gcc only; `make sim` also libsimavr-dev.
#
#   make                  PL1 firmware for proleg drive: build/proleg-pl1.hex
#   make standalone       the exported controller on the board: build/proleg-standalone.hex
#                         (exports POLICY with `proleg export`, float: AVR's double is 32-bit)
#   make RAW_PADS=1 BUILD=build-raw   F frames carry the pads' raw ADC counts (calibration.h)
#   make flash PORT=/dev/ttyUSB0 [HEX=build/proleg-standalone.hex] [FLASH_BAUD=57600]
#                         avrdude through the Arduino bootloader
#   make size             avr-size of both
#   make host-test        the protocol core's unit tests, built and run on this machine
#   make sim              the simavr harness (build/proleg-simavr), for tests/test_firmware.py
MCU ?= atmega328p
F_CPU ?= 16000000
BUILD ?= build
POLICY ?= ../tests/data/run_before_task_refactor
PROLEG ?= proleg
CONTROLLER ?= $(BUILD)/controller
PORT ?= /dev/ttyUSB0
# the bootloader's speed: 115200 (Uno, Nano with the new bootloader), 57600 (older Nanos)
FLASH_BAUD ?= 115200
HEX ?= $(BUILD)/proleg-pl1.hex

AVR_CC = avr-gcc
WARNINGS = -Wall -Wextra
AVR_CFLAGS = -mmcu=$(MCU) -DF_CPU=$(F_CPU)UL -Os -std=gnu99 $(WARNINGS) -Isrc \
	-ffunction-sections -fdata-sections $(if $(RAW_PADS),-DRAW_PADS)
AVR_LDFLAGS = -mmcu=$(MCU) -Wl,--gc-sections
HOST_CC ?= gcc
HOST_CFLAGS = -std=c99 -O2 -Wall -Wextra -Werror -pedantic -Wconversion -Wshadow -Isrc

CORE = src/pl1.c src/calibration.c
HEADERS = src/pl1.h src/calibration.h

.PHONY: all standalone size flash host-test sim clean
all: $(BUILD)/proleg-pl1.hex
standalone: $(BUILD)/proleg-standalone.hex

$(BUILD):
	mkdir -p $@

$(BUILD)/proleg-pl1.elf: avr/main.c $(CORE) $(HEADERS) | $(BUILD)
	$(AVR_CC) $(AVR_CFLAGS) $(AVR_LDFLAGS) -o $@ avr/main.c $(CORE)

$(CONTROLLER)/proleg_controller.c:
	$(PROLEG) export $(POLICY) --target c --precision float -o $(CONTROLLER)

$(BUILD)/proleg-standalone.elf: avr/main.c $(CORE) $(HEADERS) $(CONTROLLER)/proleg_controller.c | $(BUILD)
	$(AVR_CC) $(AVR_CFLAGS) -DPROLEG_STANDALONE -I$(CONTROLLER) $(AVR_LDFLAGS) -o $@ \
		avr/main.c $(CORE) $(CONTROLLER)/proleg_controller.c -lm

%.hex: %.elf
	avr-objcopy -O ihex -R .eeprom $< $@

size: $(BUILD)/proleg-pl1.elf $(BUILD)/proleg-standalone.elf
	avr-size $^

flash: $(HEX)
	avrdude -c arduino -p m328p -P $(PORT) -b $(FLASH_BAUD) -U flash:w:$(HEX):i

host-test: $(BUILD)/test_pl1
	$(BUILD)/test_pl1

$(BUILD)/test_pl1: test/test_pl1.c $(CORE) $(HEADERS) | $(BUILD)
	$(HOST_CC) $(HOST_CFLAGS) -o $@ test/test_pl1.c $(CORE)

$(BUILD)/pl1-answer: test/pl1_answer.c $(CORE) $(HEADERS) | $(BUILD)
	$(HOST_CC) $(HOST_CFLAGS) -o $@ test/pl1_answer.c $(CORE)

sim: $(BUILD)/proleg-simavr
$(BUILD)/proleg-simavr: sim/proleg_simavr.c | $(BUILD)
	$(HOST_CC) -std=gnu99 -O2 -Wall -Wextra -I/usr/include/simavr -o $@ $< -lsimavr -lutil

clean:
	rm -rf $(BUILD)
