# deps.mk: system packages (apt-get), the pinned .venv, and the loopback route for LCM.
# Every target of the project depends on `deps`; each step below only acts when something is missing.

APT_PACKAGES := build-essential pkg-config python3 python3-venv libglib2.0-0 \
	libcmocka-dev libeigen3-dev gcc-arm-none-eabi libnewlib-arm-none-eabi \
	qemu-system-arm cppcheck valgrind iproute2 clang-format clang libclang-rt-14-dev \
	openocd stm32flash dfu-util stress-ng
VENV        := .venv
PY          := $(VENV)/bin/python
VENV_STAMP  := $(VENV)/.installed
# The lcm wheel carries lcm-gen, lcm-logger, liblcm and its headers under site-packages.
LCM_PREFIX   = $(shell $(PY) -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')
LCM_GEN      = $(LCM_PREFIX)/bin/lcm-gen
LCM_LOGGER   = $(LCM_PREFIX)/bin/lcm-logger
LCM_CFLAGS   = -I$(LCM_PREFIX)/include
LCM_LDFLAGS  = -L$(LCM_PREFIX)/lib -Wl,-rpath,$(LCM_PREFIX)/lib -llcm

.PHONY: deps deps-apt deps-net
# A recursive make of this build passes DEPS_DONE=1: the set-up ran once, in the make that called it.
ifdef DEPS_DONE
deps: ;
else
deps: deps-apt $(VENV_STAMP) deps-net
endif

deps-apt:
	@missing=$$(for p in $(APT_PACKAGES); do \
		dpkg-query -W -f='$${Status}\n' $$p 2>/dev/null | grep -q 'install ok installed' || echo $$p; done); \
	if [ -n "$$missing" ]; then \
		echo "deps: installing $$missing"; \
		apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $$missing >/dev/null; \
	fi

# After the system packages: the venv needs python3-venv (order only: apt does not date it).
$(VENV_STAMP): host/requirements.lock pyproject.toml | deps-apt
	@[ -x $(PY) ] || /usr/bin/python3 -m venv $(VENV)
	@echo "deps: installing pinned Python packages into $(VENV)"
	@$(PY) -m pip install -q --disable-pip-version-check -r host/requirements.lock
	@$(PY) -m pip install -q --disable-pip-version-check --no-deps -e .
	@touch $@

# LCM multicast must never leave the machine: route its group to lo (docs/interfaces.md).
deps-net:
	@scripts/lcm-loopback.sh
