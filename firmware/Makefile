# drivable-servo firmware (Debian: apt install gcc-avr avr-libc) and its simavr harness
# (apt install simavr libsimavr-dev).
#   make            both .hex files into build/
#   make prebuilt   refresh the committed .hex files beside this Makefile
#   make harness    build/harness, the simavr test bench
#   make flash MCU=atmega8 PORT=/dev/ttyUSB0 PROGRAMMER=avrisp2   write it with avrdude
MCUS := atmega8 atmega328p
CFLAGS := -Os -std=c99 -Wall -Wextra -Werror -ffunction-sections -fdata-sections
BUILD ?= build
MCU ?= atmega8
PORT ?= /dev/ttyUSB0
PROGRAMMER ?= avrisp2

all: $(foreach m,$(MCUS),$(BUILD)/servo-$(m).hex)

$(BUILD)/servo-%.elf: servo.c | $(BUILD)
	avr-gcc -mmcu=$* $(CFLAGS) -Wl,--gc-sections -o $@ $<

$(BUILD)/servo-%.hex: $(BUILD)/servo-%.elf
	avr-objcopy -O ihex -R .eeprom $< $@

prebuilt: all
	cp $(foreach m,$(MCUS),$(BUILD)/servo-$(m).hex) .

harness: $(BUILD)/harness

$(BUILD)/harness: harness.c | $(BUILD)
	cc -O2 -Wall -Wextra -o $@ $< -lsimavr -lelf -lutil

$(BUILD):
	mkdir -p $(BUILD)

flash: servo-$(MCU).hex
	avrdude -p $(MCU) -c $(PROGRAMMER) -P $(PORT) -U flash:w:$<:i

clean:
	rm -rf $(BUILD)

.PRECIOUS: $(BUILD)/servo-%.elf
.PHONY: all prebuilt harness flash clean
