/* stm32f405.ld: the STM32F405RG memory: 1 MB flash at 0x08000000, 128 KB SRAM (SRAM1 + SRAM2)
 * at 0x20000000, 64 KB CCM data RAM at 0x10000000.
 *
 * Placement, on purpose:
 * - CCM, from its bottom: the main stack (8 KB, growing down towards 0x10000000), then the hot
 *   control state (.ccm_bss: the control loop's state, the path, the board's tick state), then
 *   .noinit (the fault record, kept over a reset). The CCM is on the core's D-bus with zero wait
 *   states and no contention with DMA, so the 1 kHz law's stack and state never wait behind a
 *   transfer; and no DMA master can reach it, so nothing a DMA does can corrupt them. A stack that
 *   overflows runs below 0x10000000 into reserved space and takes a BusFault at once, instead of
 *   overwriting state silently; the fault entry moves the stack pointer back to _estack.
 * - SRAM: .data and .bss, which includes the serial rings, where a DMA driver can reach them.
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

/* HOT holds the stack, .ccm_bss and .noinit: the CCM on the chip. */
REGION_ALIAS("HOT", CCM);
INCLUDE stm32f405_sections.ld
