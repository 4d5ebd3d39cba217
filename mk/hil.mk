# hil.mk: code generated from the LCM messages, the plant emulator, and the bench targets.

LCM_MSGS      := $(wildcard hil/msg/*.lcm)
LCM_OUT       := $(BUILD)/lcm
LCM_STAMP     := $(LCM_OUT)/.stamp
PLANT_DIR     := hil/plant
PLANT_OBJ_DIR := $(BUILD)/hil/obj
PLANT_LIB     := $(BUILD)/hil/libplant.a
PLANT_BIN     := $(BUILD)/hil/omnitrack-plant
PLANT_LIB_SRC := $(filter-out $(PLANT_DIR)/src/main.cpp,$(wildcard $(PLANT_DIR)/src/*.cpp))
PLANT_LIB_OBJ := $(PLANT_LIB_SRC:$(PLANT_DIR)/src/%.cpp=$(PLANT_OBJ_DIR)/%.o)
PLANT_MAIN_OBJ := $(PLANT_OBJ_DIR)/main.o

HIL_CXX      ?= g++
HIL_CXXFLAGS := -std=c++17 -O2 -DNDEBUG -Wall -Wextra -Werror -Wshadow -MMD -MP \
	-I$(PLANT_DIR)/include -isystem /usr/include/eigen3 -isystem $(LCM_OUT)/cpp

BUILD_TARGETS += $(LCM_STAMP) $(PLANT_BIN)

# C (for the firmware's posix port), C++ (the plant) and Python (the bench) from one set of
# messages. Python goes under the package omnitrack_lcm, since `omnitrack` is the host package.
$(LCM_STAMP): $(LCM_MSGS) | deps
	@echo "  LCMGEN  $(LCM_OUT)"
	$(Q)rm -rf $(LCM_OUT) && mkdir -p $(LCM_OUT)/c $(LCM_OUT)/cpp $(LCM_OUT)/python
	$(Q)$(LCM_GEN) --c --c-cpath $(LCM_OUT)/c --c-hpath $(LCM_OUT)/c $(LCM_MSGS)
	$(Q)$(LCM_GEN) --cpp --cpp-std c++11 --cpp-hpath $(LCM_OUT)/cpp $(LCM_MSGS)
	$(Q)$(LCM_GEN) --python --ppath $(LCM_OUT)/python --package-prefix omnitrack_lcm $(LCM_MSGS)
	$(Q)touch $@

$(PLANT_OBJ_DIR)/%.o: $(PLANT_DIR)/src/%.cpp $(LCM_STAMP)
	@mkdir -p $(@D)
	@echo "  CXX     $<"
	$(Q)$(HIL_CXX) $(HIL_CXXFLAGS) $(LCM_CFLAGS) -c $< -o $@

$(PLANT_LIB): $(PLANT_LIB_OBJ)
	@echo "  AR      $@"
	$(Q)rm -f $@ && ar rcs $@ $^

$(PLANT_BIN): $(PLANT_MAIN_OBJ) $(PLANT_LIB)
	@echo "  LINK    $@"
	$(Q)$(HIL_CXX) $^ -o $@ $(LCM_LDFLAGS)

-include $(PLANT_LIB_OBJ:.o=.d) $(PLANT_MAIN_OBJ:.o=.d)

.PHONY: hil bench-hil
hil: $(LCM_STAMP) $(PLANT_BIN)

# Real-time factor of the paper's rose run (150 s at 1 kHz) with the real firmware in the loop.
bench-hil: deps $(BUILD_TARGETS)
	$(Q)$(PY) -m omnitrack hil run hil/scenarios/rose-paper.toml --controller robust \
		--plant changed --out $(BUILD)/bench-hil --bench
