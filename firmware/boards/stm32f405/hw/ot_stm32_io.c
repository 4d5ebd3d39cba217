/* ot_stm32_io.c (hw): the flashable image's readings and bridges: the encoder timers TIM2, TIM3
 * (16 bits, widened here) and TIM5, TIM1's compare registers and the direction pins; its clock is
 * the SysTick's. Pins and the bridges' truth table: README.md in the board's folder. */
#include "ot_board.h"
#include "ot_board_stm32f405.h"
#include "ot_board_config.h"
#include "ot_stm32_io.h"
#include "stm32f405_regs.h"

static struct {
    uint16_t tim3_last; /* TIM3 is 16 bits: the board widens it to 32 */
    uint32_t tim3_wide;
} g;

void ot_stm32_io_init(void)
{
    g.tim3_last = (uint16_t)STM_TIM3->CNT;
    g.tim3_wide = g.tim3_last;
}

void ot_stm32_io_frame_received(void)
{
    /* The law runs on the tick alone: the board's own counters do not wait for the link. */
}

ot_board_sensors_t ot_board_sensors(void)
{
    return OT_BOARD_SENSORS_COUNTERS;
}

uint64_t ot_board_time_us(void)
{
    return ot_stm32_clock_us();
}

void ot_board_time_follow(int64_t utime_us)
{
    (void)utime_us; /* the board keeps its own time */
}

void ot_board_encoders_read(uint32_t count[3])
{
    count[0] = STM_TIM2->CNT;
    /* Widen TIM3 by its wrapped difference: exact while the wheel moves under 2^15 counts
     * between two reads (the tick reads every millisecond). */
    const uint16_t now = (uint16_t)STM_TIM3->CNT;
    g.tim3_wide += (uint32_t)(int32_t)(int16_t)(uint16_t)(now - g.tim3_last);
    g.tim3_last = now;
    count[1] = g.tim3_wide;
    count[2] = STM_TIM5->CNT;
}

void ot_board_bridges_write(const ot_bridges_t *b)
{
    stm_tim_t *const t = STM_TIM1;
    uint32_t cmp[3];
    uint32_t bsrr = OT_STM32_DIR_PINS_ALL << 16; /* every pin low unless set below */
    for (unsigned i = 0; i < 3u; i++) {
        cmp[i] = (b->compare[i] > OT_BOARD_PWM_PERIOD) ? OT_BOARD_PWM_PERIOD : b->compare[i];
        if (b->direction[i] > 0) {
            bsrr = (bsrr & ~(1u << (OT_STM32_DIR_PIN_INA(i) + 16u))) | (1u << OT_STM32_DIR_PIN_INA(i));
        } else if (b->direction[i] < 0) {
            bsrr = (bsrr & ~(1u << (OT_STM32_DIR_PIN_INB(i) + 16u))) | (1u << OT_STM32_DIR_PIN_INB(i));
        }
    }
    /* One write moves every direction pin: a bridge never sees INA = INB = 1, and every other
     * combination is a defined state of its truth table (README.md). */
    STM_GPIOC->BSRR = bsrr;
    t->CCR1 = cmp[0]; /* preloaded: the new compare starts with the next PWM period */
    t->CCR2 = cmp[1];
    t->CCR3 = cmp[2];
    const uint32_t pwm = (TIM_CCMR_OCM_PWM1 << TIM_CCMR_OCM_POS) | TIM_CCMR_OCPE;
    t->CCMR1 = pwm | (pwm << TIM_CCMR_CH2_SHIFT);
    t->CCMR2 = pwm;
}

int ot_stm32_fault_trigger(uint32_t kind)
{
    (void)kind;
    return 0; /* a flashed board does not fault on request */
}
