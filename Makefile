# One-command set-up: every target installs what it needs into .venv first.
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed-stamp
ARGS ?=

.PHONY: all run test test-py test-mpy mpy-check images heap soak bench lint clean install

all: test

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q -e '.[dev]'
	touch $(STAMP)

install: $(STAMP)

run: $(STAMP)
	$(PY) -m sim match $(ARGS)

test: test-py test-mpy mpy-check

test-py: $(STAMP)
	$(PY) -m pytest

test-mpy: $(STAMP)
	$(VENV)/bin/micropython tools/mpy_test_runner.py

mpy-check: $(STAMP)
	$(PY) tools/portable_files.py --compile $(VENV)/bin/mpy-cross

# The robot and board images from firmware/manifest.py and basestation/board/manifest.py, into
# build/robot/ and build/board/ (test-py runs the same checks, tests/tools/test_images.py).
images: $(STAMP)
	$(PY) -m tools.images --mpy-cross $(VENV)/bin/mpy-cross --micropython $(VENV)/bin/micropython

# The image heap runs (tools/heap.py): the images built as above, then each under micropython
# -X heapsize=128K, its chip, the air and its peers co-simulated in CPython over a pipe, for
# HEAP_SECONDS simulated seconds; fails if the heap grows or the run does not fit.
HEAP_SECONDS ?= 600
heap: $(STAMP)
	$(PY) -m tools.heap --seconds $(HEAP_SECONDS) --mpy-cross $(VENV)/bin/mpy-cross --micropython $(VENV)/bin/micropython $(ARGS)

# The fault soak (sim/soak.py, docs/sim.md "The fault soak"): the simulated match for SOAK_SECONDS
# simulated seconds under burst loss with robots, the board, the serial port and the planner
# failing in turn; fails if accounting, stale commands, the failsafe, memory or cleanup do not hold.
# Its short version runs in test-py (tests/sim/test_soak.py).
SOAK_SECONDS ?= 80
soak: $(STAMP)
	$(PY) -m sim.soak --seconds $(SOAK_SECONDS) $(ARGS)

bench: $(STAMP)
	$(PY) -m benchmarks $(ARGS)

lint: $(STAMP)
	$(VENV)/bin/ruff check .

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache .ruff_cache .hypothesis
	find . -name __pycache__ -type d -prune -exec rm -rf {} +
