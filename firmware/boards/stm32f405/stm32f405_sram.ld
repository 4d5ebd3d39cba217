/* stm32f405_sram.ld: the STM32F405 image with HOT (the stack, .ccm_bss, .noinit) in the SRAM
 * instead of the CCM, for a machine that models no CCM: QEMU 7.2's netduinoplus2 rejects every
 * access to 0x10000000, so an image with its stack there locks up at its first push. The
 * sections are the same (stm32f405_sections.ld); only the region of the hot ones moves. */
ENTRY(Reset_Handler)

MEMORY
{
    FLASH (rx)  : ORIGIN = 0x08000000, LENGTH = 1024K
    SRAM  (rwx) : ORIGIN = 0x20000000, LENGTH = 128K
    CCM   (rw)  : ORIGIN = 0x10000000, LENGTH = 64K
}

REGION_ALIAS("HOT", SRAM);
INCLUDE stm32f405_sections.ld
