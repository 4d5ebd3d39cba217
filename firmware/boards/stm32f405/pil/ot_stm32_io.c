/* ot_stm32_io.c (pil): the processor-in-the-loop image's readings and bridges: the link's samples
 * are the encoder readings and its bridge commands the bridges, so the bench's plant closes the
 * loop through the serial link. The timers are set up as on the chip but not read; the clock
 * follows the samples' time, as the posix lock-step board's does, so that the law and its
 * watchdog see the plant's time and give the posix build's commands, command for command. */
#include "ot_board.h"
#include "ot_board_stm32f405.h"
#include "ot_stm32_io.h"
#include "stm32f405_regs.h"

static uint64_t g_time_us;

void ot_stm32_io_init(void)
{
    g_time_us = 0u;
}

void ot_stm32_io_frame_received(void)
{
    /* A sample may have arrived: the tick runs now (SysTick pended; it runs once the interrupt
     * returns, at its own priority), not up to a millisecond later. */
    STM_SCB->ICSR = SCB_ICSR_PENDSTSET;
}

ot_board_sensors_t ot_board_sensors(void)
{
    return OT_BOARD_SENSORS_LINK;
}

uint64_t ot_board_time_us(void)
{
    return g_time_us;
}

void ot_board_time_follow(int64_t utime_us)
{
    if ((utime_us > 0) && ((uint64_t)utime_us > g_time_us)) {
        g_time_us = (uint64_t)utime_us;
    }
}

void ot_board_encoders_read(uint32_t count[3])
{
    /* Never called on this board (the samples carry the readings): nothing moved. */
    count[0] = 0u;
    count[1] = 0u;
    count[2] = 0u;
}

void ot_board_bridges_write(const ot_bridges_t *b)
{
    (void)b; /* the link's bridge command, sent with every answer, is what the plant applies */
}

int ot_stm32_fault_trigger(uint32_t kind)
{
    (void)kind; /* a HardFault, whatever the frame asks for */
    /* From the tick (priority 2) an SVC, at the lowest priority, cannot be taken: the core
     * escalates it to a HardFault, whose handler switches the bridges off and reports. */
    __asm volatile("svc #0" ::: "memory");
    return 1; /* not reached on the chip or in QEMU */
}
