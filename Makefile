# omnitrack: top-level build. `make demo` runs the main job, `make test` runs every test.
# Each part adds its targets in mk/*.mk; output is quiet unless V=1.

.DEFAULT_GOAL := all
SHELL  := /bin/bash
BUILD  := build
Q      := $(if $(V),,@)

# A bench target runs its command through $(BENCH_RESULTS), which writes what it prints, the
# command and the machine to build/results/<name>.md, or with RESULTS=docs to docs/results/<name>.md.
RESULTS ?= build
BENCH_RESULTS = $(PY) scripts/bench_results.py --results $(RESULTS) \
	--command "make $@ $(filter-out RESULTS=% V=% DEPS_DONE=%,$(MAKEOVERRIDES))" $(patsubst bench-%,%,$@) --

# Filled in by the fragments: things to build, and test steps to run before pytest.
BUILD_TARGETS :=
TEST_STEPS    :=

include mk/deps.mk
include mk/gains.mk
include mk/messages.mk
include mk/firmware.mk
include mk/hil.mk
include mk/log.mk
include mk/strong.mk
include mk/hinf.mk
include mk/fuzz.mk
include mk/flash.mk
include mk/lint.mk

.PHONY: all demo test test-python clean
all: deps $(BUILD_TARGETS)

demo: deps $(BUILD_TARGETS)
	$(Q)scripts/demo.sh

# The build, then the steps before pytest (independent of one another), each TEST_JOBS at a
# time with each target's output kept together; pytest runs last, over the whole of test/,
# against the built artifacts.
TEST_JOBS ?= $(shell nproc)
test: deps
	$(Q)$(MAKE) --no-print-directory DEPS_DONE=1 -j$(TEST_JOBS) --output-sync=target all
	$(Q)$(MAKE) --no-print-directory DEPS_DONE=1 -j$(TEST_JOBS) --output-sync=target $(TEST_STEPS)
	$(Q)$(MAKE) --no-print-directory DEPS_DONE=1 test-python

# Two pytest workers (pytest-xdist), each taking whole files, so that a module's shared runs
# (module-scoped fixtures) are made once; PYTEST_WORKERS=0 runs them in this process.
PYTEST_WORKERS ?= 2
test-python: deps $(BUILD_TARGETS)
	$(Q)$(PY) -m pytest -q $(if $(filter 0,$(PYTEST_WORKERS)),,-n $(PYTEST_WORKERS) --dist loadfile) test/

clean:
	rm -rf $(BUILD)
