# fuzz.mk: libFuzzer harnesses (test/fuzz/) for every decoder that takes outside input: the
# LCM messages of the posix link, lcm-gen's C and C++ decoders of every LCM type behind their
# shape check (fuzz_lcmgen_c, fuzz_lcmgen_cpp), SLCAN and the CAN frames, the protocol layer's
# records (path assembly), and the host tools' CSV reader. Built with clang under ASan and UBSan.
# `make fuzz` runs each for FUZZ_SECONDS (or, given FUZZ_RUNS, for that many executions) on the
# committed seed corpus (test/fuzz/corpus/NAME) and prints its executions and seconds;
# `make test` runs each for FUZZ_SMOKE_RUNS inputs.

FUZZ_CC      ?= clang
FUZZ_CXX     ?= clang++
FUZZ_OUT     := $(BUILD)/fuzz
FUZZ_SECONDS ?= 60
FUZZ_RUNS    ?=
FUZZ_SMOKE_RUNS ?= 20000
FUZZ_NAMES   := fuzz_can fuzz_frames fuzz_proto fuzz_csv fuzz_lcm fuzz_lcmgen_c fuzz_lcmgen_cpp
FUZZ_BINS    := $(addprefix $(FUZZ_OUT)/,$(FUZZ_NAMES))
FUZZ_CFLAGS  := -std=c11 -g -O1 -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all \
                -Wall -Wextra -Werror -Wno-unused-command-line-argument
FUZZ_PORTABLE := $(FW_CORE_SRC) $(FW_APP_SRC)
FUZZ_TESTPORT := test/firmware/ot_test_port.c

FUZZ_SRC_fuzz_can    := $(FUZZ_PORTABLE) $(FW_CAN_SRC) $(FUZZ_TESTPORT)
FUZZ_SRC_fuzz_frames := $(FUZZ_PORTABLE) $(FW_CAN_SRC) $(FUZZ_TESTPORT)
FUZZ_SRC_fuzz_proto  := $(FUZZ_PORTABLE) $(FUZZ_TESTPORT)
FUZZ_SRC_fuzz_csv    := firmware/tools/ot_csv.c $(FW_CORE_SRC)
# the posix board and the LCM link as the posix port declares them, but the link's main
FUZZ_SRC_fuzz_lcm    := $(FUZZ_PORTABLE) $(FW_BOARD_SRC_posix) $(FW_LINK_SRC_lcm) $(LCM_C_SRC)
FUZZ_LIBS_fuzz_lcm    = $(LCM_LDFLAGS)
FUZZ_SRC_fuzz_lcmgen_c := $(LCM_C_SRC)
FUZZ_LIBS_fuzz_lcmgen_c = $(LCM_LDFLAGS)

# Each harness is rebuilt when any source it compiles changes.
.SECONDEXPANSION:
$(FUZZ_OUT)/%: test/fuzz/%.c $$(FUZZ_SRC_$$*) $(LCM_STAMP) $(LCM_CHECK_H) $(CAN_GEN_H) $(FW_OUT)/posix/include/ot_board_config.h | $(PROTOCOL_H)
	@echo "  FUZZCC  $@"
	@mkdir -p $(@D)
	$(Q)$(FUZZ_CC) $(FUZZ_CFLAGS) $(FW_CPPFLAGS) -Ifirmware/tools -I$(FW_TEST_DIR) -I$(FW_OUT)/posix/include \
		$(FW_PORT_INC_posix) $(FW_NEED_INC_lcm-types) \
		-o $@ $< $(FUZZ_SRC_$*) $(FUZZ_LIBS_$*) -lcmocka -lm

# lcm-gen's C++ types are header-only: the harness is all there is to compile.
FUZZ_CXXFLAGS := -std=c++17 -g -O1 -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all \
                 -Wall -Wextra -Werror -Wshadow
$(FUZZ_OUT)/fuzz_lcmgen_cpp: test/fuzz/fuzz_lcmgen_cpp.cpp $(LCM_STAMP) $(LCM_CHECK_H) | $(PROTOCOL_H)
	@echo "  FUZZCXX $@"
	@mkdir -p $(@D)
	$(Q)$(FUZZ_CXX) $(FUZZ_CXXFLAGS) -I$(GEN)/include -isystem $(LCM_OUT)/cpp -isystem $(LCM_PREFIX)/include \
		-o $@ $<

.PHONY: fuzz fuzz-smoke
# Each harness on its seed corpus, briefly: a crash or a sanitizer report fails make test. New
# inputs go to build/fuzz/smoke/NAME (libFuzzer writes into its first corpus folder).
fuzz-smoke: $(FUZZ_BINS)
	$(Q)for f in $(FUZZ_NAMES); do \
		rm -rf $(FUZZ_OUT)/smoke/$$f && mkdir -p $(FUZZ_OUT)/smoke/$$f; \
		$(FUZZ_OUT)/$$f -runs=$(FUZZ_SMOKE_RUNS) -seed=1 -artifact_prefix=$(FUZZ_OUT)/$$f- \
			$(FUZZ_OUT)/smoke/$$f test/fuzz/corpus/$$f > $(FUZZ_OUT)/$$f.smoke.log 2>&1 \
			|| { tail -30 $(FUZZ_OUT)/$$f.smoke.log; echo "FAIL $$f"; exit 1; }; \
	done
	@echo "  fuzz-smoke: $(words $(FUZZ_NAMES)) harnesses, $(FUZZ_SMOKE_RUNS) inputs each, no finding"

# The long runs: new inputs go to build/fuzz/corpus/NAME, the committed corpus stays as it is.
FUZZ_LIMIT = $(if $(FUZZ_RUNS),-runs=$(FUZZ_RUNS),-max_total_time=$(FUZZ_SECONDS))
fuzz: $(FUZZ_BINS)
	$(Q)for f in $(FUZZ_NAMES); do \
		mkdir -p $(FUZZ_OUT)/corpus/$$f; \
		t0=$$(date +%s); \
		$(FUZZ_OUT)/$$f $(FUZZ_LIMIT) -print_final_stats=1 -artifact_prefix=$(FUZZ_OUT)/$$f- \
			$(FUZZ_OUT)/corpus/$$f \
			test/fuzz/corpus/$$f > $(FUZZ_OUT)/$$f.log 2>&1 || { tail -40 $(FUZZ_OUT)/$$f.log; echo "FAIL $$f"; exit 1; }; \
		printf "  %-16s %12s executions in %s s, no finding\n" $$f \
			$$(awk '/stat::number_of_executed_units/ {print $$2}' $(FUZZ_OUT)/$$f.log) $$(( $$(date +%s) - t0 )); \
	done

TEST_STEPS += fuzz-smoke
