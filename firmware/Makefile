# The ANAT firmwares (hub and joint, ATmega16 at 16 MHz) and the simavr harness.
#   make            build/hub.elf, build/joint.elf, build/anat_simavr, sizes in build/
#   make sizes      avr-size of both firmwares
#   make flash-hub PROGRAMMER=usbasp PORT=usb (and flash-joint, fuses): avrdude, ISP
#   make clean
MCU := atmega16
F_CPU := 16000000UL
BUILD ?= build
AVR_CC ?= avr-gcc
AVR_SIZE ?= avr-size
AVR_OBJCOPY ?= avr-objcopy
CC ?= cc
AVR_CFLAGS := -mmcu=$(MCU) -DF_CPU=$(F_CPU) -O2 -std=gnu99 -Wall -Wextra -Werror \
	-ffunction-sections -fdata-sections -Wl,--gc-sections -Icommon
HOST_CFLAGS := -O2 -std=gnu99 -Wall -Wextra -Werror -Wno-unused-parameter \
	-I/usr/include/simavr -Icommon
COMMON := common/proto.c common/proto.h common/board.h common/drive_table.h common/crc_avr.S
PROGRAMMER ?= usbasp
PORT ?= usb

.PHONY: all sizes clean flash-hub flash-joint fuses
all: $(BUILD)/hub.elf $(BUILD)/joint.elf $(BUILD)/anat_simavr $(BUILD)/proto_check $(BUILD)/hub.hex $(BUILD)/joint.hex

$(BUILD):
	mkdir -p $@

$(BUILD)/hub.elf: hub/hub.c hub/hub_isr.S hub/hub_shared.h $(COMMON) | $(BUILD)
	$(AVR_CC) $(AVR_CFLAGS) -Ihub -o $@ hub/hub.c hub/hub_isr.S common/proto.c common/crc_avr.S

$(BUILD)/joint.elf: joint/joint.c joint/joint_isr.S $(COMMON) | $(BUILD)
	$(AVR_CC) $(AVR_CFLAGS) -o $@ joint/joint.c joint/joint_isr.S common/proto.c common/crc_avr.S -lm

$(BUILD)/%.hex: $(BUILD)/%.elf
	$(AVR_OBJCOPY) -O ihex -R .eeprom $< $@

$(BUILD)/anat_simavr: sim/anat_simavr.c $(COMMON) | $(BUILD)
	$(CC) $(HOST_CFLAGS) -o $@ sim/anat_simavr.c common/proto.c -lsimavr -lutil

sizes: $(BUILD)/hub.elf $(BUILD)/joint.elf
	$(AVR_SIZE) -A $^

flash-hub: $(BUILD)/hub.hex
	avrdude -p m16 -c $(PROGRAMMER) -P $(PORT) -U flash:w:$<:i

flash-joint: $(BUILD)/joint.hex
	avrdude -p m16 -c $(PROGRAMMER) -P $(PORT) -U flash:w:$<:i

clean:
	rm -rf $(BUILD)

$(BUILD)/proto_check: sim/proto_check.c $(COMMON) | $(BUILD)
	$(CC) $(HOST_CFLAGS) -o $@ sim/proto_check.c common/proto.c

fuses:
	avrdude -p m16 -c $(PROGRAMMER) -P $(PORT) -U lfuse:w:0xff:m -U hfuse:w:0xc9:m
