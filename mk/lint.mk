# lint.mk: the static checks. `make lint` runs every step listed in LINT_STEPS (a fragment adds
# its own with `LINT_STEPS += lint-NAME` before this file is included); `make test` runs lint.
# `make format` applies the styles it checks.
#
# lint-python: ruff (lint, and the format check) over host/ and test/, mypy over the package,
# and the layering of the package (test/host/test_layering.py: imports only go down a layer,
# none go round a cycle, and no subcommand module takes another's private helper).

LINT_STEPS += lint-python
TEST_STEPS += lint

.PHONY: lint lint-python format
lint: $(LINT_STEPS)

# The styles that `make lint` checks, applied: clang-format over the C and C++ sources that
# lint-c checks (FW_FORMAT_SRC, firmware.mk), ruff over host/ and test/.
format: deps
	$(Q)clang-format -i $(FW_FORMAT_SRC)
	$(Q)$(VENV)/bin/ruff format --quiet host test

lint-python: deps
	@echo "  RUFF    host test"
	$(Q)$(VENV)/bin/ruff check --quiet host test
	$(Q)$(VENV)/bin/ruff format --check --quiet host test
	@echo "  MYPY    host/omnitrack"
	$(Q)$(PY) -m mypy
	@echo "  LAYERS  host/omnitrack"
	$(Q)$(PY) -m pytest -q -p no:cacheprovider test/host/test_layering.py
