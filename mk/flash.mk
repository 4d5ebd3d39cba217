# flash.mk: programming the STM32F405 image (build/firmware/stm32f405/) into a board.
# `make flash [PROBE=stlink|cmsis-dap|jlink]` uses openocd over SWD, `make flash-serial
# PORT=/dev/ttyUSB0` stm32flash through the ROM bootloader on USART1, `make flash-dfu` dfu-util
# through the ROM bootloader on USB. With nothing attached each fails within seconds, with one
# line naming what is missing (scripts/flash.sh).

PROBE ?= stlink
PORT  ?=
export PROBE PORT  # to the script through the environment: no value is parsed by the shell

.PHONY: flash flash-serial flash-dfu
flash: deps $(FW_STM32_ELF)
	@scripts/flash.sh swd "$$PROBE" $(abspath $(FW_STM32_ELF))
flash-serial: deps $(FW_STM32_ELF:.elf=.bin)
	@scripts/flash.sh serial "$$PORT" $(abspath $(FW_STM32_ELF:.elf=.bin))
flash-dfu: deps $(FW_STM32_ELF:.elf=.bin)
	@scripts/flash.sh dfu $(abspath $(FW_STM32_ELF:.elf=.bin))
