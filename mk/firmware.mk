# firmware.mk: the firmware in every flavour (host, ASan+UBSan, Cortex-M), its host tools, the
# cmocka unit tests, cppcheck, the image of every port (one board and one link, as their folders
# declare them) and the benchmark. Everything goes under build/.

FW_OUT        := $(BUILD)/firmware
HOST_BIN      := $(BUILD)/host/bin
FW_TEST_DIR   := test/firmware

# The robot whose generated header is compiled in (docs/interfaces.md).
FW_GAINS_DIR    ?= gains
FW_GAINS_HEADER ?= paper_robot_gains.h

# The portable parts: core (no I/O), application, protocol and the boards' shared PWM mapping.
FW_CORE_SRC  := $(wildcard firmware/core/*.c)
FW_APP_SRC   := $(wildcard firmware/app/*.c firmware/proto/*.c firmware/boards/common/*.c)
FW_CAN_SRC   := $(wildcard firmware/can/*.c) $(CAN_GEN_C)
FW_TOOLS_SRC := $(wildcard firmware/tools/*.c)
FW_TEST_SRC  := $(wildcard $(FW_TEST_DIR)/test_*.c)
FW_TEST_NAMES := $(notdir $(FW_TEST_SRC:.c=))
FW_TESTPORT_SRC := $(FW_TEST_DIR)/ot_test_port.c

FW_WARN     := -Wall -Wextra -Werror -Wshadow -Wstrict-prototypes -Wmissing-prototypes -Wundef \
               -Wpointer-arith -Wcast-align -fno-common
FW_INCLUDES := -Ifirmware/core -Ifirmware/include -Ifirmware/app -Ifirmware/proto \
               -Ifirmware/boards/common -Ifirmware/can -I$(GEN)/include -I$(GEN)/can -I$(FW_GAINS_DIR)
FW_CPPFLAGS := $(FW_INCLUDES) -DOT_GAINS_HEADER='"$(FW_GAINS_HEADER)"'
FW_HOST_CC  ?= gcc
FW_CFLAGS_host := -std=c11 -O2 -g $(FW_WARN) -MMD -MP
FW_CFLAGS_asan := -std=c11 -O1 -g $(FW_WARN) -MMD -MP -fno-omit-frame-pointer \
                  -fsanitize=address,undefined -fno-sanitize-recover=all
FW_ARM_CC   ?= arm-none-eabi-gcc
FW_ARM_AR   ?= arm-none-eabi-ar
FW_ARM_SIZE ?= arm-none-eabi-size
FW_ARM_CFLAGS := -std=c11 -Os $(FW_WARN) -MMD -MP -mthumb -mfloat-abi=soft -ffreestanding \
                 -ffunction-sections -fdata-sections
FW_CPU_cortex-m4     := -mcpu=cortex-m4
FW_CPU_cortex-m0plus := -mcpu=cortex-m0plus
FW_ARM_TARGETS := cortex-m4 cortex-m0plus

obj_of = $(patsubst %.c,$(FW_OUT)/$(1)/obj/%.o,$(2))

# --- one template for the host and sanitizer flavours: core, app and test-port libraries ----
define FW_HOST_RULES
$(FW_OUT)/$(1)/obj/%.o: %.c | $(PROTOCOL_H) $(CAN_GEN_H)
	@echo "  CC      $$@"
	@mkdir -p $$(@D)
	$(Q)$(FW_HOST_CC) $(FW_CFLAGS_$(1)) $(FW_CPPFLAGS) -c $$< -o $$@

$(FW_OUT)/$(1)/libotcore.a: $(call obj_of,$(1),$(FW_CORE_SRC))
$(FW_OUT)/$(1)/libotapp.a: $(call obj_of,$(1),$(FW_APP_SRC))
$(FW_OUT)/$(1)/libotcan.a: $(call obj_of,$(1),$(FW_CAN_SRC))
$(FW_OUT)/$(1)/libottestport.a: $(call obj_of,$(1),$(FW_TESTPORT_SRC))
$(FW_OUT)/$(1)/libotcore.a $(FW_OUT)/$(1)/libotapp.a $(FW_OUT)/$(1)/libotcan.a $(FW_OUT)/$(1)/libottestport.a:
	@echo "  AR      $$@"
	$(Q)rm -f $$@ && ar rcs $$@ $$^

# The unit tests link the real libraries; only test_ot_app and test_ot_loop pull in the test port.
# test_ot_lcm_check includes the generated shape check of the LCM messages.
$(FW_OUT)/test-$(1)/%: $(FW_TEST_DIR)/%.c $(FW_OUT)/$(1)/libottestport.a $(FW_OUT)/$(1)/libotcan.a $(FW_OUT)/$(1)/libotapp.a $(FW_OUT)/$(1)/libotcore.a | $(LCM_CHECK_H)
	@echo "  TEST    $$@"
	@mkdir -p $$(@D)
	$(Q)$(FW_HOST_CC) $(FW_CFLAGS_$(1)) $(FW_CPPFLAGS) -I$(FW_TEST_DIR) -o $$@ $$< \
		$(FW_OUT)/$(1)/libottestport.a $(FW_OUT)/$(1)/libotcan.a $(FW_OUT)/$(1)/libotapp.a $(FW_OUT)/$(1)/libotcore.a -lcmocka -lm
endef
$(foreach f,host asan,$(eval $(call FW_HOST_RULES,$(f))))

define FW_ARM_RULES
$(FW_OUT)/$(1)/obj/%.o: %.c | $(PROTOCOL_H) $(CAN_GEN_H)
	@echo "  ARMCC   $$@"
	@mkdir -p $$(@D)
	$(Q)$(FW_ARM_CC) $(FW_ARM_CFLAGS) $(FW_CPU_$(1)) $(FW_CPPFLAGS) -c $$< -o $$@

$(FW_OUT)/$(1)/libotcore.a: $(call obj_of,$(1),$(FW_CORE_SRC))
$(FW_OUT)/$(1)/libotapp.a: $(call obj_of,$(1),$(FW_APP_SRC))
$(FW_OUT)/$(1)/libotcan.a: $(call obj_of,$(1),$(FW_CAN_SRC))
$(FW_OUT)/$(1)/libotcore.a $(FW_OUT)/$(1)/libotapp.a $(FW_OUT)/$(1)/libotcan.a:
	@echo "  ARMAR   $$@"
	$(Q)rm -f $$@ && $(FW_ARM_AR) rcs $$@ $$^
endef
$(foreach t,$(FW_ARM_TARGETS),$(eval $(call FW_ARM_RULES,$(t))))

FW_LIB_host   := $(FW_OUT)/host/libotcore.a
FW_LIB_ARM    := $(foreach t,$(FW_ARM_TARGETS),$(FW_OUT)/$(t)/libotcore.a $(FW_OUT)/$(t)/libotapp.a $(FW_OUT)/$(t)/libotcan.a)
FW_TEST_BINS  := $(addprefix $(FW_OUT)/test-host/,$(FW_TEST_NAMES))
FW_TEST_SAN_BINS := $(addprefix $(FW_OUT)/test-asan/,$(FW_TEST_NAMES))

# --- host tools ---------------------------------------------------------------------------
FW_TOOLS       := omnitrack-fw-eval omnitrack-fw-traj omnitrack-fw-odom
FW_TOOL_BINS   := $(addprefix $(HOST_BIN)/,$(FW_TOOLS))
FW_TOOL_COMMON := $(FW_OUT)/host/obj/firmware/tools/ot_csv.o
# Keep the tools' objects: as pattern-chain intermediates make would delete them after linking.
.SECONDARY: $(call obj_of,host,$(FW_TOOLS_SRC) $(FW_CORE_SRC) $(FW_APP_SRC) $(FW_CAN_SRC) $(FW_TESTPORT_SRC)) \
            $(call obj_of,asan,$(FW_CORE_SRC) $(FW_APP_SRC) $(FW_CAN_SRC) $(FW_TESTPORT_SRC))
$(HOST_BIN)/omnitrack-fw-%: $(FW_OUT)/host/obj/firmware/tools/fw_%.o $(FW_TOOL_COMMON) $(FW_LIB_host)
	@echo "  LD      $@"
	@mkdir -p $(@D)
	$(Q)$(FW_HOST_CC) -o $@ $^ -lm

# The DBC's messages by name over the generated codec, for the test that compares it with cantools.
CAN_TABLE_C  := $(GEN)/can-table/ot_can_table.c
CAN_PACK_BIN := $(HOST_BIN)/omnitrack-can-pack
$(CAN_TABLE_C): $(CAN_DBC) scripts/gen_can_table.py scripts/genio.py | deps
	@echo "  GEN     $@"
	$(Q)$(PY) scripts/gen_can_table.py $(CAN_DBC) $@
$(CAN_PACK_BIN): firmware/tools/can_pack.c $(CAN_TABLE_C) $(FW_OUT)/host/libotcan.a
	@echo "  LD      $@"
	@mkdir -p $(@D)
	$(Q)$(FW_HOST_CC) $(FW_CFLAGS_host) $(FW_CPPFLAGS) -Ifirmware/tools -o $@ firmware/tools/can_pack.c \
		$(CAN_TABLE_C) $(FW_OUT)/host/libotcan.a

# --- the ports: one board and one link each, declared in their folders ------------------------
# scripts/gen_ports.py reads firmware/boards/*/board.toml and firmware/links/*/link.toml and
# writes $(FW_PORTS_MK): FW_PORTS, the image folders under build/firmware/, and for each folder
# the sources, include folders, CPU and linker flags, linker script and needs that FW_PORT_RULES
# reads (firmware/README.md, "Ports"); ports.json beside it tells the bench the same. posix +
# lcm is build/firmware/posix/, posix + can build/firmware/posix-can/, stm32f405 + stm32-can
# build/firmware/stm32f405/; each image's board description sits beside it as board.json,
# where the bench reads the PWM period. A change of a declaration, or a folder added or
# removed, writes the fragment again; make then reads it again.
FW_PORTS_MK   := $(BUILD)/mk/ports.mk
FW_PORTS_JSON := $(BUILD)/mk/ports.json
FW_PORTS_DECL := $(wildcard firmware/boards/*/board.toml firmware/links/*/link.toml)
# stdlib only: it runs before `make deps` has made the .venv
FW_PORTS_PY    = $(if $(wildcard $(PY)),$(PY),python3)
$(FW_PORTS_MK) $(FW_PORTS_JSON) &: $(FW_PORTS_DECL) firmware/boards firmware/links scripts/gen_ports.py scripts/genio.py
	@echo "  GEN     $(FW_PORTS_MK)"
	$(Q)$(FW_PORTS_PY) scripts/gen_ports.py firmware --mk $(FW_PORTS_MK) --json $(FW_PORTS_JSON)
ifneq ($(MAKECMDGOALS),clean)
include $(FW_PORTS_MK)
endif

FW_LCM_OBJ := $(patsubst %.lcm,$(FW_OUT)/lcm/omnitrack_%.o,$(notdir $(LCM_MSGS)))
$(FW_OUT)/lcm/%.o: $(LCM_STAMP)
	@echo "  CC      $@"
	@mkdir -p $(@D)
	$(Q)$(FW_HOST_CC) -std=c11 -O2 -w $(LCM_CFLAGS) -I$(LCM_OUT)/c -c $(LCM_OUT)/c/$*.c -o $@

# What a board's toolchain compiles and links with. A host port links the host build's
# libraries; an ARM image compiles the portable parts in, with its board's CPU flags.
FW_TC_SAY_CC_host  := CC
FW_TC_SAY_LD_host  := LD
FW_TC_CC_host       = $(FW_HOST_CC)
FW_TC_CFLAGS_host   = $(FW_CFLAGS_host)
FW_TC_LDFLAGS_host :=
FW_TC_SRC_host     :=
FW_TC_LIBS_host     = $(FW_OUT)/host/libotapp.a
FW_TC_LIBS_END_host = $(FW_LIB_host)
FW_TC_LDLIBS_host  := -lm
FW_TC_SAY_CC_arm   := ARMCC
FW_TC_SAY_LD_arm   := ARMLD
FW_TC_CC_arm        = $(FW_ARM_CC)
FW_TC_CFLAGS_arm    = $(FW_ARM_CFLAGS)
FW_TC_LDFLAGS_arm   = $(FW_ARM_CFLAGS)
FW_TC_SRC_arm       = $(FW_CORE_SRC) $(FW_APP_SRC)
# What a link's needs (link.toml) bring, on each toolchain: sources compiled into the port,
# objects and archives linked after the port's own, include folders, prerequisites.
FW_NEED_SRC_arm_can-codec    = $(FW_CAN_SRC)
FW_NEED_LIB_host_can-codec   = $(FW_OUT)/host/libotcan.a
FW_NEED_OBJ_host_lcm-types   = $(FW_LCM_OBJ)
FW_NEED_LDLIBS_lcm-types     = $(LCM_LDFLAGS)
FW_NEED_INC_lcm-types        = -isystem $(LCM_OUT)/c -isystem $(LCM_PREFIX)/include
FW_NEED_DEPS_lcm-types       = $(LCM_STAMP) $(LCM_CHECK_H)

fw_tc    = $(FW_PORT_TOOLCHAIN_$(1))
fw_needs = $(foreach n,$(FW_PORT_NEEDS_$(1)),$($(2)_$(n)))
fw_port_src  = $(FW_TC_SRC_$(fw_tc)) $(call fw_needs,$(1),FW_NEED_SRC_$(fw_tc)) $(FW_PORT_SRC_$(1))
fw_port_obj  = $(call fw_needs,$(1),FW_NEED_OBJ_$(fw_tc))
fw_port_libs = $(FW_TC_LIBS_$(fw_tc)) $(fw_port_obj) $(call fw_needs,$(1),FW_NEED_LIB_$(fw_tc)) \
               $(FW_TC_LIBS_END_$(fw_tc))

# FW_PORT_RULES(folder): the image (or, for a link without a main, the library) of one port in
# build/firmware/<folder>/, its objects under obj/, its board's constants under include/.
define FW_PORT_RULES
$(FW_OUT)/$(1)/include/ot_board_config.h $(FW_OUT)/$(1)/board.json &: $(FW_PORT_BOARD_TOML_$(1)) $(FW_PORT_PWM_OF_$(1)) scripts/gen_board.py scripts/gen_ports.py scripts/genio.py | deps
	@echo "  GEN     $(FW_OUT)/$(1)/board.json"
	$(Q)$(PY) scripts/gen_board.py $(FW_PORT_BOARD_TOML_$(1))$(if $(FW_PORT_PWM_OF_$(1)), --pwm-of $(FW_PORT_PWM_OF_$(1))) \
		--c $(FW_OUT)/$(1)/include/ot_board_config.h --json $(FW_OUT)/$(1)/board.json

$(FW_OUT)/$(1)/obj/%.o: %.c $(CAN_GEN_H) $(FW_OUT)/$(1)/include/ot_board_config.h $(FW_PORT_DECL_$(1)) $(call fw_needs,$(1),FW_NEED_DEPS) | $(PROTOCOL_H)
	@printf "  %-8s%s\n" $(FW_TC_SAY_CC_$(call fw_tc,$(1))) $$@
	@mkdir -p $$(@D)
	$(Q)$(FW_TC_CC_$(call fw_tc,$(1))) $(FW_TC_CFLAGS_$(call fw_tc,$(1))) $(FW_PORT_CPU_$(1)) $(FW_PORT_CFLAGS_$(1)) \
		$(FW_CPPFLAGS) -I$(FW_OUT)/$(1)/include $(FW_PORT_INC_$(1)) $$(call fw_needs,$(1),FW_NEED_INC) -c $$< -o $$@

FW_PORT_OBJS_$(1) := $(call obj_of,$(1),$(call fw_port_src,$(1)))
ifeq ($(suffix $(FW_PORT_OUTPUT_$(1))),.a)
$(FW_OUT)/$(1)/$(FW_PORT_OUTPUT_$(1)): $$(FW_PORT_OBJS_$(1)) $(call fw_port_obj,$(1))
	@echo "  AR      $$@"
	$(Q)rm -f $$@ && ar rcs $$@ $$^
else
$(FW_OUT)/$(1)/$(FW_PORT_OUTPUT_$(1)): $$(FW_PORT_OBJS_$(1)) $(call fw_port_libs,$(1)) $(FW_PORT_LINKER_$(1)) | $(FW_OUT)/$(1)/board.json
	@printf "  %-8s%s\n" $(FW_TC_SAY_LD_$(call fw_tc,$(1))) $$@
	$(Q)$(FW_TC_CC_$(call fw_tc,$(1))) $(FW_TC_LDFLAGS_$(call fw_tc,$(1))) $(FW_PORT_LDFLAGS_$(1)) -o $$@ \
		$$(FW_PORT_OBJS_$(1)) $(call fw_port_libs,$(1)) $$(call fw_needs,$(1),FW_NEED_LDLIBS) $(FW_PORT_LDLIBS_$(1)) \
		$(FW_TC_LDLIBS_$(call fw_tc,$(1)))
endif
FW_PORT_FILES += $(FW_OUT)/$(1)/$(FW_PORT_OUTPUT_$(1)) $(FW_OUT)/$(1)/board.json \
                 $(if $(filter .elf,$(suffix $(FW_PORT_OUTPUT_$(1)))),$(FW_OUT)/$(1)/omnitrack-fw.bin $(FW_OUT)/$(1)/omnitrack-fw.hex)
endef
FW_PORT_FILES :=
$(foreach p,$(FW_PORTS),$(eval $(call FW_PORT_RULES,$(p))))

# An ARM image's flashable forms.
$(FW_OUT)/%/omnitrack-fw.bin: $(FW_OUT)/%/omnitrack-fw.elf
	@echo "  BIN     $@"
	$(Q)arm-none-eabi-objcopy -O binary $< $@
$(FW_OUT)/%/omnitrack-fw.hex: $(FW_OUT)/%/omnitrack-fw.elf
	@echo "  HEX     $@"
	$(Q)arm-none-eabi-objcopy -O ihex $< $@

FW_POSIX_BIN     := $(FW_OUT)/posix/omnitrack-fw
FW_POSIX_CAN_BIN := $(FW_OUT)/posix-can/omnitrack-fw

BUILD_TARGETS += $(FW_PORT_FILES)
firmware: $(FW_PORT_FILES)

# `make size`: each board with a [size] table, its own image against its budgets.
.PHONY: size
size: $(foreach b,$(FW_SIZE_BOARDS),$(FW_BOARD_IMAGE_$(b)))
	$(Q)$(foreach b,$(FW_SIZE_BOARDS),$(PY) $(FW_BOARD_SIZE_SCRIPT_$(b)) $(FW_OUT)/$(b)/omnitrack-fw.elf \
		--obj $(FW_OUT)/$(b)/obj --flash-budget $(FW_BOARD_BUDGET_FLASH_$(b)) \
		--ram-budget $(FW_BOARD_BUDGET_RAM_$(b)) --stack-budget $(FW_BOARD_BUDGET_STACK_$(b)) &&) true

BUILD_TARGETS += $(FW_TOOL_BINS) $(CAN_PACK_BIN) $(FW_LIB_ARM) $(FW_TEST_BINS) $(FW_TEST_SAN_BINS)
TEST_STEPS    += fw-unit fw-unit-asan fw-cppcheck

.PHONY: firmware fw-unit fw-unit-asan fw-cppcheck bench-firmware
firmware: $(FW_TOOL_BINS) $(FW_LIB_ARM)

# --- unit tests (cmocka), natively and under ASan + UBSan --------------------------------
fw-unit: $(FW_TEST_BINS)
	$(Q)for t in $^; do $$t > $$t.log 2>&1 || { cat $$t.log; echo "FAIL $$t"; exit 1; }; done
	@echo "  fw-unit: $(words $^) cmocka suites passed"

fw-unit-asan: $(FW_TEST_SAN_BINS)
	$(Q)for t in $^; do ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1 \
		$$t > $$t.log 2>&1 || { cat $$t.log; echo "FAIL $$t"; exit 1; }; done
	@echo "  fw-unit-asan: $(words $^) cmocka suites passed under ASan+UBSan"

# --- static analysis -------------------------------------------------------------------------
# The host ports' folders, with the posix build's board constants.
FW_HOST_PORT_INC = $(sort $(foreach p,$(FW_PORTS),$(if $(filter host,$(FW_PORT_TOOLCHAIN_$(p))),$(FW_PORT_INC_$(p)))))
fw-cppcheck: $(PROTOCOL_H) $(LCM_CHECK_H) $(CAN_GEN_H) $(FW_OUT)/posix/include/ot_board_config.h
	$(Q)cppcheck --quiet --error-exitcode=1 --std=c11 --enable=warning,style,performance,portability \
		--inline-suppr --suppress=missingIncludeSystem $(FW_CPPFLAGS) -Ifirmware/tools \
		-I$(FW_OUT)/posix/include $(FW_HOST_PORT_INC) -I$(FW_TEST_DIR) \
		firmware $(FW_TEST_DIR)
	$(Q)cppcheck --quiet --error-exitcode=1 --std=c11 --enable=warning,style,performance,portability \
		--suppress=missingIncludeSystem hil/hub hil/pingpong host/native
	@echo "  fw-cppcheck: clean"

# --- benchmark ---------------------------------------------------------------------------------
FW_BENCH_BIN  := $(FW_OUT)/bench/omnitrack-fw-bench
$(FW_BENCH_BIN): $(FW_OUT)/host/obj/firmware/tools/bench_step.o $(FW_OUT)/host/libotapp.a $(FW_LIB_host)
	@echo "  LD      $@"
	@mkdir -p $(@D)
	$(Q)$(FW_HOST_CC) -o $@ $^ -lm

FW_BENCH_STEPS := 20000
FW_BENCH_PARTS := bench_steps ot_odom_update_u32 ot_traj_eval_q20 ot_control_step_q20 bench_app_steps
# Instructions per step from callgrind (each part collected on its own, inclusive), and the
# Cortex-M4 footprint of the core.
bench-firmware: deps $(FW_BENCH_BIN) $(FW_LIB_ARM)
	$(Q)$(BENCH_RESULTS) $(MAKE) --no-print-directory bench-firmware-figures
.PHONY: bench-firmware-figures
bench-firmware-figures: $(FW_BENCH_BIN) $(FW_LIB_ARM)
	$(Q)echo "host (x86-64, gcc -O2), callgrind, instructions per control step, mean over $(FW_BENCH_STEPS) steps of the rose:"
	$(Q)for f in $(FW_BENCH_PARTS); do \
		valgrind --tool=callgrind --callgrind-out-file=$(FW_OUT)/bench/callgrind.$$f.out --toggle-collect=$$f \
			$(FW_BENCH_BIN) $(FW_BENCH_STEPS) $$( [ $$f = bench_app_steps ] && echo app ) > /dev/null \
			2> $(FW_OUT)/bench/callgrind.$$f.log || exit 1; \
		ir=$$(callgrind_annotate $(FW_OUT)/bench/callgrind.$$f.out 2>/dev/null | awk '/PROGRAM TOTALS/ {gsub(",", "", $$1); print $$1}'); \
		printf "  %-22s %6d\n" "$$( [ $$f = bench_steps ] && echo 'whole step' || { [ $$f = bench_app_steps ] && echo 'ot_app_step' || echo $$f; })" $$((ir / $(FW_BENCH_STEPS))); \
	done
	$(Q)for t in $(FW_ARM_TARGETS); do $(FW_ARM_SIZE) -t $(FW_OUT)/$$t/libotcore.a $(FW_OUT)/$$t/libotapp.a | tail -1 | \
		awk -v t=$$t '{print t " (arm-none-eabi-gcc -Os, soft float) core + app + protocol: text " $$1 " B, data " $$2 " B, bss " $$3 " B"}'; done

-include $(shell find $(FW_OUT) -name '*.d' 2>/dev/null)

# --- lint: the C style (.clang-format, check mode) and cppcheck ------------------------------
FW_FORMAT_SRC = $(filter-out firmware/core/ot_trig_tables.c,$(shell git ls-files 'firmware/*.c' 'firmware/*.h' \
                'test/firmware/*.c' 'test/firmware/*.h' 'test/fuzz/*.c' 'test/fuzz/*.cpp' 'hil/plant/*.cpp' 'hil/plant/*.hpp' \
                'hil/hub/*.c' 'hil/pingpong/*.c' 'host/native/*.c' 2>/dev/null))
LINT_STEPS += lint-c
.PHONY: lint-c
lint-c: fw-cppcheck
	@echo "  FORMAT  firmware test/firmware hil/plant hil/hub hil/pingpong host/native"
	$(Q)clang-format --dry-run -Werror $(FW_FORMAT_SRC)
