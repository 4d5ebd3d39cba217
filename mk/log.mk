# log.mk: the benchmark of `omnitrack log` on a 150 s, 1 kHz bench log (rose-paper), or on
# BENCH_LOG=any.lcmlog.
BENCH_LOG ?= $(BUILD)/bench-hil/run.lcmlog

# The package's modules compiled to bytecode beside them (__pycache__, ignored by git), so that
# every command and every campaign run imports them without compiling them again: where
# PYTHONDONTWRITEBYTECODE is set, Python never writes them itself.
PYC_STAMP := $(BUILD)/host/bytecode.stamp
BUILD_TARGETS += $(PYC_STAMP)
$(PYC_STAMP): $(shell git ls-files 'host/omnitrack/*.py' 2>/dev/null) | $(VENV_STAMP)
	@mkdir -p $(@D)
	@echo "  PYC     host/omnitrack"
	$(Q)$(PY) -m compileall -q host/omnitrack > /dev/null && touch $@

# The compiled parts of the log tools (host/native/: the walk of a log's events, the path
# search), loaded by omnitrack.logs.native. No contraction into fused multiply-adds: the
# path search must give numpy's bits.
LOGS_NATIVE_LIB := $(BUILD)/host/libomnitrack_logs.so
BUILD_TARGETS += $(LOGS_NATIVE_LIB)
$(LOGS_NATIVE_LIB): host/native/lcmlog_walk.c host/native/path_search.c host/native/exact_sum.c
	@mkdir -p $(@D)
	@echo "  CC      $@"
	$(Q)$(CC) -std=c11 -O2 -ffp-contract=off -fno-fast-math -Wall -Wextra -Werror -Wshadow -Wconversion \
		-fPIC -shared -o $@ $^ -lm

.PHONY: bench-log
bench-log: deps $(BUILD_TARGETS)
	$(Q)[ -f $(BENCH_LOG) ] || $(MAKE) --no-print-directory bench-hil RESULTS=build
	$(Q)$(BENCH_RESULTS) $(PY) scripts/bench_log.py $(BENCH_LOG)

# The compiled log tools under ASan and UBSan: the tests that hold them to numpy's code (every cut
# and bit flip of a small log, the path search's restarts), with the sanitised library loaded.
LOGS_NATIVE_SAN := $(BUILD)/host/san/libomnitrack_logs.so
$(LOGS_NATIVE_SAN): host/native/lcmlog_walk.c host/native/path_search.c host/native/exact_sum.c
	@mkdir -p $(@D)
	@echo "  CC      $@ (ASan, UBSan)"
	$(Q)$(CC) -std=c11 -O1 -g -ffp-contract=off -fsanitize=address,undefined -fno-sanitize-recover=undefined \
		-fno-omit-frame-pointer -Wall -Wextra -Werror -fPIC -shared -o $@ $^ -lm

.PHONY: test-native-san
test-native-san: deps $(BUILD_TARGETS) $(LOGS_NATIVE_SAN)
	$(Q)LD_PRELOAD="$$($(CC) -print-file-name=libasan.so) $$($(CC) -print-file-name=libubsan.so)" \
		ASAN_OPTIONS=detect_leaks=0 OMNITRACK_LOGS_LIBRARY=$(abspath $(LOGS_NATIVE_SAN)) \
		$(PY) -m pytest -q -p no:xdist -p no:cacheprovider -k compiled test/log/test_lcm_reader.py test/log/test_path_error.py \
		test/log/test_exact_sum.py
