# Firmware-style example: classify cells from a TKC1 file with a generated model.
#   make                          build $(BUILD)/classify_cells against ../../generated/travkan_lite.c
#   make run CELLS=cells.bin      build and run (CELLS is relative to this directory, or absolute)
#   make NAME=travkan_spline      the exact-spline artifact instead; MODEL_DIR=... another export
# The flags are the ones the parity guarantees hold for: strict C99 and no FP contraction.
# Never add -ffast-math (it breaks the parity bound and compiles NaN tests away).

NAME       ?= travkan_lite
MODEL_DIR  ?= ../../generated
BUILD      ?= build
CELLS      ?= cells.bin
OPT        ?= -O2
# extra C sources linked in (e.g. a generated feature extractor for a raw-scan source)
EXTRA_SRCS ?=

UNAME    := $(shell echo $(NAME) | tr a-z A-Z)
WARN     := -std=c99 -pedantic -Wall -Wextra -Werror -Wconversion -Wdouble-promotion -Wshadow \
            -Wstrict-prototypes -Wmissing-prototypes -Wvla
FPFLAGS  := -ffp-contract=off
MODEL    := -I$(MODEL_DIR) -DMODEL_NAME=$(NAME) -DMODEL_UNAME=$(UNAME) -DMODEL_HEADER='"$(NAME).h"'
BIN      := $(BUILD)/classify_cells

.PHONY: all run clean

all: $(BIN)

$(BIN): main.c $(MODEL_DIR)/$(NAME).c $(MODEL_DIR)/$(NAME).h $(EXTRA_SRCS)
	@mkdir -p $(BUILD)
	$(CC) $(WARN) $(FPFLAGS) $(OPT) $(MODEL) $(CPPFLAGS) $(CFLAGS) main.c $(MODEL_DIR)/$(NAME).c $(EXTRA_SRCS) -lm -o $@

run: $(BIN)
	$(BIN) $(CELLS)

clean:
	rm -rf $(BUILD)

# Raw scan -> traversability map: the generated feature extractor plus the model.
#   make scan                                 build $(BUILD)/scan_map (FEAT_DIR defaults to MODEL_DIR)
#   make run-scan SCAN=path/000000.bin PGM=map.pgm
FEAT_NAME  ?= travkan
FEAT_DIR   ?= $(MODEL_DIR)
SCAN       ?= ../../../shared/data/semantickitti/sequences/00/velodyne/000000.bin
PGM        ?=
FEAT_UNAME := $(shell echo $(FEAT_NAME) | tr a-z A-Z)
FEAT       := -I$(FEAT_DIR) -DFEAT_NAME=$(FEAT_NAME) -DFEAT_UNAME=$(FEAT_UNAME) -DFEAT_HEADER='"$(FEAT_NAME)_features.h"'
SCAN_BIN   := $(BUILD)/scan_map

.PHONY: scan run-scan

scan: $(SCAN_BIN)

$(SCAN_BIN): scan_map.c $(MODEL_DIR)/$(NAME).c $(MODEL_DIR)/$(NAME).h $(FEAT_DIR)/$(FEAT_NAME)_features.c $(FEAT_DIR)/$(FEAT_NAME)_features.h
	@mkdir -p $(BUILD)
	$(CC) $(WARN) $(FPFLAGS) $(OPT) $(MODEL) $(FEAT) $(CPPFLAGS) $(CFLAGS) scan_map.c $(MODEL_DIR)/$(NAME).c $(FEAT_DIR)/$(FEAT_NAME)_features.c -lm -o $@

run-scan: $(SCAN_BIN)
	$(SCAN_BIN) $(SCAN) $(PGM)
