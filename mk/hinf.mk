# hinf.mk: the textbook H-infinity state feedback, gains/paper_robot_hinf.toml
# (omnitrack.design.hinf), measured beside the paper's design with its own firmware build.
HINF       := paper_robot_hinf
HINF_BUILD := $(BUILD)/variants/$(HINF)
HINF_FW    := $(HINF_BUILD)/firmware/posix/omnitrack-fw
HINF_PLANT := $(HINF_BUILD)/hil/omnitrack-plant
HINF_OUT   := $(BUILD)/hinf-design
# SIL links the firmware into the plant, so the variant is a whole build directory of its own
# (`omnitrack --build-dir $(HINF_BUILD)`): the plant with the firmware inside, the posix
# firmware for the LCM bench, and the generated code the bench reads from its build directory.
HINF_TARGETS := $(HINF_PLANT) $(HINF_FW) $(HINF_BUILD)/gen/python/omnitrack_protocol.py \
	$(HINF_BUILD)/gen/can/omnitrack.dbc

.PHONY: hinf-variant hinf-design
# The same sources, compiled with the other header; the set-up is not run again.
$(HINF_TARGETS) &: gains/$(HINF)_gains.h $(PLANT_BIN) $(FW_POSIX_BIN)
	$(Q)$(MAKE) --no-print-directory BUILD=$(HINF_BUILD) DEPS_DONE=1 \
		FW_GAINS_HEADER=$(HINF)_gains.h $(HINF_TARGETS)

hinf-variant: deps $(HINF_TARGETS)

# Both designs, and the feedback without U_H, on rose-feasible and the circle: changed plant,
# 12 V supply, firmware in the plant's process (--link sil); the table of gains/README.md.
HINF_SCENARIOS := rose-feasible circle
hinf-design: deps $(BUILD_TARGETS) $(HINF_TARGETS)
	$(Q)for s in $(HINF_SCENARIOS); do \
		$(PY) -m omnitrack hil run hil/scenarios/$$s.toml --controller nonrobust --plant changed \
			--link sil --out $(HINF_OUT)/nonrobust/$$s --quiet || exit 1; \
		$(PY) -m omnitrack hil run hil/scenarios/$$s.toml --controller robust --plant changed \
			--link sil --out $(HINF_OUT)/paper/$$s --quiet || exit 1; \
		$(PY) -m omnitrack --build-dir $(HINF_BUILD) hil run hil/scenarios/$$s.toml \
			--controller robust --plant changed --link sil --out $(HINF_OUT)/hinf/$$s --quiet \
			|| exit 1; \
	done
	$(Q)$(PY) scripts/compare_designs.py $(HINF_OUT) $(HINF_SCENARIOS)
