# messages.mk: everything generated from hil/msg/: the LCM types (C for the firmware's LCM link,
# C++ for the plant, Python for the bench), once per language, their shape check (one C header
# for C and C++), and the shared constants of hil/msg/protocol.toml (a C header for firmware and
# plant, a Python module for the bench).

GEN           ?= $(BUILD)/gen
# The run interface (hil/msg/run.toml) completes the structs written as *.lcm.in and the DBC's
# CONFIG_* frames, and gives the C records of the run options and the plant's parameters
# (scripts/gen_run_fields.py).
RUN_SCHEMA    := hil/msg/run.toml
LCM_TEMPLATES := $(wildcard hil/msg/*.lcm.in)
LCM_GEN_MSGS  := $(patsubst hil/msg/%.lcm.in,$(GEN)/msg/%.lcm,$(LCM_TEMPLATES))
LCM_MSGS      := $(wildcard hil/msg/*.lcm) $(LCM_GEN_MSGS)
LCM_OUT       ?= $(BUILD)/lcm
LCM_STAMP     := $(LCM_OUT)/.stamp
PROTOCOL_SRC  := hil/msg/protocol.toml
PROTOCOL_H    := $(GEN)/include/ot_protocol.h
PROTOCOL_PY   := $(GEN)/python/omnitrack_protocol.py

BUILD_TARGETS += $(LCM_STAMP) $(PROTOCOL_H) $(PROTOCOL_PY)

CAN_DBC_SRC  := hil/msg/omnitrack.dbc
CAN_DBC      := $(GEN)/msg/omnitrack.dbc
RUN_FIELDS_H := $(GEN)/include/ot_run_fields.h
PLANT_PARAMS_H := $(GEN)/include/plant_params.hpp
BUILD_TARGETS += $(RUN_FIELDS_H) $(PLANT_PARAMS_H)
$(LCM_GEN_MSGS) $(CAN_DBC) $(RUN_FIELDS_H) $(PLANT_PARAMS_H) &: $(RUN_SCHEMA) $(LCM_TEMPLATES) \
		$(CAN_DBC_SRC) scripts/gen_run_fields.py scripts/run_schema.py scripts/genio.py | deps
	@echo "  GEN     $(GEN)/msg $(RUN_FIELDS_H) $(PLANT_PARAMS_H)"
	$(Q)$(PY) scripts/gen_run_fields.py $(RUN_SCHEMA) --dbc $(CAN_DBC_SRC) $(CAN_DBC) --c $(RUN_FIELDS_H) \
		--plant-hpp $(PLANT_PARAMS_H) \
		$(foreach t,$(LCM_TEMPLATES),--lcm $(t) $(patsubst hil/msg/%.lcm.in,$(GEN)/msg/%.lcm,$(t)))

# The table of run fields in docs/interfaces.md: `make docs` writes it, the tests check it.
.PHONY: docs
docs: | deps
	$(Q)$(PY) scripts/gen_run_fields.py $(RUN_SCHEMA) --doc docs/interfaces.md

# Python goes under the package omnitrack_lcm, since `omnitrack` is the host package.
$(LCM_STAMP): $(LCM_MSGS) | deps
	@echo "  LCMGEN  $(LCM_OUT)"
	$(Q)rm -rf $(LCM_OUT) && mkdir -p $(LCM_OUT)/c $(LCM_OUT)/cpp $(LCM_OUT)/python
	$(Q)$(LCM_GEN) --c --c-cpath $(LCM_OUT)/c --c-hpath $(LCM_OUT)/c $(LCM_MSGS)
	$(Q)$(LCM_GEN) --cpp --cpp-std c++11 --cpp-hpath $(LCM_OUT)/cpp $(LCM_MSGS)
	$(Q)$(LCM_GEN) --python --ppath $(LCM_OUT)/python --package-prefix omnitrack_lcm $(LCM_MSGS)
	$(Q)touch $@

# The shape check of every LCM type, which each C and C++ consumer runs before lcm-gen's decoder
# (whose bounds checks a length of 2^31-1 wraps): every length field within its bound from
# protocol.toml, or the bytes left (scripts/gen_lcm_check.py).
LCM_CHECK_H := $(GEN)/include/ot_lcm_check.h
BUILD_TARGETS += $(LCM_CHECK_H)
$(LCM_CHECK_H): $(PROTOCOL_SRC) $(LCM_MSGS) scripts/gen_lcm_check.py scripts/gen_protocol.py scripts/genio.py | deps
	@echo "  GEN     $@"
	$(Q)$(PY) scripts/gen_lcm_check.py $(PROTOCOL_SRC) $(LCM_MSGS) --c $@

# The C sources come with the stamp (for the rules that name them, as the fuzzers do).
LCM_C_SRC := $(patsubst %.lcm,$(LCM_OUT)/c/omnitrack_%.c,$(notdir $(LCM_MSGS)))
$(LCM_C_SRC): $(LCM_STAMP) ;

$(PROTOCOL_H) $(PROTOCOL_PY) &: $(PROTOCOL_SRC) scripts/gen_protocol.py scripts/genio.py | deps $(RUN_FIELDS_H)
	@echo "  GEN     $(PROTOCOL_H) $(PROTOCOL_PY)"
	$(Q)$(PY) scripts/gen_protocol.py $(PROTOCOL_SRC) --c $(PROTOCOL_H) --python $(PROTOCOL_PY)

# The CAN protocol: one DBC. The firmware's pack and unpack come from cantools, integer-only
# (--no-floating-point-numbers); the host uses cantools' database on the same file.
CAN_GEN_C := $(GEN)/can/ot_can.c
CAN_GEN_H := $(GEN)/can/ot_can.h
BUILD_TARGETS += $(CAN_GEN_C)

$(CAN_GEN_C) $(CAN_GEN_H) &: $(CAN_DBC) | deps
	@echo "  CANGEN  $(GEN)/can"
	$(Q)rm -rf $(GEN)/can.tmp && mkdir -p $(GEN)/can.tmp
	$(Q)$(VENV)/bin/cantools generate_c_source --no-floating-point-numbers --database-name ot_can \
		-o $(GEN)/can.tmp $(CAN_DBC) > /dev/null
	$(Q)rm -rf $(GEN)/can && mv $(GEN)/can.tmp $(GEN)/can

# The host reads the DBC from the build directory, like everything else the build provides.
CAN_DBC_COPY := $(GEN)/can/omnitrack.dbc
BUILD_TARGETS += $(CAN_DBC_COPY)
$(CAN_DBC_COPY): $(CAN_DBC) $(CAN_GEN_C)
	$(Q)cp $(CAN_DBC) $@.tmp && mv $@.tmp $@
