# log.mk: the benchmark of `omnitrack log` on a 150 s, 1 kHz bench log (rose-paper), or on
# BENCH_LOG=any.lcmlog.
BENCH_LOG ?= $(BUILD)/bench-hil/run.lcmlog

.PHONY: bench-log
bench-log: deps $(BUILD_TARGETS)
	$(Q)[ -f $(BENCH_LOG) ] || $(MAKE) --no-print-directory bench-hil
	$(Q)$(PY) -m omnitrack.logs.bench $(BENCH_LOG)
