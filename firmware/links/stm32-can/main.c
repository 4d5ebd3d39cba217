/* main.c: the firmware image of the STM32F405 board over its CAN link (bxCAN1, and SLCAN on
 * USART2): bring up board, link and application, start the 1 kHz tick with ot_loop_tick, then
 * sleep between interrupts. No fixed-point formats. */
#include "ot_board.h"
#include "ot_board_stm32f405.h"
#include "ot_link_stm32_can.h"
#include "ot_loop.h"

/* The control loop's state, in the SRAM above the stack (stm32f405.ld says why). */
static ot_loop_t g_loop;

int main(void)
{
    /* No session in advance: the bench's SESSION frame announces each run's. */
    const ot_link_stm32_can_options_t opt = { .node = 1u, .telemetry_every = 10u, .session = 0u };
    ot_link_stm32_can_configure(&opt);
    if (ot_loop_timer_init(&g_loop) != OT_OK) {
        ot_board_bridges_off();
        return 1; /* the reset handler holds the bridges off */
    }
    if (ot_board_tick_start(g_loop.app.ctl.g->control_period_us, ot_loop_tick, &g_loop) != OT_OK) {
        ot_board_bridges_off();
        return 1;
    }
    for (;;) {
        __asm volatile("wfi"); /* everything runs in the tick and the USART and CAN interrupts */
    }
}
