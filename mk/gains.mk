# gains.mk: the committed gains header for each robot file, and its golden check.
ROBOTS       := $(wildcard gains/*.toml)
GAIN_HEADERS := $(ROBOTS:.toml=_gains.h)

.PHONY: gains gains-check
# Regenerates every committed header (run after changing a robot file, then commit the result).
gains: deps
	$(Q)for r in $(ROBOTS); do $(PY) -m omnitrack gains build $$r -o $${r%.toml}_gains.h --quiet || exit 1; done

# Fails if a committed header differs by one byte from what its robot file gives.
gains-check: deps
	$(Q)for r in $(ROBOTS); do $(PY) -m omnitrack gains check $$r $${r%.toml}_gains.h || exit 1; done
TEST_STEPS += gains-check
