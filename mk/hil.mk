# hil.mk: the plant emulator and the bench targets (the messages are built by messages.mk).

PLANT_DIR     := hil/plant
PLANT_OBJ_DIR := $(BUILD)/hil/obj
PLANT_LIB     := $(BUILD)/hil/libplant.a
PLANT_BIN     := $(BUILD)/hil/omnitrack-plant
PLANT_LIB_SRC := $(filter-out $(PLANT_DIR)/src/main.cpp,$(wildcard $(PLANT_DIR)/src/*.cpp))
# Only sil.o includes the gains: a design's variant build (host/omnitrack/hil/variants.py)
# compiles that one and takes the others from the main build's folder, named here.
PLANT_SHARED_OBJ_DIR ?= $(PLANT_OBJ_DIR)
PLANT_SIL_OBJ := $(PLANT_OBJ_DIR)/sil.o
PLANT_LIB_OBJ := $(patsubst $(PLANT_DIR)/src/%.cpp,$(PLANT_SHARED_OBJ_DIR)/%.o,\
	$(filter-out $(PLANT_DIR)/src/sil.cpp,$(PLANT_LIB_SRC))) $(PLANT_SIL_OBJ)
PLANT_MAIN_OBJ := $(PLANT_SHARED_OBJ_DIR)/main.o

HIL_CXX      ?= g++
HIL_CXXFLAGS := -std=c++17 -O2 -DNDEBUG -Wall -Wextra -Werror -Wshadow -MMD -MP \
	-I$(PLANT_DIR)/include -isystem /usr/include/eigen3 -isystem $(LCM_OUT)/cpp -I$(GEN)/include \
	-Ifirmware/can -I$(GEN)/can

BUILD_TARGETS += $(PLANT_BIN)

PLANT_OBJ_DEPS := $(LCM_STAMP) $(LCM_CHECK_H) $(PROTOCOL_H) $(CAN_GEN_H)
$(PLANT_SHARED_OBJ_DIR)/%.o: $(PLANT_DIR)/src/%.cpp $(PLANT_OBJ_DEPS)
	@mkdir -p $(@D)
	@echo "  CXX     $<"
	$(Q)$(HIL_CXX) $(HIL_CXXFLAGS) $(LCM_CFLAGS) -c $< -o $@
$(PLANT_SIL_OBJ): $(PLANT_DIR)/src/sil.cpp $(PLANT_OBJ_DEPS)
	@mkdir -p $(@D)
	@echo "  CXX     $<"
	$(Q)$(HIL_CXX) $(HIL_CXXFLAGS) $(LCM_CFLAGS) -c $< -o $@

$(PLANT_LIB): $(PLANT_LIB_OBJ)
	@echo "  AR      $@"
	$(Q)rm -f $@ && ar rcs $@ $^

# SIL (--sil): the firmware's portable parts, the posix board and the sil link, in the plant's
# process: the library of the posix-sil port (firmware/links/sil/link.toml, mk/firmware.mk).
FW_SIL_PORT := posix-sil
FW_SIL_LIB  := $(FW_OUT)/$(FW_SIL_PORT)/$(FW_PORT_OUTPUT_$(FW_SIL_PORT))
# sil.cpp includes the link's header and the run options: the port's folders, and the firmware's
# own that the plant's flags do not name already.
HIL_SIL_CXXFLAGS := $(FW_PORT_INC_$(FW_SIL_PORT)) $(filter-out $(HIL_CXXFLAGS),$(FW_CPPFLAGS))
$(PLANT_SIL_OBJ): HIL_CXXFLAGS += $(HIL_SIL_CXXFLAGS)

# The plant speaks CAN through the firmware's own generated codec, SLCAN and CRC code.
# The firmware's libraries and the board and link they call form one group (the SIL library is
# the first prerequisite).
PLANT_LINK_DEPS := $(PLANT_MAIN_OBJ) $(PLANT_LIB) $(FW_OUT)/host/libotapp.a $(FW_LIB_host) $(FW_OUT)/host/libotcan.a
define plant_link
	@echo "  LINK    $@"
	$(Q)$(HIL_CXX) $(PLANT_MAIN_OBJ) $(PLANT_LIB) -Wl,--start-group $< $(FW_OUT)/host/libotapp.a \
		$(FW_LIB_host) -Wl,--end-group $(FW_OUT)/host/libotcan.a -o $@ $(LCM_LDFLAGS) -lm
endef
$(PLANT_BIN): $(FW_SIL_LIB) $(PLANT_LINK_DEPS)
	$(plant_link)

# The same plant with the SIL firmware at the STM32F405's PWM period: the host build that
# replays the STM32 image's runs (QEMU, a board), whose bridges count in that period
# (host/omnitrack/logs/replay.py). The posix board's variant stm32f405-pwm builds its library.
FW_SIL_PWM_PORT := posix-sil-stm32f405-pwm
PLANT_BIN_STM32_PWM := $(BUILD)/hil/omnitrack-plant-stm32f405-pwm
BUILD_TARGETS += $(PLANT_BIN_STM32_PWM)
$(PLANT_BIN_STM32_PWM): $(FW_OUT)/$(FW_SIL_PWM_PORT)/$(FW_PORT_OUTPUT_$(FW_SIL_PWM_PORT)) $(PLANT_LINK_DEPS)
	$(plant_link)

-include $(PLANT_LIB_OBJ:.o=.d) $(PLANT_MAIN_OBJ:.o=.d)

# The bounds of a lock-step step: round trips between two processes over UDP and over LCM.
PINGPONG_BIN := $(BUILD)/hil/omnitrack-pingpong
BUILD_TARGETS += $(PINGPONG_BIN)
$(PINGPONG_BIN): hil/pingpong/pingpong.c $(LCM_STAMP)
	@mkdir -p $(@D)
	@echo "  CC      $@"
	$(Q)$(CC) -std=c11 -O2 -Wall -Wextra -Werror -Wshadow -isystem $(LCM_PREFIX)/include -o $@ $< $(LCM_LDFLAGS)

# The SLCAN hub: one serial SLCAN device (an MCU, QEMU's USART) shared by the plant and the bench.
HUB_BIN := $(BUILD)/hil/omnitrack-slcan-hub
BUILD_TARGETS += $(HUB_BIN)
$(HUB_BIN): hil/hub/slcan_hub.c
	@mkdir -p $(@D)
	@echo "  CC      $@"
	$(Q)$(CC) -std=c11 -O2 -Wall -Wextra -Werror -Wshadow -o $@ $<

.PHONY: hil bench-hil
hil: $(LCM_STAMP) $(PLANT_BIN) $(HUB_BIN)

# Real-time factor of the paper's rose run (150 s at 1 kHz) with the real firmware in the loop,
# the bounds of UDP and LCM round trips on this machine, and where a step's time goes.
bench-hil: deps $(BUILD_TARGETS)
	$(Q)$(BENCH_RESULTS) $(PY) scripts/bench_hil.py $(BUILD)/bench-hil

# Behaviour against another revision: the same scenarios, run by run (scripts/compare-rev.sh).
.PHONY: compare-rev
compare-rev: deps $(BUILD_TARGETS)
	$(Q)[ -n "$(REV)" ] || { echo "usage: make compare-rev REV=<revision>" >&2; exit 2; }
	$(Q)scripts/compare-rev.sh $(REV)

# The CAN link beside LCM on the paper's rose: real-time factors, frames per second, bus load.
.PHONY: bench-can
bench-can: deps $(BUILD_TARGETS)
	$(Q)$(BENCH_RESULTS) $(PY) scripts/bench_can.py $(BUILD)/bench-can

# The firmware inside the plant's process (--link sil) on the paper's rose: its real-time factor,
# its compute bound (the firmware's and the plant's steps alone) and the LCM bench's factor.
.PHONY: bench-sil
bench-sil: deps $(BUILD_TARGETS)
	$(Q)$(BENCH_RESULTS) $(PY) scripts/bench_sil.py $(BUILD)/bench-sil

# The first 10 draws (40 runs) of hil/campaigns/paper-uncertainty.toml on two Dask workers: runs
# per minute and the workers' CPU utilisation.
.PHONY: bench-campaign
bench-campaign: deps $(BUILD_TARGETS)
	$(Q)$(BENCH_RESULTS) $(PY) scripts/bench_campaign.py $(BUILD)/bench-campaign $(or $(CAMPAIGN_DRAWS),10)

# Plans made for every plant of the paper-uncertainty box, run by the design centred on it over its draws.
.PHONY: bench-plan
bench-plan: deps $(BUILD_TARGETS)
	$(Q)$(BENCH_RESULTS) $(PY) scripts/bench_plan.py $(BUILD)/bench-plan --draws $(or $(PLAN_DRAWS),25) \
		$(if $(PLAN_HEADROOM),--headroom $(PLAN_HEADROOM)) $(if $(PLAN_DESIGN),--design $(PLAN_DESIGN))

# The STM32F405 image in QEMU: instructions per step on the Cortex-M4, stack, real-time factor.
.PHONY: bench-pil
bench-pil: deps $(BUILD_TARGETS)
	$(Q)PYTHONPATH=scripts $(BENCH_RESULTS) $(PY) scripts/bench_pil.py $(BUILD)/bench-pil
