# strong.mk: a separately labelled design, gains/paper_robot_strong.toml (R / 10^5), measured
# against the paper's Table 5 with its own firmware build (docs/paper-errata.md, erratum 17).
STRONG       := paper_robot_strong
STRONG_BUILD := $(BUILD)/variants/$(STRONG)
STRONG_FW    := $(STRONG_BUILD)/firmware/posix/omnitrack-fw
STRONG_OUT   := $(BUILD)/strong-design

.PHONY: strong-design
# The same firmware sources, compiled with the other header, in a build tree of its own; the
# generated messages and constants are this build's, and the set-up is not run again.
$(STRONG_FW): gains/$(STRONG)_gains.h $(FW_POSIX_BIN)
	$(Q)$(MAKE) --no-print-directory BUILD=$(STRONG_BUILD) GEN=$(GEN) LCM_OUT=$(LCM_OUT) DEPS_DONE=1 \
		FW_GAINS_HEADER=$(STRONG)_gains.h $@

strong-design: deps $(STRONG_FW)
	$(Q)$(PY) -m omnitrack hil table5 --firmware $(STRONG_FW) --out $(STRONG_OUT)/table5 --quiet
	$(Q)$(PY) -m omnitrack hil run hil/scenarios/rose-feasible.toml --controller robust \
		--plant changed --firmware $(STRONG_FW) --out $(STRONG_OUT)/rose-feasible --quiet
