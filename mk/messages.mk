# messages.mk: everything generated from hil/msg/: the LCM types (C for the firmware's LCM link,
# C++ for the plant, Python for the bench), once per language, their shape check (one C header
# for C and C++), and the shared constants of hil/msg/protocol.toml (a C header for firmware and
# plant, a Python module for the bench).

LCM_MSGS      := $(wildcard hil/msg/*.lcm)
LCM_OUT       ?= $(BUILD)/lcm
LCM_STAMP     := $(LCM_OUT)/.stamp
GEN           ?= $(BUILD)/gen
PROTOCOL_SRC  := hil/msg/protocol.toml
PROTOCOL_H    := $(GEN)/include/ot_protocol.h
PROTOCOL_PY   := $(GEN)/python/omnitrack_protocol.py

BUILD_TARGETS += $(LCM_STAMP) $(PROTOCOL_H) $(PROTOCOL_PY)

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
LCM_C_SRC := $(patsubst hil/msg/%.lcm,$(LCM_OUT)/c/omnitrack_%.c,$(LCM_MSGS))
$(LCM_C_SRC): $(LCM_STAMP) ;

$(PROTOCOL_H) $(PROTOCOL_PY) &: $(PROTOCOL_SRC) scripts/gen_protocol.py scripts/genio.py | deps
	@echo "  GEN     $(PROTOCOL_H) $(PROTOCOL_PY)"
	$(Q)$(PY) scripts/gen_protocol.py $(PROTOCOL_SRC) --c $(PROTOCOL_H) --python $(PROTOCOL_PY)

# The CAN protocol: one DBC. The firmware's pack and unpack come from cantools, integer-only
# (--no-floating-point-numbers); the host uses cantools' database on the same file.
CAN_DBC   := hil/msg/omnitrack.dbc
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
