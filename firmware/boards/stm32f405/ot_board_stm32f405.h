/* ot_board_stm32f405.h: what the STM32F405 board adds besides ot_board.h: the clock's status,
 * the serial port and the CAN controller a link carries its frames on, the fault record. Formats: hertz, bytes, 11-bit identifiers; no fixed-point formats. */
#ifndef OT_BOARD_STM32F405_H
#define OT_BOARD_STM32F405_H

#include <stddef.h>
#include <stdint.h>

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
int ot_stm32_serial_getc(void);                             /* the next received byte, or -1 */
size_t ot_stm32_serial_write(const char *p, size_t n);      /* queues all n bytes or none; returns n or 0 */
void ot_stm32_serial_write_polled(const char *p, size_t n); /* the fault path's: no interrupt, bounded */
uint32_t ot_stm32_serial_dropped(void); /* received bytes lost to a full ring or overrun */

/* bxCAN1 (PB8 CAN1_RX, PB9 CAN1_TX, AF9) at 1 Mbit/s, classic frames with 11-bit identifiers.
 * The hardware filters pass exactly the identifiers given to ot_stm32_can_init; frames in are
 * taken by the FIFO 0 interrupt into a ring, frames out queued for the three mailboxes and sent in
 * the order written. Bus-off is left by the hardware (ABOM). */
#define OT_STM32_CAN_BITRATE 1000000u
#define OT_STM32_CAN_IDS_MAX 56u /* 14 filter banks of 4 identifiers */

typedef struct {
    uint16_t id;     /* 0..0x7FF */
    uint8_t len;     /* the DLC as received, 0..15 (above 8: not a classic frame's length) */
    uint8_t data[8]; /* data[0..min(len, 8) - 1] */
} ot_stm32_can_frame_t;

typedef struct {
    uint32_t rx_frames;  /* frames the filters passed and the ring took */
    uint32_t rx_dropped; /* lost: the ring was full, or FIFO 0 overran */
    uint32_t rx_refused; /* not a standard data frame (the filters pass none such) */
    uint32_t tx_frames;  /* frames queued */
    uint32_t tx_dropped; /* not queued: the mailboxes and the queue were full, or not a frame */
    uint32_t bus_off;    /* bus-off states seen begin (by ot_stm32_can_poll) */
    uint8_t tec, rec;    /* the transmit and receive error counters, at the last poll */
} ot_stm32_can_stats_t;

/* Brings the controller up with identifier-list filters for ids[0..n-1] (1..OT_STM32_CAN_IDS_MAX).
 * Every wait on it is bounded: 1 when it runs, 0 when it does not answer (QEMU models no bxCAN:
 * its registers read 0) or the arguments are out of range; the driver is then absent and every
 * other call does nothing. Call after ot_board_init (the bit timing follows its clock). */
int ot_stm32_can_init(const uint16_t *ids, unsigned n);
int ot_stm32_can_present(void);
int ot_stm32_can_read(ot_stm32_can_frame_t *f);        /* 1 with the oldest received frame, 0 none */
int ot_stm32_can_write(const ot_stm32_can_frame_t *f); /* 1 queued, 0 dropped (counted) */
void ot_stm32_can_poll(ot_stm32_can_stats_t *s);       /* notes a bus-off, then the counts */

/* What the last fault handler saw, kept over the watchdog's reset (not zeroed at start-up). */
typedef struct {
    uint32_t magic; /* OT_STM32_FAULT_MAGIC when the rest is valid */
    uint32_t kind;  /* 3 HardFault, 4 MemManage, 5 BusFault, 6 UsageFault (exception numbers) */
    uint32_t cfsr, hfsr, pc;
} ot_stm32_fault_t;
#define OT_STM32_FAULT_MAGIC 0x4641554Cu
#define OT_STM32_HFSR_FORCED (1u << 30) /* hfsr: a configurable fault escalated to HardFault */
extern ot_stm32_fault_t ot_stm32_last_fault;

/* The image's link, from the fault handler once the bridges are off and the record kept: tells
 * the bench at once, on every carrier, with bounded waits only (the image's link defines it). */
void ot_stm32_fault_report(const ot_stm32_fault_t *record);

/* The bridges off with register writes only (no RAM, no stack beyond a frame): the fault path. */
void ot_stm32_bridges_off_raw(void);

/* A FAULT_TRIGGER frame's request to provoke exception `kind` (3 HardFault .. 6 UsageFault), for
 * the bench's fault test: the processor-in-the-loop image (pil/ot_stm32_io.c) takes a HardFault
 * and does not return; the flashable one (hw/) returns 0, and the link counts the frame as
 * refused. Calling context: the control tick. */
int ot_stm32_fault_trigger(uint32_t kind);

#endif /* OT_BOARD_STM32F405_H */
