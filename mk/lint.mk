# lint.mk: the static checks. `make lint` runs every step listed in LINT_STEPS (a fragment adds
# its own with `LINT_STEPS += lint-NAME` before this file is included); `make test` runs lint.
#
# lint-python: ruff (lint, and the format check) over host/ and test/, mypy over the package,
# and the layering of the package (test/host/test_layering.py: imports only go down a layer,
# and none go round a cycle).

LINT_STEPS += lint-python
TEST_STEPS += lint

.PHONY: lint lint-python
lint: $(LINT_STEPS)

lint-python: deps
	@echo "  RUFF    host test"
	$(Q)$(VENV)/bin/ruff check --quiet host test
	$(Q)$(VENV)/bin/ruff format --check --quiet host test
	@echo "  MYPY    host/omnitrack"
	$(Q)$(PY) -m mypy
	@echo "  LAYERS  host/omnitrack"
	$(Q)$(PY) -m pytest -q -p no:cacheprovider test/host/test_layering.py
