# firmware.mk: the fixed-point core (host, sanitizer and Cortex-M builds), its host tools,
# the cmocka unit tests, cppcheck, the posix port and the benchmark. Everything goes under build/.

FW_CORE_DIR   := firmware/core
FW_TOOLS_DIR  := firmware/tools
FW_TEST_DIR   := test/firmware
FW_OUT        := $(BUILD)/firmware
HOST_BIN      := $(BUILD)/host/bin

# The robot whose generated header is compiled in (docs/interfaces.md).
FW_GAINS_DIR    ?= gains
FW_GAINS_HEADER ?= paper_robot_gains.h

FW_CORE_SRC   := $(wildcard $(FW_CORE_DIR)/*.c)
FW_CORE_NAMES := $(notdir $(FW_CORE_SRC:.c=))
FW_TEST_SRC   := $(wildcard $(FW_TEST_DIR)/test_*.c)
FW_TEST_NAMES := $(notdir $(FW_TEST_SRC:.c=))

FW_WARN     := -Wall -Wextra -Werror -Wshadow -Wstrict-prototypes -Wmissing-prototypes -Wundef \
               -Wpointer-arith -Wcast-align -fno-common
FW_CPPFLAGS := -I$(FW_CORE_DIR) -Ifirmware/include -I$(FW_GAINS_DIR) \
               -DOT_GAINS_HEADER='"$(FW_GAINS_HEADER)"'
FW_HOST_CC  ?= gcc
FW_HOST_CFLAGS := -std=c11 -O2 -g $(FW_WARN) -MMD -MP
FW_SAN_CFLAGS  := -std=c11 -O1 -g $(FW_WARN) -MMD -MP -fno-omit-frame-pointer \
                  -fsanitize=address,undefined -fno-sanitize-recover=all
FW_ARM_CC   ?= arm-none-eabi-gcc
FW_ARM_AR   ?= arm-none-eabi-ar
FW_ARM_SIZE ?= arm-none-eabi-size
FW_ARM_CFLAGS := -std=c11 -Os $(FW_WARN) -MMD -MP -mthumb -mfloat-abi=soft -ffreestanding \
                 -ffunction-sections -fdata-sections
FW_CPU_cortex-m4     := -mcpu=cortex-m4
FW_CPU_cortex-m0plus := -mcpu=cortex-m0plus
FW_ARM_TARGETS := cortex-m4 cortex-m0plus

# One static library of the core per build flavour.
FW_LIB_host = $(FW_OUT)/host/libotcore.a
FW_LIB_asan = $(FW_OUT)/asan/libotcore.a
FW_LIB_ARM  = $(foreach t,$(FW_ARM_TARGETS),$(FW_OUT)/$(t)/libotcore.a)

FW_TOOLS      := omnitrack-fw-eval omnitrack-fw-traj omnitrack-fw-odom
FW_TOOL_BINS  := $(addprefix $(HOST_BIN)/,$(FW_TOOLS))
FW_TOOL_COMMON := $(FW_OUT)/host/tools/ot_csv.o
FW_TEST_BINS  := $(addprefix $(FW_OUT)/test/,$(FW_TEST_NAMES))
FW_TEST_SAN_BINS := $(addprefix $(FW_OUT)/test-asan/,$(FW_TEST_NAMES))
FW_BENCH_BIN  := $(FW_OUT)/bench/omnitrack-fw-bench

FW_POSIX_BIN  := $(FW_OUT)/posix/omnitrack-fw

BUILD_TARGETS += $(FW_TOOL_BINS) $(FW_LIB_ARM) $(FW_TEST_BINS) $(FW_TEST_SAN_BINS) $(FW_POSIX_BIN)
TEST_STEPS    += fw-unit fw-unit-asan fw-cppcheck

.PHONY: firmware fw-unit fw-unit-asan fw-cppcheck bench-firmware
firmware: $(FW_TOOL_BINS) $(FW_LIB_ARM) $(FW_POSIX_BIN)

# --- core, three flavours ---------------------------------------------------------------
$(FW_OUT)/host/core/%.o: $(FW_CORE_DIR)/%.c
	@echo "  CC      $@"
	@mkdir -p $(@D)
	$(Q)$(FW_HOST_CC) $(FW_HOST_CFLAGS) $(FW_CPPFLAGS) -c $< -o $@

$(FW_OUT)/asan/core/%.o: $(FW_CORE_DIR)/%.c
	@echo "  CC      $@"
	@mkdir -p $(@D)
	$(Q)$(FW_HOST_CC) $(FW_SAN_CFLAGS) $(FW_CPPFLAGS) -c $< -o $@

$(FW_LIB_host): $(addprefix $(FW_OUT)/host/core/,$(addsuffix .o,$(FW_CORE_NAMES)))
$(FW_LIB_asan): $(addprefix $(FW_OUT)/asan/core/,$(addsuffix .o,$(FW_CORE_NAMES)))
$(FW_LIB_host) $(FW_LIB_asan):
	@echo "  AR      $@"
	$(Q)rm -f $@ && ar rcs $@ $^

define FW_ARM_RULES
$(FW_OUT)/$(1)/core/%.o: $(FW_CORE_DIR)/%.c
	@echo "  ARMCC   $$@"
	@mkdir -p $$(@D)
	$(Q)$(FW_ARM_CC) $(FW_ARM_CFLAGS) $(FW_CPU_$(1)) $(FW_CPPFLAGS) -c $$< -o $$@

$(FW_OUT)/$(1)/libotcore.a: $(addprefix $(FW_OUT)/$(1)/core/,$(addsuffix .o,$(FW_CORE_NAMES)))
	@echo "  ARMAR   $$@"
	$(Q)rm -f $$@ && $(FW_ARM_AR) rcs $$@ $$^
endef
$(foreach t,$(FW_ARM_TARGETS),$(eval $(call FW_ARM_RULES,$(t))))

# --- host tools ---------------------------------------------------------------------------
$(FW_OUT)/host/tools/%.o: $(FW_TOOLS_DIR)/%.c
	@echo "  CC      $@"
	@mkdir -p $(@D)
	$(Q)$(FW_HOST_CC) $(FW_HOST_CFLAGS) $(FW_CPPFLAGS) -I$(FW_TOOLS_DIR) -c $< -o $@

# Keep the tools' objects: as pattern-chain intermediates make would delete them after linking.
.SECONDARY: $(patsubst omnitrack-fw-%,$(FW_OUT)/host/tools/fw_%.o,$(FW_TOOLS)) $(FW_TOOL_COMMON)
$(HOST_BIN)/omnitrack-fw-%: $(FW_OUT)/host/tools/fw_%.o $(FW_TOOL_COMMON) $(FW_LIB_host)
	@echo "  LD      $@"
	@mkdir -p $(@D)
	$(Q)$(FW_HOST_CC) -o $@ $^ -lm

# --- unit tests (cmocka), natively and under ASan + UBSan --------------------------------
# The application loop is built against the HAL's test port; only test_ot_app pulls it in.
FW_TEST_CPPFLAGS := $(FW_CPPFLAGS) -Ifirmware/app -DOT_PORT_TEST
$(FW_OUT)/host/app/ot_app.o: firmware/app/ot_app.c
	@echo "  CC      $@"
	@mkdir -p $(@D)
	$(Q)$(FW_HOST_CC) $(FW_HOST_CFLAGS) $(FW_TEST_CPPFLAGS) -c $< -o $@
$(FW_OUT)/asan/app/ot_app.o: firmware/app/ot_app.c
	@echo "  CC      $@"
	@mkdir -p $(@D)
	$(Q)$(FW_HOST_CC) $(FW_SAN_CFLAGS) $(FW_TEST_CPPFLAGS) -c $< -o $@
$(FW_OUT)/%/libotapp.a: $(FW_OUT)/%/app/ot_app.o
	@echo "  AR      $@"
	$(Q)rm -f $@ && ar rcs $@ $^
.SECONDARY: $(FW_OUT)/host/app/ot_app.o $(FW_OUT)/asan/app/ot_app.o $(FW_OUT)/host/libotapp.a $(FW_OUT)/asan/libotapp.a

$(FW_OUT)/test/%: $(FW_TEST_DIR)/%.c $(FW_OUT)/host/libotapp.a $(FW_LIB_host)
	@echo "  TEST    $@"
	@mkdir -p $(@D)
	$(Q)$(FW_HOST_CC) $(FW_HOST_CFLAGS) $(FW_TEST_CPPFLAGS) -o $@ $< $(FW_OUT)/host/libotapp.a $(FW_LIB_host) -lcmocka -lm

$(FW_OUT)/test-asan/%: $(FW_TEST_DIR)/%.c $(FW_OUT)/asan/libotapp.a $(FW_LIB_asan)
	@echo "  TEST    $@ (asan+ubsan)"
	@mkdir -p $(@D)
	$(Q)$(FW_HOST_CC) $(FW_SAN_CFLAGS) $(FW_TEST_CPPFLAGS) -o $@ $< $(FW_OUT)/asan/libotapp.a $(FW_LIB_asan) -lcmocka -lm

fw-unit: $(FW_TEST_BINS)
	$(Q)for t in $^; do $$t > $$t.log 2>&1 || { cat $$t.log; echo "FAIL $$t"; exit 1; }; done
	@echo "  fw-unit: $(words $^) cmocka suites passed"

fw-unit-asan: $(FW_TEST_SAN_BINS)
	$(Q)for t in $^; do ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1 \
		$$t > $$t.log 2>&1 || { cat $$t.log; echo "FAIL $$t"; exit 1; }; done
	@echo "  fw-unit-asan: $(words $^) cmocka suites passed under ASan+UBSan"

# --- static analysis -------------------------------------------------------------------------
FW_CPPCHECK_SRC = $(FW_CORE_DIR) $(FW_TOOLS_DIR) firmware/app firmware/port $(FW_TEST_DIR)
fw-cppcheck:
	$(Q)cppcheck --quiet --error-exitcode=1 --std=c11 --enable=warning,style,performance,portability \
		--inline-suppr --suppress=missingIncludeSystem $(FW_CPPFLAGS) -Ifirmware/tools -Ifirmware/app \
		-Ifirmware/port/posix \
		-DOT_PORT_POSIX $(FW_CPPCHECK_SRC)
	@echo "  fw-cppcheck: clean"

# --- posix port: the core as a bench process over LCM -------------------------------------
# C code for the messages is generated here at build time, never committed.
FW_LCM_OUT   := $(FW_OUT)/lcm
FW_LCM_MSGS  := $(wildcard hil/msg/*.lcm)
FW_LCM_SRC   := $(patsubst hil/msg/%.lcm,$(FW_LCM_OUT)/omnitrack_%.c,$(FW_LCM_MSGS))
FW_LCM_OBJ   := $(FW_LCM_SRC:.c=.o)
FW_LCM_STAMP := $(FW_LCM_OUT)/.stamp
FW_POSIX_SRC := firmware/app/ot_app.c $(wildcard firmware/port/posix/*.c)
FW_POSIX_OBJ := $(patsubst firmware/%.c,$(FW_OUT)/posix/obj/%.o,$(FW_POSIX_SRC))
FW_POSIX_CPPFLAGS = $(FW_CPPFLAGS) -Ifirmware/app -Ifirmware/port/posix -DOT_PORT_POSIX \
                    -isystem $(FW_LCM_OUT) -isystem $(LCM_PREFIX)/include

$(FW_LCM_STAMP): $(FW_LCM_MSGS) | deps
	@echo "  LCMGEN  $(FW_LCM_OUT)"
	$(Q)rm -rf $(FW_LCM_OUT) && mkdir -p $(FW_LCM_OUT)
	$(Q)$(LCM_GEN) --c --c-cpath $(FW_LCM_OUT) --c-hpath $(FW_LCM_OUT) $(FW_LCM_MSGS)
	$(Q)touch $@
$(FW_LCM_SRC): $(FW_LCM_STAMP)

$(FW_LCM_OUT)/%.o: $(FW_LCM_OUT)/%.c
	@echo "  CC      $@"
	$(Q)$(FW_HOST_CC) -std=c11 -O2 -w $(LCM_CFLAGS) -I$(FW_LCM_OUT) -c $< -o $@

$(FW_OUT)/posix/obj/%.o: firmware/%.c $(FW_LCM_STAMP)
	@echo "  CC      $@"
	@mkdir -p $(@D)
	$(Q)$(FW_HOST_CC) $(FW_HOST_CFLAGS) $(FW_POSIX_CPPFLAGS) -c $< -o $@

$(FW_POSIX_BIN): $(FW_POSIX_OBJ) $(FW_LCM_OBJ) $(FW_LIB_host)
	@echo "  LD      $@"
	$(Q)$(FW_HOST_CC) -o $@ $^ $(LCM_LDFLAGS) -lm

# --- benchmark ---------------------------------------------------------------------------------
$(FW_BENCH_BIN): $(FW_OUT)/host/tools/bench_step.o $(FW_LIB_host)
	@echo "  LD      $@"
	@mkdir -p $(@D)
	$(Q)$(FW_HOST_CC) -o $@ $^ -lm

FW_BENCH_STEPS := 20000
FW_BENCH_PARTS := bench_steps ot_odom_update_u32 ot_traj_eval_q20 ot_control_step_q20
# Instructions per step from callgrind (each part collected on its own, inclusive), and the
# Cortex-M4 footprint of the core.
bench-firmware: $(FW_BENCH_BIN) $(FW_LIB_ARM)
	$(Q)echo "host (x86-64, gcc -O2), callgrind, instructions per control step, mean over $(FW_BENCH_STEPS) steps of the rose:"
	$(Q)for f in $(FW_BENCH_PARTS); do \
		valgrind --tool=callgrind --callgrind-out-file=$(FW_OUT)/bench/callgrind.$$f.out --toggle-collect=$$f \
			$(FW_BENCH_BIN) $(FW_BENCH_STEPS) > /dev/null 2> $(FW_OUT)/bench/callgrind.$$f.log || exit 1; \
		ir=$$(callgrind_annotate $(FW_OUT)/bench/callgrind.$$f.out 2>/dev/null | awk '/PROGRAM TOTALS/ {gsub(",", "", $$1); print $$1}'); \
		printf "  %-22s %6d\n" "$$( [ $$f = bench_steps ] && echo 'whole step' || echo $$f)" $$((ir / $(FW_BENCH_STEPS))); \
	done
	$(Q)$(FW_ARM_SIZE) -t $(FW_OUT)/cortex-m4/libotcore.a | tail -1 | \
		awk '{print "Cortex-M4 (arm-none-eabi-gcc -Os, soft float) core: text " $$1 " B, data " $$2 " B, bss " $$3 " B"}'
	$(Q)$(FW_ARM_SIZE) -t $(FW_OUT)/cortex-m0plus/libotcore.a | tail -1 | \
		awk '{print "Cortex-M0+ (arm-none-eabi-gcc -Os, soft float) core: text " $$1 " B, data " $$2 " B, bss " $$3 " B"}'

-include $(shell find $(FW_OUT) -name '*.d' 2>/dev/null)
