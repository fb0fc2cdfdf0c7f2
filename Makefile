# The two set-up commands of the README: `make demo` and `make test`.
PY      ?= python3
VENV    := .venv
BIN     := $(VENV)/bin
STAMP   := $(VENV)/.installed
export OMP_NUM_THREADS ?= 1

.PHONY: demo test bench results firmware default-model clean

$(STAMP): pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q torch==2.13.0
	$(BIN)/pip install -q -e ".[dev]"
	-$(BIN)/pip install -q -e ".[peers]" || echo "optional peers (pykan, tl2cgen, treelite, emlearn) not installed; their tests and benchmarks skip"
	-$(BIN)/pip install -q -e ".[ouster]" || echo "optional ouster-sdk not installed; its tests skip"
	-$(BIN)/pip install -q -e ".[cluster]" || echo "optional dask[distributed] not installed; the --scheduler tests skip"
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/travkan-codegen demo --out demo-out

test: $(STAMP)
	$(BIN)/python -m pytest -q

bench: $(STAMP)
	taskset -c 0 $(BIN)/python -m pytest tests/bench --benchmark-only -p no:randomly

results: $(STAMP)
	$(BIN)/travkan-codegen report --out RESULTS.md

default-model: $(STAMP)
	BIN=$(BIN) bash train/make_default.sh

firmware: $(STAMP)
	bash scripts/firmware_check.sh

clean:
	rm -rf $(VENV) demo-out build dist *.egg-info
