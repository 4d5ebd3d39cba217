# flash.mk: programming a board's own image (build/firmware/<board>/) into it, for the boards
# whose board.toml has a [flash] table (FW_FLASH_BOARDS; FLASH_BOARD picks one, the first by
# default: stm32f405). `make flash [PROBE=stlink|cmsis-dap|jlink]` uses openocd over SWD,
# `make flash-serial PORT=/dev/ttyUSB0` stm32flash through the ROM bootloader on USART1,
# `make flash-dfu` dfu-util through the ROM bootloader on USB. With nothing attached each fails
# within seconds, with one line naming what is missing (scripts/flash.sh).

PROBE ?= stlink
PORT  ?=
FLASH_BOARD ?= $(firstword $(FW_FLASH_BOARDS))
FLASH_ELF   := $(FW_BOARD_IMAGE_$(FLASH_BOARD))
# The board's declaration, to the script through the environment: no value is parsed by the shell.
FLASH_ADDRESS        := $(FW_BOARD_FLASH_ADDRESS_$(FLASH_BOARD))
FLASH_OPENOCD_TARGET := $(FW_BOARD_FLASH_OPENOCD_$(FLASH_BOARD))
FLASH_DFU_DEVICE     := $(FW_BOARD_FLASH_DFU_$(FLASH_BOARD))
export PROBE PORT FLASH_ADDRESS FLASH_OPENOCD_TARGET FLASH_DFU_DEVICE

ifneq ($(filter flash flash-serial flash-dfu,$(MAKECMDGOALS)),)
ifeq ($(filter $(FLASH_BOARD),$(FW_FLASH_BOARDS)),)
$(error FLASH_BOARD must be one of: $(FW_FLASH_BOARDS) (a board.toml with [flash]), got '$(FLASH_BOARD)')
endif
endif

.PHONY: flash flash-serial flash-dfu
flash: deps $(FLASH_ELF)
	@scripts/flash.sh swd "$$PROBE" $(abspath $(FLASH_ELF))
flash-serial: deps $(FLASH_ELF:.elf=.bin)
	@scripts/flash.sh serial "$$PORT" $(abspath $(FLASH_ELF:.elf=.bin))
flash-dfu: deps $(FLASH_ELF:.elf=.bin)
	@scripts/flash.sh dfu $(abspath $(FLASH_ELF:.elf=.bin))
