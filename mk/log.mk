# log.mk: the benchmark of `omnitrack log` on a 150 s, 1 kHz bench log (rose-paper), or on
# BENCH_LOG=any.lcmlog.
BENCH_LOG ?= $(BUILD)/bench-hil/run.lcmlog

# The compiled walk of a log's events (host/native/), loaded by omnitrack.logs.native_walk.
LOG_WALK_LIB := $(BUILD)/host/liblcmlog_walk.so
BUILD_TARGETS += $(LOG_WALK_LIB)
$(LOG_WALK_LIB): host/native/lcmlog_walk.c
	@mkdir -p $(@D)
	@echo "  CC      $@"
	$(Q)$(CC) -std=c11 -O2 -Wall -Wextra -Werror -Wshadow -Wconversion -fPIC -shared -o $@ $<

.PHONY: bench-log
bench-log: deps $(BUILD_TARGETS)
	$(Q)[ -f $(BENCH_LOG) ] || $(MAKE) --no-print-directory bench-hil
	$(Q)$(PY) -m omnitrack.logs.bench $(BENCH_LOG)
