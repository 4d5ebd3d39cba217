/* ot_board_stm32f405.h: what the STM32F405 board adds besides ot_board.h: the clock's status,
 * the serial port a link carries its frames on, the placement of hot state, the fault record.
 * Formats: hertz, bytes; no fixed-point formats of its own. */
#ifndef OT_BOARD_STM32F405_H
#define OT_BOARD_STM32F405_H

#include <stddef.h>
#include <stdint.h>

/* Hot control state goes into the core-coupled RAM (zero wait states, never a DMA target):
 * the control loop's state and the board's own. The linker script zeroes the section. */
#define OT_STM32_HOT __attribute__((section(".ccm_bss")))

/* The clock tree's outcome (bits of ot_stm32_clock_status). */
#define OT_STM32_CLOCK_PLL         (1u << 0) /* 168 MHz from the 8 MHz HSE through the PLL */
#define OT_STM32_CLOCK_HSE_TIMEOUT (1u << 1) /* HSERDY never came: running on the 16 MHz HSI */
#define OT_STM32_CLOCK_PLL_TIMEOUT (1u << 2) /* PLLRDY never came: HSI */
#define OT_STM32_CLOCK_SW_TIMEOUT  (1u << 3) /* the switch to the PLL never showed in SWS: HSI */
#define OT_STM32_CLOCK_FELL_BACK                                                                             \
    (OT_STM32_CLOCK_HSE_TIMEOUT | OT_STM32_CLOCK_PLL_TIMEOUT | OT_STM32_CLOCK_SW_TIMEOUT)

uint32_t ot_stm32_clock_status(void); /* the bits above, from ot_board_init on */
uint32_t ot_stm32_sysclk_hz(void);    /* 168000000, or 16000000 after a fallback */

/* USART2 (PA2 TX, PA3 RX), 8N1, interrupt-driven through two rings in SRAM. */
#define OT_STM32_SERIAL_BAUD 460800u
void ot_stm32_serial_init(void);
int ot_stm32_serial_getc(void);                        /* the next received byte, or -1 */
size_t ot_stm32_serial_write(const char *p, size_t n); /* queues all n bytes or none; returns n or 0 */
uint32_t ot_stm32_serial_dropped(void);                /* received bytes lost to a full ring or overrun */

/* What the last fault handler saw, kept over the watchdog's reset (not zeroed at start-up). */
typedef struct {
    uint32_t magic; /* OT_STM32_FAULT_MAGIC when the rest is valid */
    uint32_t kind;  /* 3 HardFault, 4 MemManage, 5 BusFault, 6 UsageFault (exception numbers) */
    uint32_t cfsr, hfsr, pc;
} ot_stm32_fault_t;
#define OT_STM32_FAULT_MAGIC 0x4641554Cu
extern ot_stm32_fault_t ot_stm32_last_fault;

/* The bridges off with register writes only (no RAM, no stack beyond a frame): the fault path. */
void ot_stm32_bridges_off_raw(void);

/* A FAULT_TRIGGER frame's request to provoke exception `kind` (3 HardFault .. 6 UsageFault), for
 * the bench's fault test: the processor-in-the-loop board faults and does not return; a board
 * that does not fault on request returns 0, and the link counts the frame as refused. The
 * flashable image's definition (ot_stm32_fault_trigger_refuse.c) is weak: a board variant's
 * own definition replaces it. Calling context: the control tick. */
int ot_stm32_fault_trigger(uint32_t kind);

#endif /* OT_BOARD_STM32F405_H */
