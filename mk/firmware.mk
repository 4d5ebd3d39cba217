# firmware.mk: the firmware in every flavour (host, ASan+UBSan, Cortex-M), its host tools, the
# cmocka unit tests, cppcheck, the bench executable (one board and one link) and the benchmark.
# Everything goes under build/.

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

# --- the bench executables: the portable parts, one board and one link each ------------------
# Each sits in its own folder with its board description beside it as board.json, where the
# bench reads the PWM period. posix + lcm is build/firmware/posix/, posix + can build/firmware/posix-can/.
FW_LCM_OBJ := $(patsubst %.lcm,$(FW_OUT)/lcm/omnitrack_%.o,$(notdir $(LCM_MSGS)))
$(FW_OUT)/lcm/%.o: $(LCM_STAMP)
	@echo "  CC      $@"
	@mkdir -p $(@D)
	$(Q)$(FW_HOST_CC) -std=c11 -O2 -w $(LCM_CFLAGS) -I$(LCM_OUT)/c -c $(LCM_OUT)/c/$*.c -o $@

FW_LINK_LIBS_lcm  := $(FW_LCM_OBJ)
FW_LINK_LDLIBS_lcm = $(LCM_LDFLAGS)
FW_LINK_LIBS_can  := $(FW_OUT)/host/libotcan.a
FW_LINK_LDLIBS_can :=

# FW_EXE_RULES(board, link, folder[, pwm board]): with a fourth argument, the board takes that
# board's PWM period (posix-can-stm32f405-pwm: the posix CAN build with the STM32F405's bridges,
# which the QEMU image's commands are compared with, command for command).
define FW_EXE_RULES
$(FW_OUT)/$(3)/include/ot_board_config.h $(FW_OUT)/$(3)/board.json &: firmware/boards/$(1)/board.toml $(if $(4),firmware/boards/$(4)/board.toml) scripts/gen_board.py scripts/genio.py | deps
	@echo "  GEN     $(FW_OUT)/$(3)/board.json"
	$(Q)$(PY) scripts/gen_board.py $$< $(if $(4),--pwm-of firmware/boards/$(4)/board.toml) \
		--c $(FW_OUT)/$(3)/include/ot_board_config.h --json $(FW_OUT)/$(3)/board.json

$(FW_OUT)/$(3)/obj/%.o: %.c $(LCM_STAMP) $(LCM_CHECK_H) $(CAN_GEN_H) $(FW_OUT)/$(3)/include/ot_board_config.h | $(PROTOCOL_H)
	@echo "  CC      $$@"
	@mkdir -p $$(@D)
	$(Q)$(FW_HOST_CC) $(FW_CFLAGS_host) $(FW_CPPFLAGS) -I$(FW_OUT)/$(3)/include -Ifirmware/links/$(2) -Ifirmware/links/posix -Ifirmware/boards/$(1) \
		-isystem $(LCM_OUT)/c -isystem $$(LCM_PREFIX)/include -c $$< -o $$@

FW_EXE_OBJ_$(3) := $(patsubst %.c,$(FW_OUT)/$(3)/obj/%.o,$(wildcard firmware/boards/$(1)/*.c firmware/links/$(1)/*.c firmware/links/$(2)/*.c))
$(FW_OUT)/$(3)/omnitrack-fw: $$(FW_EXE_OBJ_$(3)) $(FW_OUT)/host/libotapp.a $(FW_LINK_LIBS_$(2)) $(FW_LIB_host) | $(FW_OUT)/$(3)/board.json
	@echo "  LD      $$@"
	$(Q)$(FW_HOST_CC) -o $$@ $$(FW_EXE_OBJ_$(3)) $(FW_OUT)/host/libotapp.a $(FW_LINK_LIBS_$(2)) $(FW_LIB_host) \
		$$(FW_LINK_LDLIBS_$(2)) -lm
FW_EXES += $(FW_OUT)/$(3)/omnitrack-fw $(FW_OUT)/$(3)/board.json
endef
FW_EXES :=
$(eval $(call FW_EXE_RULES,posix,lcm,posix))
$(eval $(call FW_EXE_RULES,posix,can,posix-can))
$(eval $(call FW_EXE_RULES,posix,can,posix-can-stm32f405-pwm,stm32f405))
FW_POSIX_BIN     := $(FW_OUT)/posix/omnitrack-fw
FW_POSIX_CAN_BIN := $(FW_OUT)/posix-can/omnitrack-fw

BUILD_TARGETS += $(FW_TOOL_BINS) $(CAN_PACK_BIN) $(FW_LIB_ARM) $(FW_TEST_BINS) $(FW_TEST_SAN_BINS) $(FW_EXES)
TEST_STEPS    += fw-unit fw-unit-asan fw-cppcheck

.PHONY: firmware fw-unit fw-unit-asan fw-cppcheck bench-firmware
firmware: $(FW_TOOL_BINS) $(FW_LIB_ARM) $(FW_EXES)

# --- unit tests (cmocka), natively and under ASan + UBSan --------------------------------
fw-unit: $(FW_TEST_BINS)
	$(Q)for t in $^; do $$t > $$t.log 2>&1 || { cat $$t.log; echo "FAIL $$t"; exit 1; }; done
	@echo "  fw-unit: $(words $^) cmocka suites passed"

fw-unit-asan: $(FW_TEST_SAN_BINS)
	$(Q)for t in $^; do ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1 \
		$$t > $$t.log 2>&1 || { cat $$t.log; echo "FAIL $$t"; exit 1; }; done
	@echo "  fw-unit-asan: $(words $^) cmocka suites passed under ASan+UBSan"

# --- static analysis -------------------------------------------------------------------------
fw-cppcheck: $(PROTOCOL_H) $(LCM_CHECK_H) $(CAN_GEN_H) $(FW_OUT)/posix/include/ot_board_config.h
	$(Q)cppcheck --quiet --error-exitcode=1 --std=c11 --enable=warning,style,performance,portability \
		--inline-suppr --suppress=missingIncludeSystem $(FW_CPPFLAGS) -Ifirmware/tools \
		-I$(FW_OUT)/posix/include -Ifirmware/links/lcm -Ifirmware/links/can -Ifirmware/links/posix -Ifirmware/boards/posix -I$(FW_TEST_DIR) \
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

# --- the STM32F405 images: the portable parts, the stm32f405 board and the stm32-can link ------
# Two images of the one board: build/firmware/stm32f405/ is the flashable one (the board's io
# from hw/: encoder timers, TIM1), build/firmware/stm32f405-pil/ the processor-in-the-loop one
# (io from pil/: the link's samples and bridge commands). Every other object is the same source.
# Each object is built with -fstack-usage and -fcallgraph-info (the .su and .ci files beside it),
# so `make size` can sum the worst-case stack over the call graph.
FW_STM32_BOARD  := firmware/boards/stm32f405
FW_STM32_LD     := $(FW_STM32_BOARD)/stm32f405.ld
FW_STM32_SRC    := $(FW_CORE_SRC) $(FW_APP_SRC) $(FW_CAN_SRC) \
                   $(wildcard $(FW_STM32_BOARD)/*.c firmware/links/stm32-can/*.c)
FW_STM32_CFLAGS := $(FW_ARM_CFLAGS) $(FW_CPU_cortex-m4) -fstack-usage -fcallgraph-info=su
# Budgets (firmware/boards/stm32f405/README.md): flash and RAM in bytes, and the worst-case
# stack against the 8 KB the linker script reserves.
FW_STM32_BUDGET_FLASH := 65536
FW_STM32_BUDGET_RAM   := 40960
FW_STM32_BUDGET_STACK := 4096

# FW_STM32_RULES(folder, io): one image in build/firmware/<folder>/ with the board's io from
# firmware/boards/stm32f405/<io>/.
define FW_STM32_RULES
$(FW_OUT)/$(1)/include/ot_board_config.h $(FW_OUT)/$(1)/board.json &: $(FW_STM32_BOARD)/board.toml scripts/gen_board.py scripts/genio.py | deps
	@echo "  GEN     $(FW_OUT)/$(1)/board.json"
	$(Q)$(PY) scripts/gen_board.py $$< --c $(FW_OUT)/$(1)/include/ot_board_config.h --json $(FW_OUT)/$(1)/board.json

$(FW_OUT)/$(1)/obj/%.o: %.c $(CAN_GEN_H) $(FW_OUT)/$(1)/include/ot_board_config.h | $(PROTOCOL_H)
	@echo "  ARMCC   $$@"
	@mkdir -p $$(@D)
	$(Q)$(FW_ARM_CC) $(FW_STM32_CFLAGS) $(FW_CPPFLAGS) -I$(FW_OUT)/$(1)/include -I$(FW_STM32_BOARD) \
		-Ifirmware/links/stm32-can -c $$< -o $$@

FW_STM32_OBJ_$(1) := $(patsubst %.c,$(FW_OUT)/$(1)/obj/%.o,$(FW_STM32_SRC) $(wildcard $(FW_STM32_BOARD)/$(2)/*.c))
$(FW_OUT)/$(1)/omnitrack-fw.elf: $$(FW_STM32_OBJ_$(1)) $(FW_STM32_LD) $(FW_STM32_BOARD)/stm32f405_sections.ld
	@echo "  ARMLD   $$@"
	$(Q)$(FW_ARM_CC) $(FW_ARM_CFLAGS) $(FW_CPU_cortex-m4) -nostartfiles --specs=nano.specs -Wl,--gc-sections \
		-Wl,--no-warn-rwx-segments -L$(FW_STM32_BOARD) -T $(FW_STM32_LD) -Wl,-Map=$$(@:.elf=.map) -o $$@ \
		$$(FW_STM32_OBJ_$(1)) -lc -lgcc
$(FW_OUT)/$(1)/omnitrack-fw.bin: $(FW_OUT)/$(1)/omnitrack-fw.elf
	@echo "  BIN     $$@"
	$(Q)arm-none-eabi-objcopy -O binary $$< $$@
$(FW_OUT)/$(1)/omnitrack-fw.hex: $(FW_OUT)/$(1)/omnitrack-fw.elf
	@echo "  HEX     $$@"
	$(Q)arm-none-eabi-objcopy -O ihex $$< $$@
FW_STM32_IMAGES += $(addprefix $(FW_OUT)/$(1)/,omnitrack-fw.elf omnitrack-fw.bin omnitrack-fw.hex board.json)
endef
FW_STM32_IMAGES :=
$(eval $(call FW_STM32_RULES,stm32f405,hw))
$(eval $(call FW_STM32_RULES,stm32f405-pil,pil))
FW_STM32_OUT     := $(FW_OUT)/stm32f405
FW_STM32_ELF     := $(FW_STM32_OUT)/omnitrack-fw.elf
FW_STM32_PIL_ELF := $(FW_OUT)/stm32f405-pil/omnitrack-fw.elf

BUILD_TARGETS += $(FW_STM32_IMAGES)
firmware: $(FW_STM32_IMAGES)

.PHONY: size
size: $(FW_STM32_IMAGES)
	$(Q)$(PY) $(FW_STM32_BOARD)/image_size.py $(FW_STM32_ELF) --obj $(FW_STM32_OUT)/obj \
		--flash-budget $(FW_STM32_BUDGET_FLASH) --ram-budget $(FW_STM32_BUDGET_RAM) \
		--stack-budget $(FW_STM32_BUDGET_STACK)
