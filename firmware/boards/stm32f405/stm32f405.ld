/* stm32f405.ld: the STM32F405RG memory: 1 MB flash at 0x08000000, 128 KB SRAM (SRAM1 112 KB +
 * SRAM2 16 KB) at 0x20000000, 64 KB CCM data RAM at 0x10000000. One layout for the flashable and
 * the processor-in-the-loop image, so what the PIL run measures (stack, timing) is this layout.
 *
 * Placement, on purpose:
 * - SRAM1, from its bottom: the main stack (8 KB, growing down towards 0x20000000). A stack that
 *   overflows runs below 0x20000000 into reserved space (0x1FFFC008..0x1FFFFFFF) and takes a
 *   BusFault at once instead of overwriting state; the fault entry moves the stack pointer back
 *   to _estack. Then .noinit (the fault record, kept over a reset), then .data and .bss: the
 *   control loop's state, the path, the link's codec and the serial rings.
 * - SRAM1 is on the core's D-bus with zero wait states at 168 MHz, as the CCM is; the CCM's one
 *   advantage, no contention with DMA, buys nothing in an image that runs no DMA. And QEMU's
 *   netduinoplus2 models no CCM (an access to 0x10000000 faults), so state in the CCM would make
 *   the PIL image a different layout from the flashed one. The CCM stays free: the place for a
 *   later DMA-heavy build's control state.
 * - Flash: the vector table first (the core reads SP and the reset vector from 0x08000000), then
 *   code and constants, then the initial values of .data.
 * No heap: there is no .heap section and no sbrk. */
ENTRY(Reset_Handler)

MEMORY
{
    FLASH (rx)  : ORIGIN = 0x08000000, LENGTH = 1024K
    SRAM  (rwx) : ORIGIN = 0x20000000, LENGTH = 128K
    CCM   (rw)  : ORIGIN = 0x10000000, LENGTH = 64K
}

INCLUDE stm32f405_sections.ld
