# travkan on a Cortex-M, without CMake: the exported extractor + Lite for a QEMU MPS2 board.
#   make                       build build/an386/travkan.elf (BOARD=an386: Cortex-M4F)
#   make BOARD=an500           Cortex-M7 (an500) or BOARD=an385: Cortex-M3 (no FPU)
#   make boards                all three
#   make run [BOARD=..]        build and run under qemu-system-arm -icount shift=0
#   make SCAN=/path/000000.bin TRAVKAN_DIR=/path/to/export   another scan or export
BOARD       ?= an386
TRAVKAN_DIR ?= ../../../generated
SCAN        ?= ../../../../shared/data/semantickitti/sequences/00/velodyne/000000.bin
BUILD       ?= build/$(BOARD)
CC          := arm-none-eabi-gcc
QEMU        ?= qemu-system-arm

CPU_an386 := -mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16
CPU_an500 := -mcpu=cortex-m7 -mthumb -mfloat-abi=hard -mfpu=fpv5-d16
CPU_an385 := -mcpu=cortex-m3 -mthumb -mfloat-abi=soft
CPU       := $(CPU_$(BOARD))
ifeq ($(CPU),)
$(error BOARD=$(BOARD): choose an386, an500 or an385)
endif
# the flags of the parity guarantees: C99, no FP contraction, never -ffast-math
WARN    := -std=c99 -pedantic -Wall -Wextra -Werror -Wconversion -Wdouble-promotion -Wshadow
CFLAGS  := $(CPU) -O2 -ffp-contract=off -ffunction-sections -fdata-sections -Iboard -I$(TRAVKAN_DIR)
LDFLAGS := $(CPU) -nostartfiles --specs=nosys.specs -Wl,--gc-sections -T board/mps2.ld
SRCS    := src/main.c board/startup.c board/semihost.c board/systick.c \
           $(TRAVKAN_DIR)/travkan_features.c $(TRAVKAN_DIR)/travkan_lite.c
ELF     := $(BUILD)/travkan.elf

.PHONY: all boards run clean
all: $(ELF)

$(ELF): $(SRCS) src/scan.S board/board.h board/mps2.ld $(TRAVKAN_DIR)/travkan_features.h $(TRAVKAN_DIR)/travkan_lite.h $(SCAN)
	@mkdir -p $(BUILD)
	$(CC) $(CFLAGS) $(WARN) -c src/main.c -o $(BUILD)/main.o
	$(CC) $(CFLAGS) -DSCAN_FILE='"$(abspath $(SCAN))"' -c src/scan.S -o $(BUILD)/scan.o
	$(CC) $(CFLAGS) $(WARN) $(LDFLAGS) -Wl,-Map=$(BUILD)/travkan.map $(BUILD)/main.o $(BUILD)/scan.o \
	    $(filter-out src/main.c,$(SRCS)) -lm -o $@

boards:
	$(MAKE) BOARD=an386
	$(MAKE) BOARD=an500
	$(MAKE) BOARD=an385

run: $(ELF)
	$(QEMU) -M mps2-$(BOARD) -nographic -monitor none -serial none \
	    -semihosting-config enable=on,target=native -icount shift=0 -kernel $(ELF)

clean:
	rm -rf build
