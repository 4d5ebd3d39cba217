#!/usr/bin/env bash
# flash.sh: programs a board's image at its flash address, or says in one line what is missing.
# usage: flash.sh swd PROBE IMAGE.elf   (openocd: stlink, cmsis-dap or jlink)
#        flash.sh serial PORT IMAGE.bin (stm32flash through the ROM bootloader on USART1)
#        flash.sh dfu IMAGE.bin         (dfu-util through the ROM bootloader on USB)
# The board's [flash] table (board.toml) comes through the environment, as mk/flash.mk exports
# it: FLASH_ADDRESS, FLASH_OPENOCD_TARGET and FLASH_DFU_DEVICE.
set -u
ADDR=${FLASH_ADDRESS:-}
TARGET=${FLASH_OPENOCD_TARGET:-}
DFU=${FLASH_DFU_DEVICE:-}
LOG=$(mktemp)
trap 'rm -f "$LOG"' EXIT
die() { echo "error: $*" >&2; exit 2; }
need() { command -v "$1" >/dev/null 2>&1 || die "$1 is not installed (make deps installs it)"; }
image() { [ -f "$1" ] || die "no image at $1 (make firmware builds it)"; }
[ -n "$ADDR" ] && [ -n "$TARGET" ] && [ -n "$DFU" ] ||
    die "FLASH_ADDRESS, FLASH_OPENOCD_TARGET and FLASH_DFU_DEVICE are unset: make flash sets them from board.toml"

case "${1:-}" in
swd)
    probe=${2:-stlink}; elf=${3:-}
    case "$probe" in
    stlink) iface=(-f interface/stlink.cfg) ;;
    cmsis-dap) iface=(-f interface/cmsis-dap.cfg) ;;
    jlink) iface=(-f interface/jlink.cfg -c "transport select swd") ;;
    *) die "PROBE must be stlink, cmsis-dap or jlink, got '$probe'" ;;
    esac
    need openocd; image "$elf"
    # program writes the ELF's sections at their own addresses: the vector table at $ADDR
    if ! timeout 60 openocd "${iface[@]}" -f "$TARGET" \
        -c "program $elf verify reset exit" >"$LOG" 2>&1; then
        why=$(grep -m1 -i "error" "$LOG" | sed 's/^Error: //')
        die "no $probe probe with an STM32F4 answered (openocd: ${why:-exit status $?})"
    fi
    ;;
serial)
    port=${2:-}; bin=${3:-}
    [ -n "$port" ] || die "flash-serial needs PORT=/dev/ttyUSBn: a serial adapter on USART1 (PA9/PA10), BOOT0 high"
    [ -c "$port" ] || die "no serial port at $port"
    need stm32flash; image "$bin"
    if ! timeout 60 stm32flash -b 115200 -w "$bin" -v -S "$ADDR" -g "$ADDR" "$port" >"$LOG" 2>&1; then
        die "no ROM bootloader answered on $port (stm32flash: $(grep -v '^$' "$LOG" | tail -1))"
    fi
    ;;
dfu)
    bin=${2:-}
    need dfu-util; image "$bin"
    if ! timeout 60 dfu-util -d "$DFU" -a 0 -s "$ADDR:leave" -D "$bin" >"$LOG" 2>&1; then
        if grep -q "No DFU capable USB device" "$LOG"; then
            die "no DFU device: an STM32 in its ROM bootloader on USB ($DFU, BOOT0 high)"
        fi
        die "dfu-util failed: $(grep -v '^$' "$LOG" | tail -1)"
    fi
    ;;
*)
    die "usage: flash.sh swd PROBE IMAGE.elf | serial PORT IMAGE.bin | dfu IMAGE.bin"
    ;;
esac
cat "$LOG"
